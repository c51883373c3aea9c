"""Full-mode replay of the position loop: the target offset's feed-forward (logs with DP* and TP*), the
3.3-3.5 velocity controller (PI, the velocity target's derivative fed forward) and the navigation
correction (the logged position less the integral of the logged velocity), each with a known answer."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from flightlog.replay.ardupilot_gains import as_flown_gains
from flightlog.replay.controllers.as_flown import AsFlown, as_flown_step
from flightlog.replay.controllers.base import (
    M_SIZE, MODE_POSITION, O_AN_T, O_SIZE, R_AN, R_PD, R_PN, R_VN, blank_reference,
)
from flightlog.replay.log_reference import _feedforward, target_offset_rates
from flightlog.replay.log_replay import replay_log
from flightlog.replay.plant import S_PD, S_PN, S_VN, PlantOptions, initial_state
from flightlog.replay.position_estimate import position_correction
from flightlog.replay.recorded import Channel
from flightlog.replay.simulate import constant_reference, simulate
from flightlog.replay.vehicle import preset

from test_replay_identify import _mission


def _surface_tracking_log():
    """PSCD as a 4.x log with position offsets logs it at 10 Hz: a climb at 1.6 m/s (DP, DV, DA: the mode's path) plus a
    known surface-tracking offset 0.3 sin(0.5 t) (TP = DP + offset), reset once at 7.05 s (DP
    jumps by +1 m and the offset by -1 m, TP continuous)."""
    t = np.arange(0.0, 14.0, 0.1)
    dp = -1.6 * t + np.where(t > 7.05, 1.0, 0.0)
    offset = 0.3 * np.sin(0.5 * t) - np.where(t > 7.05, 1.0, 0.0)
    frame = pd.DataFrame({"time_s": t, "DPD": dp, "TPD": dp + offset, "DVD": np.full(len(t), -1.6),
                          "DAD": np.zeros(len(t))})
    return SimpleNamespace(messages={"PSCD": frame}), t


def test_target_offset_rates_recover_a_known_surface_tracking_offset():
    """The offset's velocity d(TP)/dt - DV and acceleration come back as 0.15 cos(0.5 t) and
    -0.075 sin(0.5 t) (central differences of 10 Hz samples: within 1e-3 m/s, 2e-3 m/s^2), with no
    spike at the reset, where DP and the offset jump against each other; the feed-forward is DV
    plus them; a log without DP* (older 4.x) has no offset."""
    log, t = _surface_tracking_log()
    found = target_offset_rates(log, "D")
    assert found is not None
    ts, vel, acc = found
    inner = (ts > 0.15) & (ts < 13.85)
    assert np.abs(vel[inner] - 0.15 * np.cos(0.5 * ts[inner])).max() < 1e-3
    inner2 = (ts > 0.25) & (ts < 13.75)
    assert np.abs(acc[inner2] + 0.075 * np.sin(0.5 * ts[inner2])).max() < 2e-3
    grid = np.arange(1.0, 13.0, 0.0025)
    sources: dict = {}
    ff_vel, ff_acc = _feedforward(log, grid, np.zeros(len(grid)), "D", 0.0025, sources)
    assert np.abs(ff_vel - (-1.6 + 0.15 * np.cos(0.5 * grid))).max() < 2e-3
    assert np.abs(ff_acc + 0.075 * np.sin(0.5 * grid)).max() < 3e-3
    assert "offset" in sources["feedforward_D"]
    older = SimpleNamespace(messages={"PSCD": log.messages["PSCD"].drop(columns=["DPD"])})
    assert target_offset_rates(older, "D") is None


def test_3_3_to_3_5_velocity_controller_is_pi_with_the_velocity_targets_derivative_fed_forward():
    """3.3-3.5 (VEL_XY_* parameters, no PSC_VELXY_D): AC_PosControl's velocity controller is an
    AC_PI_2D and its acceleration feed-forward is the derivative of the velocity target
    (``rate_to_accel_xy``); 3.6 (PSC_VELXY_D) and 4.x read their D and feed the desired
    acceleration forward. Known answer: the vehicle exactly on a reference accelerating at
    0.8 m/s^2 north whose logged acceleration feed-forward is 0 -- the 3.3 structure asks for
    0.8 m/s^2 (the velocity target's slope), the 4.x structure for the logged 0."""
    g33 = as_flown_gains({"RATE_RLL_P": 0.13, "VEL_XY_P": 1.4, "VEL_XY_I": 0.5, "VEL_XY_IMAX": 1000.0})
    assert g33.velxy_d == 0.0 and g33.velocity_target_ff and g33.velxy_p == pytest.approx(1.4)
    g36 = as_flown_gains({"ATC_RAT_RLL_P": 0.13, "PSC_VELXY_P": 2.0, "PSC_VELXY_D": 0.5})
    assert g36.velxy_d == 0.5 and not g36.velocity_target_ff
    assert not as_flown_gains({"ATC_RAT_RLL_FLTD": 20.0}).velocity_target_ff
    vehicle = preset("generic-quad-x")
    dt, accel = 0.0025, 0.8
    for gains, expected in ((g33, accel), (as_flown_gains({"ATC_RAT_RLL_FLTD": 20.0}), 0.0)):
        ctrl = AsFlown(vehicle, gains)
        packed, mem, out = ctrl.packed_gains(), np.zeros_like(ctrl._mem), np.zeros(O_SIZE)
        for k in range(400):
            t = k * dt
            ref = blank_reference(MODE_POSITION)
            ref[R_PN], ref[R_VN], ref[R_AN], ref[R_PD] = 0.5 * accel * t * t, accel * t, 0.0, -5.0
            meas = np.zeros(M_SIZE)
            meas[S_PN], meas[S_VN], meas[S_PD] = ref[R_PN], ref[R_VN], -5.0
            as_flown_step(packed, mem, meas, ref, dt, out)
        assert out[O_AN_T] == pytest.approx(expected, abs=1e-6)


def test_position_correction_recovers_a_known_drift_between_position_and_velocity_integral():
    """Logged position = integral of the logged velocity + c(t) with a known c: the correction returns
    c - c(t0) (m), 0 at the grid's first sample."""
    t = np.arange(0.0, 60.0, 0.1)
    vel = np.column_stack([0.5 * np.cos(0.4 * t), 0.2 + 0.0 * t, -0.3 * np.sin(0.7 * t)])
    c_true = np.column_stack([0.05 * t, -0.2 * np.sin(0.1 * t), 0.1 * (1.0 - np.cos(0.3 * t))])
    grid = np.arange(10.0, 50.0, 0.0025)
    exact = np.column_stack([1.25 * np.sin(0.4 * grid), 0.2 * grid, 0.3 / 0.7 * np.cos(0.7 * grid)])
    c_grid = np.column_stack([np.interp(grid, t, c_true[:, i]) for i in range(3)])
    corr = position_correction(exact + c_grid, Channel(t, vel, "XKF1.VN,VE,VD", "m/s"), grid)
    expected = c_grid - c_grid[0]
    assert np.all(corr.ned_m[0] == 0.0)
    # trapezoids over the 10 Hz velocity interpolated on the grid: within 3 mm over 40 s
    assert np.abs(corr.ned_m - expected).max() < 3e-3


def test_a_position_offset_moves_the_vehicle_by_minus_the_offset():
    """The controller measures position + offset: holding a target with a constant +0.8 m north,
    -0.5 m down offset, the vehicle settles 0.8 m south of and 0.5 m below the target (its estimate
    on the target), while the same run without an offset holds the target."""
    vehicle = preset("generic-quad-x")
    ctrl = AsFlown(vehicle)
    ref = blank_reference(MODE_POSITION)
    ref[R_PD] = -5.0
    reference = constant_reference(30.0, ref)
    x0 = initial_state((0.0, 0.0, -5.0), rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    offset = np.tile([0.8, 0.0, -0.5], (len(reference.time_s), 1))
    kw = dict(x0=x0, plant_options=PlantOptions(ground=False), record_every=40)
    moved = simulate(ctrl, vehicle, reference, position_offset_m=offset, **kw)
    plain = simulate(ctrl, vehicle, reference, **kw)
    late = moved.time_s > 25.0
    assert moved.state[late, S_PN].mean() == pytest.approx(-0.8, abs=0.03)
    assert moved.state[late, S_PD].mean() == pytest.approx(-4.5, abs=0.03)
    assert np.abs(moved.sensed_state[late, S_PN]).max() < 0.03
    assert np.abs(plain.state[late, S_PN]).max() < 0.03 and np.abs(plain.state[late, S_PD] + 5.0).max() < 0.03
    with pytest.raises(ValueError):
        simulate(ctrl, vehicle, reference, position_offset_m=offset[:10], **kw)


@pytest.fixture(scope="module")
def fast_log():
    return _mission(50.0).log()


def test_navigation_correction_is_zero_on_a_simulated_log(fast_log):
    """Known truth, 50 Hz, full mode: the simulated log's position is the integral of its velocity,
    so the navigation correction is ~0 (measured below 0.1 mm rms) and the self-replay's fidelity is
    that of the replay without it (measured: unchanged to 1e-3); the document names the model."""
    with_c = replay_log(fast_log, mode="full", controllers=["as_flown"], spreads=False)  # the default
    without = replay_log(fast_log, mode="full", controllers=["as_flown"], spreads=False, navigation=False)
    assert with_c.mode == "full" and with_c.positions and not without.positions
    for corr in with_c.positions:
        assert float(np.sqrt(np.mean(corr.ned_m ** 2))) < 1e-3
    fid, plain = with_c.runs[0].fidelity, without.runs[0].fidelity
    for axis in ("roll", "pitch", "yaw", "x", "y", "z"):
        assert abs(fid[axis]["ratio"] - plain[axis]["ratio"]) < 0.005, (axis, fid[axis], plain[axis])
    doc = with_c.to_dict()["estimator"]
    assert doc["position"]["model"].startswith("navigation-correction model")
    assert "position" not in without.to_dict()["estimator"]


def test_the_3x_desired_velocity_comes_back_from_the_logged_velocity_target():
    """A 3.x position controller logged at 10 Hz: the target moves with a known desired velocity,
    the vehicle lags it, and the logged velocity target is the square-root controller on the error
    plus the desired velocity. ``desired_velocity`` gives the desired velocity back exactly, and it
    fits the target's derivative; a velocity target that is not that controller's does not fit."""
    from flightlog.replay.kernels import sqrt_controller
    from flightlog.replay.log_reference import desired_velocity, fits

    t = np.arange(0.0, 60.0, 0.1)
    vel_desired = np.column_stack([2.0 * np.sin(0.2 * t), 1.0 * np.cos(0.3 * t)])
    target = np.column_stack([-10.0 * np.cos(0.2 * t), np.sin(0.3 * t) / 0.3])
    actual = target - np.column_stack([0.5 * np.sin(0.5 * t), 0.3 * np.cos(0.4 * t)])
    err = target - actual
    dist = np.hypot(err[:, 0], err[:, 1])
    scale = np.array([sqrt_controller(float(d), 1.0, 5.0, 0.0) for d in dist]) / dist
    vel_target = scale[:, None] * err + vel_desired
    desired, derivative = desired_velocity(t, target, actual, vel_target, 1.0, 5.0)
    assert np.allclose(desired, vel_desired, atol=1e-9)
    miss = fits(t, desired, derivative, 5.0, 55.0)
    assert miss is not None and miss < 0.02  # the 10 Hz central difference of the target
    other, derivative = desired_velocity(t, target, actual, np.zeros_like(vel_target), 1.0, 5.0)
    assert fits(t, other, derivative, 5.0, 55.0) is None
