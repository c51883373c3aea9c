"""The log's kinematic resolution (``flightlog.replay.resolution``) on synthetic signals with a
known answer: a log whose attitude is the integral of its body rates resolves a 1 deg tracking
error; one whose attitude carries estimator noise larger than that does not, and the replay's
notes say so for that flight and axis only."""

from __future__ import annotations

import math

import numpy as np

from flightlog.replay.recorded import Channel, RecordedSignals
from flightlog.replay.resolution import HORIZON_S, kinematic_consistency, resolution_notes

OMEGA = 2.0 * math.pi * 0.5  # a 0.5 Hz roll oscillation
AMPLITUDE = 0.2  # rad/s


def _signals(noise_deg: float, seed: int = 0) -> RecordedSignals:
    """10 Hz ATT and RATE: roll = the exact integral of p = A sin(w t) (q = r = 0, so the Euler
    roll rate is p), pitch and yaw level; ``noise_deg`` of white noise on every ATT sample."""
    t = np.arange(0.0, 30.0, 0.1)
    p = AMPLITUDE * np.sin(OMEGA * t)
    roll = AMPLITUDE / OMEGA * (1.0 - np.cos(OMEGA * t))
    euler = np.column_stack([roll, np.zeros_like(t), np.zeros_like(t)])
    euler[:, 0] += np.radians(noise_deg) * np.random.default_rng(seed).standard_normal(len(t))
    rates = np.column_stack([p, np.zeros_like(t), np.zeros_like(t)])
    return RecordedSignals(attitude=Channel(t, euler, "ATT", "rad"), rates=Channel(t, rates, "RATE", "rad/s"))


def test_a_log_whose_attitude_is_the_integral_of_its_rates_resolves_a_one_degree_tracking_error():
    rec = _signals(0.0)
    kin = kinematic_consistency(rec, [(1.0, 29.0)], HORIZON_S, {"roll": 1.0, "pitch": 1.0, "yaw": 1.0})
    # only the 10 Hz samples' linear interpolation: (w h)^2 / 8 of a 3.6 deg amplitude, ~0.04 deg
    assert kin["roll"].rmse < 0.1 and kin["pitch"].rmse == 0.0 and kin["yaw"].rmse == 0.0
    assert resolution_notes(rec, [(1, [(1.0, 29.0)])], [{"roll": 1.0, "pitch": 1.0, "yaw": 1.0}]) == []


def test_estimator_noise_above_the_tracking_error_is_noted_for_that_flight_and_axis():
    rec = _signals(1.5)
    kin = kinematic_consistency(rec, [(1.0, 29.0)], HORIZON_S, {"roll": 1.0})
    # the integral restarts from a noisy sample and is compared with noisy samples: ~1.5 x sqrt(2)
    assert 1.5 < kin["roll"].rmse < 2.6
    notes = resolution_notes(rec, [(2, [(1.0, 29.0)])], [{"roll": 1.0, "pitch": 1.0, "yaw": 1.0}])
    assert len(notes) == 1 and notes[0].startswith("flight 2: roll at the log's resolution")
    assert "pitch" not in notes[0] and "RATE at 10 Hz" in notes[0]
    # a flight that tracks worse than the log's resolution is not noted
    assert resolution_notes(rec, [(2, [(1.0, 29.0)])], [{"roll": 5.0, "pitch": 1.0, "yaw": 1.0}]) == []
