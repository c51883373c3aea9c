"""Issue 11 on simulated logs with a known plant and a known disturbance: the as-flown controller's
configuration per firmware generation, identification (claims hold within their ranges),
reconstruction of the disturbance, self-replay, counterfactual spreads."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d

import flightlog
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.replay.ardupilot_gains import CDEG_PER_RAD, OUTPUT_SPAN_3_3, AsFlownGains, as_flown_gains
from flightlog.replay.controllers.base import torque_per_unit_output
from flightlog.replay.diagnosis import diagnose, plant_on_recorded_outputs
from flightlog.replay.disturbances import (
    BoundedRandomTorque, ConstantTorque, DisturbanceContext, DisturbanceSet, DrydenWind,
)
from flightlog.replay.identify import loop_margins, stable_effectiveness
from flightlog.replay import log_replay as log_replay_module
from flightlog.replay.kernels import lowpass2_delay_s, lowpass2_step, shape_angle, sqrt_controller
from flightlog.replay.log_replay import replay_log
from flightlog.replay.mission import fly
from flightlog.replay.output_error import refine_effectiveness
from flightlog.replay.estimator import estimator_correction
from flightlog.replay.frames import ardupilot_style_frames
from flightlog.replay.recorded import Channel, RecordedSignals, recorded_signals
from flightlog.replay.reconstruct import reconstruct, rotor_accelerations
from flightlog.replay.scenarios import outdoor_wind
from flightlog.replay.simulate import DISTURBANCE_RATE_HZ, disturbance_step
from flightlog.replay.vehicle import SIM_PARAMS, preset

VEHICLE = preset("generic-quad-x")
TRUE_B = torque_per_unit_output(VEHICLE) / np.asarray(VEHICLE.inertia_kg_m2)
DISTURBANCE = DisturbanceSet((BoundedRandomTorque(bound_nm=(0.05, 0.05, 0.01)), ConstantTorque((0.02, -0.03, 0.005)),
                              DrydenWind(mean_speed_mps=6.0)))
SEED = 3


def _mission(rate_hz: float):
    return fly(outdoor_wind(240.0, vehicle=VEHICLE, disturbances=DISTURBANCE), "as_flown", seed=SEED,
               log_rate_hz=rate_hz)


def _without_vehicle(mission, path):
    """The mission's log without its FLOG_* vehicle, so the replay must identify the plant."""
    frames = dict(mission.frames)
    parm = frames["PARM"]
    frames["PARM"] = parm[~parm["Name"].isin(list(SIM_PARAMS))].reset_index(drop=True)
    write_dataflash(path, frames)
    return flightlog.read(path)


@pytest.fixture(scope="module")
def fast_mission():
    return _mission(50.0)


@pytest.fixture(scope="module")
def slow_mission():
    return _mission(10.0)


@pytest.fixture(scope="module")
def slow_unknown(slow_mission, tmp_path_factory):
    return _without_vehicle(slow_mission, tmp_path_factory.mktemp("ident") / "slow.bin")


@pytest.fixture(scope="module")
def slow_unknown_replay(slow_unknown):
    return replay_log(slow_unknown, mode="attitude", controllers=["as_flown", "hybrid"])


def _true_disturbance(mission) -> tuple[np.ndarray, np.ndarray]:
    """(times, d per Euler axis in rad/s^2) the mission's plant flew through (d = -torque / I)."""
    ref = mission.reference
    every = disturbance_step(ref, DISTURBANCE_RATE_HZ)
    times = ref.time_s[::every]
    series = DISTURBANCE.sample(times, np.random.default_rng(SEED),
                                DisturbanceContext(height_m=-ref.values[::every, 2]))
    return times, -series.torque_nm / np.asarray(VEHICLE.inertia_kg_m2)


# ----------------------------------------------------------------------------- configuration


def test_gains_follow_each_firmware_generation():
    g33 = as_flown_gains({"RATE_RLL_P": 0.13, "RATE_RLL_I": 0.13, "RATE_RLL_D": 0.005, "RATE_RLL_IMAX": 1000,
                          "RATE_RLL_FILT_HZ": 20, "RATE_YAW_FILT_HZ": 5, "STB_RLL_P": 9.0, "ATC_RATE_FF_ENAB": 0,
                          "ATC_RATE_RP_MAX": 18000, "RC_FEEL_RP": 100})
    unit = CDEG_PER_RAD / OUTPUT_SPAN_3_3
    assert g33.generation == "3.3" and g33.output_scale == OUTPUT_SPAN_3_3
    assert g33.rat_p[0] == pytest.approx(0.13 * unit) and g33.rat_d[0] == pytest.approx(0.005 * unit)
    assert g33.rat_imax[0] == pytest.approx(1000 / 4500) and g33.ang_p[0] == 9.0
    assert g33.rat_fltt_hz == (0.0, 0.0, 0.0) and g33.rat_fltd_hz[0] == 20.0 and g33.rat_flte_hz[2] == 5.0
    assert g33.rate_ff_enable is False and g33.rate_max_rad_s[0] == pytest.approx(math.pi)
    assert g33.input_tc_s == pytest.approx(1.0 / 12.0)  # smoothing gain 2 + 100/10
    g36 = as_flown_gains({"ATC_RAT_RLL_P": 0.036, "ATC_RAT_RLL_FF": 0.036, "ATC_RAT_RLL_FILT": 10,
                          "ATC_RAT_YAW_FILT": 2.5, "ATC_INPUT_TC": 0.2, "RC_FEEL_RP": 50})
    assert g36.generation == "3.4-3.6" and g36.rat_ff[0] == 0.036 and g36.rat_fltd_hz[0] == 10.0
    assert g36.rat_flte_hz[2] == 2.5 and g36.rat_fltd_hz[2] == 0.0 and g36.input_tc_s == 0.2
    assert g36.sources["input_tc_s"] == "ATC_INPUT_TC"
    g4 = as_flown_gains({"ATC_RAT_PIT_FLTT": 17, "ATC_ACCEL_P_MAX": 90000, "PSC_VELXY_IMAX": 1000, "ANGLE_MAX": 3000})
    assert g4.generation == "4.x" and g4.rat_fltt_hz[1] == 17 and g4.velxy_imax_mps2 == 10.0
    assert g4.accel_max_rad_s2[1] == pytest.approx(math.radians(900.0)) and g4.angle_max_rad == pytest.approx(math.radians(30))
    assert "rat_p" not in g4.sources and g4.rat_p == AsFlownGains().rat_p  # not in the log: ArduPilot's default
    default = AsFlownGains(thr_hover=0.3)
    back = as_flown_gains(default.to_params())  # a simulated log's PARM reads back
    for f in dataclasses.fields(default):
        if f.name not in ("sources", "generation"):
            assert np.allclose(getattr(back, f.name), getattr(default, f.name), rtol=1e-12), f.name


def test_sqrt_controller_and_input_shaping_limits():
    p, accel = 4.5, 2.0
    linear = accel / p ** 2
    assert sqrt_controller(0.5 * linear, p, accel, 0.0) == pytest.approx(0.5 * linear * p)
    err = 3.0 * linear
    assert sqrt_controller(err, p, accel, 0.0) == pytest.approx(math.sqrt(2 * accel * (err - linear / 2)))
    assert sqrt_controller(-err, p, accel, 0.0) == pytest.approx(-math.sqrt(2 * accel * (err - linear / 2)))
    assert sqrt_controller(err, p, 0.0, 0.0) == pytest.approx(err * p)  # no limit: plain P
    assert sqrt_controller(0.001, 100.0, 0.0, 0.01) == pytest.approx(0.1)  # never more than the error per step
    # the shaped rate changes by at most accel * dt per step
    assert shape_angle(1.0, 0.15, accel, 0.0, 0.0025) == pytest.approx(accel * 0.0025)


def test_tuned_gains_imply_a_stable_effectiveness_range_that_holds_the_truth():
    gains = AsFlownGains()
    lo, mid, hi = stable_effectiveness("roll", gains)
    assert lo < TRUE_B[0] < hi and lo < mid < hi
    pm_rate, _, pm_angle, _ = loop_margins(mid, gains, 0, 0.04)
    assert pm_rate > 30 and pm_angle > 30
    assert loop_margins(lo / 10, gains, 0, 0.04)[2] < 0  # far too little effectiveness: the angle loop goes unstable


# ----------------------------------------------------------------------------- identification


def test_hover_throttle_is_identified_from_steady_hover(slow_unknown_replay):
    est = slow_unknown_replay.identified.hover_throttle
    assert est.provenance == "identified", est
    assert est.low <= VEHICLE.hover_throttle <= est.high
    assert est.value == pytest.approx(VEHICLE.hover_throttle, rel=0.03)


def test_effectiveness_claims_hold_within_their_ranges(slow_unknown_replay):
    """Output error on a 10 Hz log identifies roll and pitch (least squares gives a fifth of the
    truth here); every value, identified or prior, holds the truth within its range."""
    eff = slow_unknown_replay.identified.effectiveness
    for i, axis in enumerate(("roll", "pitch")):
        assert eff[axis].provenance == "identified", eff[axis]
        assert eff[axis].value == pytest.approx(TRUE_B[i], rel=0.35)
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        assert eff[axis].low <= TRUE_B[i] <= eff[axis].high, (axis, eff[axis])
    doc = slow_unknown_replay.to_dict()["vehicle"]["identified"]["estimates"]
    assert {e["provenance"] for e in doc.values()} <= {"log", "parameter", "identified", "prior"}


def test_every_claim_holds_the_truth_on_a_fast_log(fast_mission, tmp_path_factory):
    """At 50 Hz the output-error curve is flat (every stable B replays the recorded motion, so the
    outputs are the controller's on the recorded state) and least squares is closed-loop biased:
    nothing may be claimed that the truth falls outside of. Before stop 19 this log claimed pitch
    10 [4, 278] and yaw 20.2 [17.6, 20.6] (least squares) for a true 308 and 16.4."""
    log = _without_vehicle(fast_mission, tmp_path_factory.mktemp("ident") / "fast.bin")
    ident = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False).identified
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        est = ident.effectiveness[axis]
        assert est.low <= TRUE_B[i] <= est.high, (axis, est)
        assert est.provenance == "prior" and "no clear minimum" in est.note, (axis, est)
    lag = ident.motor_time_constant
    assert lag.provenance == "prior" and lag.low <= VEHICLE.motor_time_constant_s <= lag.high


def test_output_error_claims_only_a_minimum_that_rises_on_both_sides(slow_unknown_replay):
    """Known curves of output ratio against B: a minimum rising on both sides (roll, at 300) is
    identified; one that keeps falling until the loop diverges (pitch) and a flat one (yaw) are
    not: the prior's range stands without the values whose replay diverges, and a flat curve keeps
    the value nearest the prior's."""
    ident = slow_unknown_replay.identified

    def ratios(b, damping):
        roll = 0.2 + 0.3 * math.log(b[0] / 300.0) ** 2
        pitch = 100.0 if b[1] > 1000.0 else 1.0 / (1.0 + b[1] / 50.0)
        yaw = 100.0 if b[2] > 1000.0 else 0.1
        return [roll, pitch, yaw]

    refined, _ = refine_effectiveness(ident, ratios)
    eff = refined.effectiveness
    assert eff["roll"].provenance == "identified" and eff["roll"].value == pytest.approx(300.0, rel=0.1)
    for axis in ("pitch", "yaw"):
        assert eff[axis].provenance == "prior", eff[axis]
        # the prior's range, less the values whose replay diverges (B > 1000 here)
        assert eff[axis].low >= ident.effectiveness[axis].low and eff[axis].high <= 1000.0
        assert eff[axis].low <= eff[axis].value <= eff[axis].high
    prior_yaw = ident.effectiveness["yaw"].value
    grid_step = (math.log(ident.effectiveness["yaw"].high * 2) - math.log(ident.effectiveness["yaw"].low / 4)) / 8
    assert abs(math.log(eff["yaw"].value / prior_yaw)) <= grid_step / 2 + 1e-9
    assert refined.rate_damping["pitch"].provenance == "prior"


# ----------------------------------------------------------------------------- reconstruction


@pytest.mark.parametrize("rate_hz, tolerance", [(50.0, 0.05), (10.0, 0.3)])
def test_reconstruction_recovers_the_known_disturbance(fast_mission, slow_mission, rate_hz, tolerance):
    """Both seen at what the log resolves (smoothed over one logged sample): 3 % of the
    disturbance's rms at 50 Hz, 25 % for roll/pitch at 10 Hz (2 % for yaw)."""
    mission = fast_mission if rate_hz == 50.0 else slow_mission
    rec = recorded_signals(mission.log())
    window = (60.0, 200.0)
    recon = reconstruct(rec, window, VEHICLE, tuple(TRUE_B), VEHICLE.hover_throttle, translational=False)
    times, d_true = _true_disturbance(mission)
    for i in range(3):
        sigma = 100.0 / rate_hz  # one logged sample on the 100 Hz grid
        truth = gaussian_filter1d(np.interp(recon.time_s, times, d_true[:, i]), sigma)
        err = gaussian_filter1d(recon.angular_accel_rad_s2[:, i], sigma) - truth
        rms = float(np.sqrt(np.mean(truth ** 2)))
        assert float(np.sqrt(np.mean(err ** 2))) < tolerance * rms, i
        assert abs(float(err.mean())) < 0.02 * rms + 1e-3  # the constant torque is recovered


# ----------------------------------------------------------------------------- self-replay, counterfactual


@pytest.mark.parametrize("rate_hz, bound", [(50.0, 0.04), (10.0, 0.25)])
def test_self_replay_with_the_matching_controller_reproduces_the_flight(fast_mission, slow_mission, rate_hz, bound):
    """Known plant and controller: 0.01-0.02 at 50 Hz logging; 10 Hz leaves 0.01 (yaw) to 0.19-0.21
    (roll, pitch) with the estimator-correction model (0.34-0.38 without it: what 10 Hz samples of
    the outputs cannot resolve of the disturbance; at 10 Hz the correction is not ~0 -- 1.1-1.9 deg
    rms on roll and pitch -- because the integral of 10 Hz rate samples drifts from the attitude,
    so part of the gain is the fidelity comparing with that integral: docs/replay_real_logs.md)."""
    mission = fast_mission if rate_hz == 50.0 else slow_mission
    result = replay_log(mission.log(), mode="attitude", controllers=["as_flown"], spreads=False)
    run = result.runs[0]
    assert run.role == "self_replay" and result.vehicle_source.startswith("log")
    for axis in ("roll", "pitch", "yaw"):
        fid = run.fidelity[axis]
        assert fid["n"] > 1000 and fid["ratio"] < bound, (axis, fid)


def test_lowpass2_delay_is_the_filters_lag_on_a_ramp():
    """A ramp through the two-pole Butterworth (400 Hz, 20 Hz cutoff) comes out, once settled,
    as the ramp delayed by sqrt(2) / (2 pi 20 Hz) = 11.25 ms."""
    dt, cutoff = 1.0 / 400.0, 20.0
    t = np.arange(0.0, 2.0, dt)
    mem = np.zeros(2)
    out = np.array([lowpass2_step(mem, 0, float(v), cutoff, dt, k == 0) for k, v in enumerate(t)])
    lag = float(np.mean(t[400:] - out[400:]))
    assert lowpass2_delay_s(cutoff) == pytest.approx(math.sqrt(2.0) / (2.0 * math.pi * cutoff))
    assert lag == pytest.approx(lowpass2_delay_s(cutoff), rel=0.03)
    assert lowpass2_delay_s(0.0) == 0.0


def _ardupilot_style_log(path, log_rate_hz: float = 50.0):
    """The known-truth flight logged as ArduPilot logs it (``frames.ardupilot_style_frames``: RATE's
    body rates the gyro after INS_GYRO_FILTER, ATT.AEKF an EKF's)."""
    mission = fly(outdoor_wind(240.0, vehicle=VEHICLE, disturbances=DISTURBANCE), "as_flown", seed=SEED,
                  log_rate_hz=400.0)
    parm = mission.frames["PARM"]
    cutoff = float(parm.loc[parm["Name"] == "INS_GYRO_FILTER", "Value"].iloc[0])
    write_dataflash(path, ardupilot_style_frames(mission.frames, log_rate_hz))
    return flightlog.read(path), cutoff


def test_self_replay_of_an_ardupilot_style_log_flies_the_rates_before_the_gyro_filter(tmp_path, monkeypatch):
    """Known truth logged the ArduPilot way (RATE = filtered gyro, 50 Hz): the vehicle's rates are
    the logged ones 11.3 ms earlier (the filter's group delay), so the simulated loop, filtering
    them again, measures what the log recorded. Measured 0.010 / 0.010 / 0.009 against 0.051 /
    0.053 / 0.060 when the logged rates are flown as the plant's (the filter's lag twice in the
    loop)."""
    log, cutoff = _ardupilot_style_log(tmp_path / "ardupilot_style.bin")
    result = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    lead_ms = lowpass2_delay_s(cutoff) * 1000.0
    assert any("INS_GYRO_FILTER" in n and f"{lead_ms:.1f} ms earlier" in n for n in result.notes)
    assert all(f"advanced {lead_ms:.1f} ms" in r.sources["rates"] for r in result.reconstructions)
    monkeypatch.setattr(log_replay_module, "vehicle_rate_lead_s", lambda log, gains: 0.0)
    twice = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    for axis in ("roll", "pitch", "yaw"):
        ratio, without = result.runs[0].fidelity[axis]["ratio"], twice.runs[0].fidelity[axis]["ratio"]
        assert ratio < 0.03 and without > 2.0 * ratio, (axis, ratio, without)


def test_estimator_correction_recovers_a_known_offset_between_attitude_and_gyro_integral():
    """ATT = integral of the body rates + c(t) with a known c: the correction returns c (rad),
    anchored at the grid's first sample."""
    t = np.arange(0.0, 60.0, 1.0 / 200.0)
    amp, w = 0.3, 2.0  # roll rate p = amp cos(w t), q = r = 0: roll = amp / w sin(w t), pitch and yaw rates 0
    c_true = np.column_stack([0.02 * (1.0 - np.cos(0.3 * t)), -0.01 * np.sin(0.2 * t), 0.004 * t])
    att = np.column_stack([amp / w * np.sin(w * t), np.zeros(len(t)), np.zeros(len(t))]) + c_true
    body = np.column_stack([amp * np.cos(w * t), np.zeros(len(t)), np.zeros(len(t))])
    rec = RecordedSignals(attitude=Channel(t, att, "ATT", "rad"), rates=Channel(t, body, "RATE", "rad/s"))
    grid = np.arange(10.0, 50.0, 0.0025)
    corr = estimator_correction(rec, grid)
    expected = np.column_stack([np.interp(grid, t, c_true[:, i]) for i in range(3)])
    expected -= expected[0]
    assert np.allclose(corr.euler_rad, expected, atol=2e-5)
    assert np.all(corr.euler_rad[0] == 0.0)


def test_estimator_correction_is_zero_on_an_ideal_sensor_log(fast_mission):
    """Known truth, 50 Hz logging, ideal sensors: the simulated log's attitude is the integral of
    its rates, so the reconstructed estimator correction is ~0 (measured 0.03 / 0.03 / 0.007 deg
    rms, against attitude errors of 0.4-1.2 deg rms) and the self-replay's fidelity is that of the
    replay without the model; the document says which model and which attitude is compared."""
    log = fast_mission.log()
    with_c = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    without = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False, estimator=False)
    assert with_c.corrections and not without.corrections
    fid, plain = with_c.runs[0].fidelity, without.runs[0].fidelity
    for i, axis in enumerate(("roll", "pitch", "yaw")):
        deg = np.degrees(np.concatenate([c.euler_rad[:, i] for c in with_c.corrections]))
        assert float(np.sqrt(np.mean(deg ** 2))) < min(0.06, 0.1 * fid[axis]["baseline_rmse"]), axis
        assert abs(fid[axis]["ratio"] - plain[axis]["ratio"]) < 0.005, (axis, fid[axis], plain[axis])
    doc = with_c.to_dict()["estimator"]
    assert doc["model"].startswith("estimator-correction model") and "fidelity compares that estimate" in doc["model"]
    assert without.to_dict()["estimator"]["model"].startswith("none")


def test_counterfactuals_carry_spreads_over_the_plant_ranges(slow_unknown_replay):
    result = slow_unknown_replay
    hybrid = next(run for run in result.runs if run.name == "hybrid")
    assert hybrid.role == "counterfactual"
    spread = hybrid.spread[0]
    for axis in ("roll", "pitch", "yaw"):
        entry = spread[axis]
        assert entry["variants"] == 6 and entry["low"] <= entry["tracking_rmse"] <= entry["high"]
    doc = result.to_dict()
    assert len(doc["uncertainty"]["variants"]) == 6 and doc["reconstruction"]["available"]
    assert set(doc["reconstruction"]["summary"]) == {"roll", "pitch", "yaw"}


def test_a_log_without_rate_outputs_says_what_the_replay_cannot_do(slow_mission, tmp_path):
    frames = dict(slow_mission.frames)
    frames["RATE"] = frames["RATE"].drop(columns=["ROut", "POut", "YOut"])
    path = tmp_path / "no_outputs.bin"
    write_dataflash(path, frames)
    result = replay_log(flightlog.read(path), mode="attitude", controllers=["as_flown", "hybrid"], spreads=False)
    assert [run.name for run in result.runs] == ["hybrid"] and result.runs[0].role == "still_air"
    assert not result.to_dict()["reconstruction"]["available"]
    assert any("ROut" in note for note in result.notes)
    assert any("as_flown (self-replay) not run" in note for note in result.notes)


# ----------------------------------------------------------------------------- diagnosis (open-loop checks)


def test_diagnosis_checks_are_near_zero_with_the_known_plant_and_controller(fast_mission):
    """Known truth at 50 Hz: the as-flown controller stepped on the recorded state computes the
    recorded rate targets and outputs (measured 0.01 and 0.07-0.09 of their spread), the log's
    attitude is the integral of its rates (0.01), and the plant driven by the recorded outputs
    plus the reconstructed disturbance follows the recorded attitude over 1 s open loop (0.18-0.19
    of the baseline with the disturbance sampled every step as the self-replay does; 0.66-0.69
    when it is held over 10 ms, the simulator's default for its own disturbance models)."""
    log = fast_mission.log()
    found = diagnose(log, 1.0)
    for axis in ("roll", "pitch", "yaw"):
        checks = found[axis]
        assert checks["ctrl_tgt"].ratio < 0.03 and checks["ctrl_out"].ratio < 0.15, (axis, checks)
        assert checks["kin"].ratio < 0.03 and checks["plant"].ratio < 0.3 and checks["loop"] < 0.05, (axis, checks)
    result = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    baseline = {a: result.runs[0].fidelity[a]["baseline_rmse"] for a in ("roll", "pitch", "yaw")}
    held = plant_on_recorded_outputs(VEHICLE, result.references, result.reconstructions, recorded_signals(log), 1.0,
                                     baseline, disturbance_rate_hz=DISTURBANCE_RATE_HZ)
    for axis in ("roll", "pitch"):
        assert held[axis].ratio > 2.0 * found[axis]["plant"].ratio, (axis, held[axis])


def test_full_self_replay_starts_with_the_recorded_position_integrators(fast_mission):
    """Full mode on known truth (50 Hz): with the position loops' integrators estimated from the
    window's first 0.5 s (lean targets less the velocity P and feed-forward; throttle less hover)
    the self-replay reproduces position and height (measured x 0.01, y 0.07, z 0.04; roll, pitch,
    yaw 0.01-0.03); started from empty integrators it was x 0.15, y 0.28, z 0.07, roll 0.10."""
    result = replay_log(fast_mission.log(), mode="full", controllers=["as_flown"], spreads=False)
    assert result.mode == "full"
    fid = result.runs[0].fidelity
    for axis, bound in (("roll", 0.06), ("pitch", 0.06), ("yaw", 0.06), ("x", 0.05), ("y", 0.15), ("z", 0.08)):
        assert fid[axis]["n"] > 1000 and fid[axis]["ratio"] < bound, (axis, fid[axis])


def test_rotor_accelerations_are_the_plants_mixer_and_rotor_lag():
    """The reconstruction's view of the recorded efforts: in steady state a normalised output u
    gives B u exactly, a step approaches it with the motor time constant (63 % after tau), and an
    output the motors cannot deliver is limited as the simulated mixer limits it."""
    dt = 0.01
    n = 200
    tau = VEHICLE.motor_time_constant_s
    outputs = np.zeros((n, 3))
    outputs[50:, 0] = 0.05
    throttle = np.full(n, VEHICLE.hover_throttle)
    accel, thrust_per_mass, _ = rotor_accelerations(VEHICLE, dt, outputs, throttle)
    assert accel[-1, 0] == pytest.approx(TRUE_B[0] * 0.05, rel=1e-3)
    assert abs(accel[-1, 1]) < 1e-6 * TRUE_B[1] and abs(accel[-1, 2]) < 1e-6 * TRUE_B[2]
    assert thrust_per_mass[-1] == pytest.approx(VEHICLE.hover_throttle * VEHICLE.max_thrust_n / VEHICLE.mass_kg,
                                                rel=1e-3)
    after_tau = 50 + int(round(tau / dt))
    assert accel[after_tau, 0] / accel[-1, 0] == pytest.approx(1.0 - math.exp(-1.0), abs=0.05)
    huge = np.tile([3.0, 0.0, 0.0], (n, 1))
    limited, _, _ = rotor_accelerations(VEHICLE, dt, huge, throttle)
    assert limited[-1, 0] < 0.8 * TRUE_B[0] * 3.0


def _hover_signals(throttle_of_t):
    """10 Hz recorded signals of a vehicle hovering level and still, its throttle ``throttle_of_t(t)``."""
    t = np.arange(0.0, 100.0, 0.1)
    zeros = np.zeros((len(t), 3))
    return RecordedSignals(attitude=Channel(t, zeros, "ATT", "rad"), velocity=Channel(t, zeros, "XKF1", "m/s"),
                           throttle=Channel(t, throttle_of_t(t)[:, None], "CTUN.ThO", "1"))


def test_a_hover_throttle_that_changes_between_or_within_flights_is_said():
    """Steady hovers at 0.16 in flight 1 and 0.35 in flight 2 (beastayyg__sample.bin: a payload or
    another battery): one note naming both; a flight whose hover steps 0.20 -> 0.30 in the air: one
    note naming the hovers; hovers within 10 % of each other: nothing."""
    from flightlog.replay.identify import hover_throttle_changes

    two = _hover_signals(lambda t: np.where(t < 50.0, 0.16, 0.35))
    (note,) = hover_throttle_changes(two, {1: [(5.0, 45.0)], 2: [(55.0, 95.0)]})
    assert "differs between flights (flight 1 0.16, flight 2 0.35)" in note
    step = _hover_signals(lambda t: np.where(t < 50.0, 0.20, 0.30))
    (note,) = hover_throttle_changes(step, {1: [(5.0, 45.0), (55.0, 95.0)]})
    assert note.startswith("flight 1: the steady-hover throttle changes within the flight (0.20 at 5-45 s, 0.30 at 55-95 s)")
    steady = _hover_signals(lambda t: 0.30 + 0.01 * np.sin(t))
    assert hover_throttle_changes(steady, {1: [(5.0, 45.0)], 2: [(55.0, 95.0)]}) == []
