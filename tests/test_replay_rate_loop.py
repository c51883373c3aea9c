"""The as-flown rate loop against ArduPilot 3.3/3.4 structure, with known answers: the yaw-rate
feed-forward per generation, and the logged yaw target's discontinuities (EKF yaw reset, the
3.x overshoot limit) kept out of the feed-forward."""

from __future__ import annotations

import numpy as np
import pytest

from flightlog.replay.log_reference import pilot_yaw_rate_deg_s, yaw_target_steps


def test_yaw_target_steps_faster_than_the_pilot_can_command_are_left_out():
    t = np.arange(0.0, 1.0, 0.02)
    ramp = 30.0 * t  # 30 deg/s commanded
    jumped = ramp + np.where(t >= 0.5, -44.0, 0.0)  # an EKF yaw reset of -44 deg at 0.5 s
    clean = yaw_target_steps(t, jumped, 1.5 * 202.5)
    # held across the step: the ramp, less the one sample of commanded motion the step hides
    assert clean == pytest.approx(ramp - np.where(t >= 0.5, 30.0 * 0.02, 0.0), abs=1e-9)
    assert yaw_target_steps(t, ramp, 1.5 * 202.5) == pytest.approx(ramp, abs=1e-12)  # commanded motion kept
    # a 3.x overshoot drag of 8.25 deg within one 20 ms sample (412 deg/s) is a step too
    dragged = ramp + np.where(t >= 0.3, -8.25, 0.0)
    assert yaw_target_steps(t, dragged, 1.5 * 202.5) == pytest.approx(ramp - np.where(t >= 0.3, 0.6, 0.0), abs=1e-9)
    assert pilot_yaw_rate_deg_s({"ACRO_YAW_P": 4.5}) == pytest.approx(202.5)
    assert pilot_yaw_rate_deg_s({"PILOT_Y_RATE": 90.0, "ACRO_YAW_P": 4.5}) == 90.0
    assert pilot_yaw_rate_deg_s({}) == 202.5
