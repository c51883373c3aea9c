"""The effectiveness and motor lag from SYSTEMID chirps (flightlog.replay.sysid), on known truth.

The truth: one axis at 400 Hz, ``w' = B lag_tau(u) - a w + d`` with B = 300 rad/s^2, tau = 30 ms,
a = 1 1/s, under ArduPilot-style angle and rate loops, through a gusty disturbance of about
5 rad/s^2 rms (the size the reconstruction finds on the shared real logs), a logarithmic chirp
0.5-30 Hz over 40 s (fade in 3 s, two cycles at the start frequency, fade out 1 s, as
ArduCopter's SYSTEMID waveform) added to the mixer input or to the rate target; RATE logs the
gyro the loop read and the output it computed (the mixer chirp included).
"""

from __future__ import annotations

import math
from dataclasses import replace as dataclasses_replace

import numpy as np
import pandas as pd
import pytest

from flightlog.log import FlightLog, SourceInfo
from flightlog.replay.recorded import Channel, RecordedSignals
from flightlog.replay.sysid import SysIdSegment, identify_segment, sysid_segments

B_TRUE, TAU_TRUE, DAMPING_TRUE = 300.0, 0.03, 1.0


def _chirp(t, f0=0.5, f1=30.0, duration=40.0, magnitude=0.05, fade_in=3.0, fade_out=1.0):
    t_const = 2.0 / f0
    w0, w1 = 2 * np.pi * f0, 2 * np.pi * f1
    k = math.log(w1 / w0)
    window = np.where(t <= fade_in, 0.5 - 0.5 * np.cos(np.pi * t / fade_in), 1.0)
    window = np.where(t > duration - fade_out,
                      0.5 - 0.5 * np.cos(np.pi * (t - (duration - fade_out)) / fade_out + np.pi), window)
    phase = np.where(t <= t_const, w0 * t - w0 * t_const,
                     (w0 * (duration - t_const) / k) * (np.exp(k * (t - t_const) / (duration - t_const)) - 1))
    return np.where((t > 0) & (t <= duration), window * magnitude * np.sin(phase), 0.0)


def _fly(loop="mixer", seed=1, duration=40.0, rate_hz=400.0, gust=10.0, magnitude=None, gyro_filter_hz=0.0):
    """The known-truth flight: time, the gyro the loop read and RATE logs (rad/s; after a 2-pole
    low-pass at ``gyro_filter_hz`` when given, as INS_GYRO_FILTER), the logged output, the chirp,
    and the unfiltered gyro SIDD logs (Gx/Gy/Gz)."""
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    n = int(duration * rate_hz)
    t = np.arange(n) * dt
    z = _chirp(t, duration=duration, magnitude=magnitude if magnitude is not None else (0.05 if loop == "mixer" else 30.0))
    alpha = dt / (dt + 1.0 / (2 * np.pi * 2.0))  # gusts: white noise through a 2 Hz low-pass
    white = rng.normal(0.0, 1.0, n) * math.sqrt(1.0 / alpha) * gust * 0.7
    gyro_noise = np.radians(rng.normal(0.0, 0.3, n))
    theta = w = lagged = integ = prev_err = d = 0.0
    rate_p, rate_i, rate_d, angle_p = 0.135, 0.09, 0.0036, 4.5
    gyro, out, raw = np.zeros(n), np.zeros(n), np.zeros(n)
    f1 = f2 = 0.0
    beta = 1.0 - math.exp(-2 * np.pi * gyro_filter_hz * dt) if gyro_filter_hz > 0 else 1.0
    for k in range(n):
        d += alpha * (white[k] - d)
        raw[k] = w + gyro_noise[k]
        f1 += beta * (raw[k] - f1)
        f2 += beta * (f1 - f2)  # two first-order stages: a 2-pole low-pass
        gyro[k] = f2 if gyro_filter_hz > 0 else raw[k]
        target = angle_p * (0.0 - theta) + (math.radians(z[k]) if loop == "rate" else 0.0)
        err = target - gyro[k]
        integ += rate_i * err * dt
        u = rate_p * err + integ + rate_d * (err - prev_err) / dt * (k > 0) + (z[k] if loop == "mixer" else 0.0)
        prev_err = err
        out[k] = u
        lagged += dt / TAU_TRUE * (u - lagged)
        w += (B_TRUE * lagged - DAMPING_TRUE * w + d) * dt
        theta += w * dt
    return t, gyro, out, z, raw


def _recorded(t, gyro, out):
    three = lambda v: np.column_stack([v, np.zeros_like(v), np.zeros_like(v)])  # noqa: E731
    return RecordedSignals(rates=Channel(t, three(gyro), "RATE.R,P,Y", "rad/s"),
                           rate_outputs=Channel(t, three(out), "RATE.ROut,POut,YOut", "1"))


def _segment(t, z, loop, sid_axis, raw=None):
    active = np.nonzero(z)[0]
    gyro = None if raw is None else np.column_stack([raw, np.zeros_like(raw), np.zeros_like(raw)])
    return SysIdSegment("roll", loop, sid_axis, float(t[active[0]]), float(t[active[-1]]), 0.5, 30.0,
                        float(np.abs(z).max()), t, z, gyro)


@pytest.mark.parametrize("loop, sid_axis", [("mixer", 10), ("rate", 7)])
@pytest.mark.parametrize("seed", range(1, 11))
def test_the_chirp_identifies_the_effectiveness_and_motor_lag(loop, sid_axis, seed):
    t, gyro, out, z, raw = _fly(loop, seed)
    est = identify_segment(_recorded(t, gyro, out), _segment(t, z, loop, sid_axis, raw))
    assert est is not None and est.claimed and est.lag_claimed, est.why
    assert est.effectiveness_rad_s2 == pytest.approx(B_TRUE, rel=0.2)
    assert est.low_rad_s2 <= B_TRUE <= est.high_rad_s2
    assert est.lag_low_s <= TAU_TRUE <= est.lag_high_s and est.motor_lag_s == pytest.approx(TAU_TRUE, abs=0.008)
    assert est.bins >= 20 and est.band_hz[1] <= 30.0 + 1e-9


def test_least_squares_on_the_same_flight_is_biased():
    """The contrast that makes the chirp necessary: regressing w' on the truly lagged output
    (and w) comes out far low, the disturbance and the output being correlated through the loop."""
    t, gyro, out, z, raw = _fly("mixer", 1)
    dt = t[1] - t[0]
    lagged = np.zeros_like(out)
    for k in range(1, len(out)):
        lagged[k] = lagged[k - 1] + dt / TAU_TRUE * (out[k] - lagged[k - 1])
    b_ls = np.linalg.lstsq(np.column_stack([lagged, -gyro]), np.gradient(gyro, t), rcond=None)[0][0]
    assert b_ls < 0.8 * B_TRUE
    est = identify_segment(_recorded(t, gyro, out), _segment(t, z, "mixer", 10, raw))
    assert abs(est.effectiveness_rad_s2 - B_TRUE) < 0.5 * abs(b_ls - B_TRUE)


def test_a_slow_log_or_a_weak_chirp_claims_nothing():
    t, gyro, out, z, raw = _fly("mixer", 1)
    # RATE at 10 Hz cannot resolve a 0.5-30 Hz chirp: nothing is claimed, and it says why
    slow = slice(None, None, 40)
    est = identify_segment(_recorded(t[slow], gyro[slow], out[slow]), _segment(t, z, "mixer", 10, raw))
    assert not est.claimed and "RATE logged at 10 Hz" in est.why and math.isnan(est.effectiveness_rad_s2)
    # a 100x weaker chirp drowns in the gusts
    tw, gw, ow, zw, rw = _fly("mixer", 1, magnitude=0.0005)
    weak = identify_segment(_recorded(tw, gw, ow), _segment(tw, zw, "mixer", 10, rw))
    assert not weak.claimed and weak.why


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_the_unfiltered_sidd_gyro_is_what_pins_the_effectiveness(seed):
    """The loop reads (and RATE logs) the gyro after a 20 Hz 2-pole filter, as INS_GYRO_FILTER;
    SIDD logs the unfiltered rate. From SIDD the estimate holds the truth; from RATE's filtered
    gyro the filter's phase lag is taken for the plant's (the estimate is off or not made)."""
    t, gyro, out, z, raw = _fly("mixer", seed, gyro_filter_hz=20.0)
    est = identify_segment(_recorded(t, gyro, out), _segment(t, z, "mixer", 10, raw))
    assert est.claimed, est.why
    assert est.low_rad_s2 <= B_TRUE <= est.high_rad_s2 and est.lag_low_s <= TAU_TRUE <= est.lag_high_s
    filtered = identify_segment(_recorded(t, gyro, out), _segment(t, z, "mixer", 10))
    assert "filtered gyro" in filtered.why or not (filtered.low_rad_s2 <= B_TRUE <= filtered.high_rad_s2
                                                   and abs(filtered.motor_lag_s - TAU_TRUE) < 0.006)


def _sysid_log(sidd, sids, texts=(), modes=()):
    from flightlog.log import ModeChange, TextMessage

    return FlightLog(messages={k: v for k, v in (("SIDD", sidd), ("SIDS", sids)) if v is not None}, formats={},
                     source=SourceInfo("s.bin", "dataflash", 0), texts=tuple(TextMessage(t, x) for t, x in texts),
                     modes=tuple(ModeChange(t, n, name) for t, n, name in modes))


def _sidd(t, z):
    return pd.DataFrame({"time_s": t, "Time": t - t[0], "Targ": z, "Gx": 2.0 * z, "Gy": 0.0 * z, "Gz": 0.0 * z})


def test_segments_come_from_sids_and_sidd():
    """SIDS names the axis and the chirp; SIDD's non-zero chirp rows bound each segment, split at
    gaps, with its unfiltered gyro (deg/s -> rad/s); a SID_AXIS that names no attitude axis (13:
    mixer thrust) is kept with no axis (only to stay out of the replay)."""
    t1 = np.arange(100.0, 112.0, 0.0025)
    z1 = np.where(t1 >= 101.0, np.sin(2 * np.pi * (t1 - 101.0)), 0.0)
    t2 = np.arange(150.0, 160.0, 0.0025)
    z2 = np.sin(2 * np.pi * (t2 - 150.0)) + 2.0
    t3 = np.arange(200.0, 205.0, 0.0025)
    sidd = pd.concat([_sidd(t1, z1), _sidd(t2, z2), _sidd(t3, np.ones_like(t3))], ignore_index=True)
    sids = pd.DataFrame({"time_s": [99.5, 149.9, 199.0], "Ax": [11, 9, 13], "Mag": [0.05, 20.0, 0.1],
                         "FSt": [0.5, 0.3, 1.0], "FSp": [40.0, 10.0, 5.0]})
    segs = sysid_segments(_sysid_log(sidd, sids))
    assert [(s.axis, s.loop, s.sid_axis) for s in segs] == [("pitch", "mixer", 11), ("yaw", "rate", 9),
                                                            (None, "other", 13)]
    first = segs[0]
    assert first.start_s == pytest.approx(101.0025, abs=0.003) and first.end_s == pytest.approx(t1[-1])
    assert (first.f_start_hz, first.f_stop_hz, first.magnitude) == (0.5, 40.0, 0.05)
    assert len(first.time_s) == len(first.chirp) == len(first.gyro_rad_s) and np.all(first.chirp[[0, -1]] != 0)
    assert first.gyro_rad_s[:, 0] == pytest.approx(np.radians(2.0 * first.chirp))
    assert segs[1].start_s == pytest.approx(150.0)
    assert identify_segment(_recorded(t3, t3 * 0, t3 * 0), segs[2]) is None
    assert sysid_segments(_sysid_log(sidd.drop(columns="Targ"), sids)) == []


def test_a_chirp_ends_where_the_mode_stopped_injecting():
    """SIDD logs the waveform on after SYSTEMID stops injecting (lean angle, landed) or leaves the
    mode: the segment ends at the stop text, or at the mode change; a chirp without a SIDS
    record within 3 s before it has no axis; two chirps back to back are split at the SIDS."""
    t = np.arange(10.0, 60.0, 0.0025)
    z = np.where(t >= 11.0, np.sin(2 * np.pi * (t - 11.0)), 0.0)
    sids = pd.DataFrame({"time_s": [10.0], "Ax": [10], "Mag": [0.05], "FSt": [0.5], "FSp": [30.0]})
    log = _sysid_log(_sidd(t, z), sids, texts=[(30.0, "SystemID Stopped: lean=31.0 max=30.0")])
    (seg,) = sysid_segments(log)
    assert seg.end_s == pytest.approx(30.0) and seg.stopped.startswith("SystemID Stopped") and seg.time_s[-1] <= 30.0
    log = _sysid_log(_sidd(t, z), sids, modes=[(9.5, 25, "SYSTEMID"), (42.0, 5, "LOITER")])
    (seg,) = sysid_segments(log)
    assert seg.end_s == pytest.approx(42.0) and seg.stopped == "the SYSTEMID mode ended"
    late = pd.DataFrame({"time_s": [5.0], "Ax": [10], "Mag": [0.05], "FSt": [0.5], "FSp": [30.0]})
    (seg,) = sysid_segments(_sysid_log(_sidd(t, z), late))
    assert seg.axis is None and seg.sid_axis is None and "unknown" in seg.describe()
    two = pd.DataFrame({"time_s": [10.0, 35.0], "Ax": [10, 11], "Mag": [0.05, 0.05], "FSt": [0.5, 0.5],
                        "FSp": [30.0, 30.0]})
    segs = sysid_segments(_sysid_log(_sidd(t, z), two))
    assert [(s.axis, round(s.start_s), round(s.end_s)) for s in segs] == [("roll", 11, 35), ("pitch", 35, 60)]


def _ident():
    from flightlog.replay.identify import Estimate, IdentifiedVehicle

    prior = {a: Estimate(100.0, 30.0, 400.0, "rad/s^2", "prior", "the flown gains") for a in ("roll", "pitch", "yaw")}
    return IdentifiedVehicle("quad-x", "FRAME_CLASS", Estimate(0.3, 0.25, 0.35, "1", "identified", "hover"),
                             Estimate(0.3, 0.3, 0.3, "1", "log", "ThH"), prior,
                             Estimate(0.04, 0.02, 0.08, "s", "prior", "typical"), Estimate(1.5, 0.5, 10.0, "kg", "prior", "-"))


def test_a_claimed_chirp_identifies_its_axis_and_output_error_keeps_it():
    """The chirp's effectiveness and motor lag enter the identified vehicle (``identified``, the
    chirp as source); a chirp that claims nothing leaves a note with the reason; the output-error
    refinement then searches the other axes only and keeps the identified one."""
    from flightlog.replay.output_error import refine_effectiveness
    from flightlog.replay.sysid import with_sysid

    t, gyro, out, z, raw = _fly("mixer", 1)
    good = identify_segment(_recorded(t, gyro, out), _segment(t, z, "mixer", 10, raw))
    slow = dataclasses_replace(good, claimed=False, why="RATE logged at 10 Hz during the chirp")
    ident = with_sysid(_ident(), [good, slow])
    roll = ident.effectiveness["roll"]
    assert roll.provenance == "identified" and roll.value == good.effectiveness_rad_s2 and "SYSTEMID" in roll.source
    assert ident.effectiveness["pitch"].provenance == "prior"
    lag = ident.motor_time_constant
    assert lag.provenance == "identified" and lag.low <= TAU_TRUE <= lag.high
    assert any("not used for the roll effectiveness: RATE logged at 10 Hz" in n for n in ident.notes)
    seen = []

    def ratios(b, damping):
        seen.append(b)
        return [0.5, 0.5 + abs(math.log(b[1] / 150.0)), 0.5]

    refined, _ = refine_effectiveness(ident, ratios)
    assert {b[0] for b in seen} == {good.effectiveness_rad_s2}  # the roll column never moved
    assert refined.effectiveness["roll"] == roll
    assert refined.effectiveness["pitch"].provenance == "identified"
    assert refined.effectiveness["pitch"].value == pytest.approx(150.0, rel=0.2)


def test_chirps_the_model_cannot_fly_are_not_replayed():
    from flightlog.evaluation.phases import Flight
    from flightlog.replay.log_reference import replay_windows
    from flightlog.replay.sysid import unreplayed_spans

    z = np.ones(3)
    segs = [SysIdSegment("roll", "mixer", 10, 40.0, 80.0, 0.5, 30.0, 0.05, np.array([40.0, 60.0, 80.0]), z),
            SysIdSegment("pitch", "angle", 2, 100.0, 140.0, 0.5, 30.0, 10.0, np.array([100.0, 120.0, 140.0]), z)]
    spans = unreplayed_spans(segs)
    assert [(a, b) for a, b, _ in spans] == [(40.0, 80.0)]  # the angle chirp is in ATT.Des*: flown
    others = [SysIdSegment("roll", "recover", 4, 1.0, 2.0, 0.5, 30.0, 5.0, np.array([1.0, 2.0]), z[:2]),
              SysIdSegment(None, "other", 13, 3.0, 4.0, 0.5, 30.0, 0.1, np.array([3.0, 4.0]), z[:2])]
    why = [w for _, _, w in unreplayed_spans(others)]
    assert "input shaping and the rate feed-forward are off" in why[0] and "does not have" in why[1]
    base = np.arange(0.0, 200.0, 0.1)
    flight = Flight(index=1, start_s=10.0, end_s=190.0, phases=(), liftoff_s=12.0, touchdown_s=188.0, ending="landed")
    windows, notes = replay_windows([flight], [base], (0.0, 200.0), excluded=spans)
    assert all(w.end_s <= 40.0 or w.start_s >= 80.0 for w in windows) and len(windows) == 2
    assert any(n.startswith("40.0-80.0 s not replayed: SYSTEMID") for n in notes)


def test_a_logged_chirp_identifies_the_replays_plant(tmp_path):
    """End to end: a simulated flight whose roll axis flies a 40 s SYSTEMID mixer chirp (the
    known-truth axis above, logged at 100 Hz with its SIDS / SIDD records and the mode change),
    written as a DataFlash log and read back. The replay's roll effectiveness is ``identified``
    from the chirp, the motor lag with it, and the chirp is not replayed."""
    import flightlog
    from flightlog.formats.dataflash_writer import write_dataflash
    from flightlog.replay.log_replay import replay_log
    from flightlog.replay.mission import fly
    from flightlog.replay.scenarios import outdoor_wind
    from flightlog.replay.vehicle import SIM_PARAMS, preset

    mission = fly(outdoor_wind(180.0, vehicle=preset("generic-quad-x")), "as_flown", seed=1, log_rate_hz=100.0)
    frames = {k: v.copy() for k, v in mission.frames.items()}
    frames["PARM"] = frames["PARM"][~frames["PARM"]["Name"].isin(list(SIM_PARAMS))].reset_index(drop=True)
    t0, duration = 60.0, 40.0
    t, gyro, out, z, raw = _fly("mixer", 1, duration=duration)
    t, gyro, out, z, raw = t[::4] + t0, gyro[::4], out[::4], z[::4], raw[::4]  # logged at 100 Hz
    rate = frames["RATE"]
    inside = (rate["time_s"] >= t0) & (rate["time_s"] < t0 + duration)
    rt = rate.loc[inside, "time_s"].to_numpy()
    rate.loc[inside, "R"] = np.degrees(np.interp(rt, t, gyro)).astype(rate["R"].dtype)
    rate.loc[inside, "ROut"] = np.interp(rt, t, out).astype(rate["ROut"].dtype)
    frames["SIDD"] = pd.DataFrame({"time_s": t, "Time": t - t0, "Targ": z, "F": 0.0, "Gx": np.degrees(raw),
                                   "Gy": 0.0, "Gz": 0.0, "Ax": 0.0, "Ay": 0.0, "Az": 0.0})
    frames["SIDS"] = pd.DataFrame({"time_s": [t0 - 1.0], "Ax": np.array([10], dtype=np.uint8), "Mag": [0.05],
                                   "FSt": [0.5], "FSp": [30.0], "TFin": [3.0], "TC": [4.0], "TR": [duration],
                                   "TFout": [1.0]})
    mode = frames["MODE"]
    before = mode[mode["time_s"] <= t0 - 1.0].iloc[-1]
    extra = pd.DataFrame({"TimeUS": [int((t0 - 1.0) * 1e6), int((t0 + duration + 1.0) * 1e6)],
                          "Mode": [25, int(before["Mode"])], "ModeNum": [25, int(before["ModeNum"])], "Rsn": [1, 1],
                          "time_s": [t0 - 1.0, t0 + duration + 1.0]}).astype(mode.dtypes.to_dict())
    frames["MODE"] = pd.concat([mode, extra]).sort_values("time_s").reset_index(drop=True)
    path = tmp_path / "sysid.bin"
    write_dataflash(path, frames)
    log = flightlog.read(path)
    assert {"SIDD", "SIDS"} <= set(log.messages)
    result = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    roll = result.identified.effectiveness["roll"]
    assert roll.provenance == "identified" and "SYSTEMID" in roll.source, roll
    assert roll.low <= B_TRUE <= roll.high and roll.value == pytest.approx(B_TRUE, rel=0.2)
    lag = result.identified.motor_time_constant
    assert lag.provenance == "identified" and lag.low <= TAU_TRUE <= lag.high
    assert [(round(r.start_s), round(r.end_s)) for r in result.references if r.end_s > t0 - 5 and r.start_s < t0 + duration + 5] == [(20, 60), (100, 174)], [(r.start_s, r.end_s) for r in result.references]
    assert any("not replayed: SYSTEMID" in n for n in result.notes)
    doc = result.to_dict()
    assert doc["vehicle"]["identified"]["estimates"]["effectiveness_roll"]["provenance"] == "identified"
