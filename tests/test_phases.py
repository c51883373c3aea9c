"""Flight and phase segmentation: synthetic flights with known phases, logs written with the
DataFlash writer and read back, and the real logs (table in docs/phases_real_logs.md)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import flightlog
from flightlog.evaluation.phases import flights_from_phases, parse_phase_spec, segment, segment_log
from flightlog.errors import UsageError
from flightlog.log import ArmingChange, Event, FlightLog, ModeChange, SourceInfo

from conftest import REAL_LOGS

EV_NAMES = {10: "ARMED", 11: "DISARMED", 17: "LAND_COMPLETE_MAYBE", 18: "LAND_COMPLETE", 28: "NOT_LANDED"}


def profile(t, segments):
    """Piecewise-linear height: ``segments`` = [(t0, h0), (t1, h1), ...]."""
    ts, hs = zip(*segments)
    return np.interp(t, ts, hs)


def one_flight(offset_s=0.0):
    """Arm 10 s, liftoff 15 s, climb 1 m/s to 10 m at 25 s, hover to 85 s, sink 0.5 m/s to 105 s
    (contact), EV 18 at 106 s (the land detector's 1 s later), disarm at 110 s (all shifted by
    ``offset_s``)."""
    o = offset_s
    height = [(o + 0, 0), (o + 15, 0), (o + 25, 10), (o + 85, 10), (o + 105, 0), (o + 120, 0)]
    events = [(o + 10, 10), (o + 15, 28), (o + 106, 18), (o + 110, 11)]
    return height, events


def build_log(height_pts, events, t_end, arming=True, modes=(), noise_m=0.0, seed=1):
    t = np.arange(0.0, t_end, 0.1).round(6)
    h = profile(t, height_pts)
    if noise_m:
        h = h + np.random.default_rng(seed).normal(0, noise_m, t.size)
    ctun = pd.DataFrame({"TimeUS": (t * 1e6).astype(np.int64), "DAlt": h, "Alt": h, "time_s": t})
    evs = tuple(Event(float(ts), int(i), EV_NAMES.get(int(i), str(i))) for ts, i in sorted(events))
    arm = tuple(ArmingChange(e.time_s, e.id == 10, "ARM") for e in evs if e.id in (10, 11)) if arming else ()
    if not arming:
        evs = tuple(e for e in evs if e.id not in (10, 11))
    return FlightLog(messages={"CTUN": ctun}, formats={}, source=SourceInfo("synthetic.bin", "dataflash", 0),
                     events=evs, arming=arm, modes=tuple(modes), vehicle="copter")


def phases_of(flight):
    return {p.name: (p.start_s, p.end_s) for p in flight.phases}


def check_one(flight, offset_s=0.0, tol=2.0):
    o = offset_s
    ph = phases_of(flight)
    assert ph["takeoff"][0] == pytest.approx(o + 14.0, abs=0.01)  # 1 s before EV 28
    assert ph["takeoff"][1] == pytest.approx(o + 25.0, abs=tol)
    assert ph["flight"][0] == ph["takeoff"][1]
    assert ph["flight"][1] == pytest.approx(o + 85.0, abs=tol)
    assert ph["land"][0] == ph["flight"][1]
    assert ph["land"][1] == pytest.approx(o + 106.0, abs=0.01)  # 1 s after the contact, EV 18 less 1 s


def test_single_flight_known_phases():
    height, events = one_flight()
    flights = segment(build_log(height, events, 120))
    assert len(flights) == 1
    f = flights[0]
    assert (f.start_s, f.end_s) == (10.0, 110.0)
    assert f.liftoff_s == 15.0 and f.touchdown_s == 105.0  # the contact: EV 18 less the detector's 1 s
    check_one(f)
    assert "EV 28" in f.phases[0].start_reason and "initial ascent ended" in f.phases[0].end_reason
    assert f.ending == "landed"
    assert "descent" in f.phases[2].start_reason and "EV 18" in f.phases[2].end_reason


def test_land_detector_chatter():
    height, events = one_flight()
    chatter = [(14.0, 28), (14.3, 18), (14.6, 17), (15.0, 28), (103.0, 17), (103.5, 28), (104.0, 18),
               (104.2, 28), (106.0, 18), (106.4, 28), (106.5, 18), (107.0, 17), (107.5, 18)]
    events = [e for e in events if e[1] not in (28, 18)] + chatter
    flights = segment(build_log(height, events, 120, noise_m=0.03))
    assert len(flights) == 1
    ph = phases_of(flights[0])
    assert ph["takeoff"][0] == pytest.approx(13.0, abs=0.01)  # first NOT_LANDED at 14 s
    assert ph["takeoff"][1] == pytest.approx(25.0, abs=2.0)
    assert ph["flight"][1] == pytest.approx(85.0, abs=2.0)
    assert ph["land"][1] == pytest.approx(106.5, abs=0.01)  # first LAND_COMPLETE after the last NOT_LANDED
    assert flights[0].touchdown_s == 105.5  # ... less the detector's 1 s


def test_no_arming_records_uses_airborne_interval():
    height, events = one_flight()
    seg = segment_log(build_log(height, events, 120, arming=False))
    assert len(seg.flights) == 1
    f = seg.flights[0]
    assert f.start_s == pytest.approx(14.0) and f.end_s == pytest.approx(106.0)
    check_one(f)
    assert any("no arming" in n for n in seg.notes)


def test_no_events_height_only():
    height, _ = one_flight()
    log = build_log(height, [(10, 10), (110, 11)], 120)
    flights = segment(log)
    assert len(flights) == 1
    f = flights[0]
    assert f.liftoff_s == pytest.approx(15.0, abs=1.0)
    assert f.touchdown_s == pytest.approx(105.0, abs=1.5)
    ph = phases_of(f)
    assert ph["takeoff"][1] == pytest.approx(25.0, abs=2.0)
    assert ph["flight"][1] == pytest.approx(85.0, abs=2.0)


def test_two_flights_and_ground_time():
    h1, e1 = one_flight()
    h2, e2 = one_flight(200.0)
    # Armed on the ground for 60 s before the second liftoff: ground time stays out of the phases.
    e2 = [(t - 60 if i == 10 else t, i) for t, i in e2]
    log = build_log(h1[:-1] + h2[1:], e1 + e2, 330)
    flights = segment(log)
    assert [f.index for f in flights] == [1, 2]
    check_one(flights[0])
    check_one(flights[1], 200.0)
    assert flights[1].start_s == pytest.approx(150.0)


def test_two_hops_in_one_armed_interval_are_one_flight_and_merge():
    # Land at 105 s, sit 40 s, take off again at 150 s without disarming: one flight (an arm ->
    # disarm interval) whose ground time between the hops is not scored.
    height = [(0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (150, 0), (160, 10), (200, 10), (220, 0), (240, 0)]
    events = [(10, 10), (15, 28), (106, 18), (150, 28), (221, 18), (230, 11)]
    flights = segment(build_log(height, events, 240))
    assert len(flights) == 1
    (ground,) = flights[0].ground_windows
    assert (ground.start_s, ground.end_s) == (106.0, 149.0)  # from 1 s after the contact (EV 18 less 1 s)
    assert flights[0].liftoff_s == 15.0 and flights[0].touchdown_s == 220.0
    # The same with 4 s on the ground is one flight (ground_merge_s = 10 s).
    height = [(0, 0), (15, 0), (25, 10), (85, 10), (105, 0), (109, 0), (119, 10), (200, 10), (220, 0), (240, 0)]
    events = [(10, 10), (15, 28), (106, 18), (109, 28), (221, 18), (230, 11)]
    flights = segment(build_log(height, events, 240))
    assert len(flights) == 1


def test_ground_run_is_not_a_flight():
    # Armed and NOT_LANDED, but the height never leaves the ground (bench test).
    height = [(0, 0), (100, 0)]
    seg = segment_log(build_log(height, [(10, 10), (15, 28), (50, 18), (60, 11)], 100, noise_m=0.05))
    assert seg.flights == ()
    assert any("dropped" in n for n in seg.notes) and any("no flight" in n for n in seg.notes)


def test_land_mode_entry_starts_land():
    height, events = one_flight()
    modes = [ModeChange(0.0, 5, "LOITER"), ModeChange(70.0, 9, "LAND")]
    flights = segment(build_log(height, events, 120, modes=modes))
    land = flights[0].phase("land")
    assert land.start_s == pytest.approx(70.0) and land.start_reason == "entry into LAND mode (held until touchdown)"


def test_parse_phase_spec_and_overrides():
    phases = parse_phase_spec("takeoff=0:200,flight=200:1250,land=1250:1500")
    assert [(p.name, p.start_s, p.end_s, p.source) for p in phases] == [
        ("takeoff", 0.0, 200.0, "override"), ("flight", 200.0, 1250.0, "override"), ("land", 1250.0, 1500.0, "override")]
    flights = flights_from_phases(" land = 5.5:6 , takeoff=1:2")
    assert len(flights) == 1 and [p.name for p in flights[0].phases] == ["takeoff", "land"]
    assert (flights[0].start_s, flights[0].end_s) == (1.0, 6.0)


@pytest.mark.parametrize("bad", ["", "takeoff", "takeoff=1", "takeoff=a:b", "takeoff=5:1", "cruise=1:2",
                                 "takeoff=1:2,takeoff=3:4", "takeoff=1:2;flight=2:3", "flight=nan:5",
                                 "flight=1:inf"])
def test_malformed_phase_spec(bad):
    with pytest.raises(UsageError, match="phase specification") as info:
        parse_phase_spec(bad)
    assert "--phases" not in str(info.value)  # a library error names no command-line option


def test_rover_gets_one_flight_phase():
    height, events = one_flight()
    log = build_log(height, events, 120)
    rover = FlightLog(messages=log.messages, formats={}, source=log.source, events=log.events,
                      arming=log.arming, vehicle="rover")
    flights = segment(rover)
    assert len(flights) == 1 and [p.name for p in flights[0].phases] == ["flight"]


# --------------------------------------------------------------------------- written .bin logs


def _write_flight(path, height_pts, events, t_end, modes=(), arm_as_ev=False):
    from flightlog.formats.dataflash_writer import write_dataflash

    t = np.arange(0.0, t_end, 0.1).round(6)
    h = profile(t, height_pts)
    n = t.size
    us = (t * 1e6).astype(np.int64)
    z = np.zeros(n, dtype=np.float32)
    up = [e[0] for e in events if e[1] == 28]
    down = [e[0] for e in events if e[1] == 18]
    airborne = np.zeros(n, dtype=bool)
    for a in up:  # hover throttle from each NOT_LANDED to the next LAND_COMPLETE
        b = min((d for d in down if d > a), default=t_end)
        airborne |= (t >= a) & (t < b)
    thr = np.where(airborne, 0.4, 0.0).astype(np.float32)
    ctun = pd.DataFrame({"TimeUS": us, "ThI": thr, "ABst": z, "ThO": thr, "ThH": z + 0.4, "DAlt": h.astype(np.float32),
                         "Alt": h.astype(np.float32), "BAlt": h.astype(np.float32), "DSAlt": z, "SAlt": z,
                         "TAlt": z, "DCRt": np.zeros(n, np.int16), "CRt": np.zeros(n, np.int16), "time_s": t})
    att = pd.DataFrame({"TimeUS": us, "DesRoll": z + 1, "Roll": z, "DesPitch": z, "Pitch": z, "DesYaw": z,
                        "Yaw": z, "AEKF": np.full(n, 3, np.uint8), "time_s": t})
    in_ev = sorted(e for e in events if arm_as_ev or e[1] not in (10, 11))
    ev_t = np.array([e[0] for e in in_ev])
    ev = pd.DataFrame({"TimeUS": (ev_t * 1e6).astype(np.int64), "Id": np.array([e[1] for e in in_ev], np.uint8),
                       "time_s": ev_t})
    arm_ev = [] if arm_as_ev else [e for e in events if e[1] in (10, 11)]
    arm_t = np.array([e[0] for e in arm_ev])
    arm = pd.DataFrame({"TimeUS": (arm_t * 1e6).astype(np.int64),
                        "ArmState": np.array([e[1] == 10 for e in arm_ev], np.uint8),
                        "ArmChecks": np.zeros(len(arm_ev), np.uint32), "Forced": np.zeros(len(arm_ev), np.uint8),
                        "Method": np.zeros(len(arm_ev), np.uint8), "time_s": arm_t})
    frames = {"CTUN": ctun, "ATT": att, "EV": ev}
    if arm_ev:
        frames["ARM"] = arm
    if modes:
        mt = np.array([m[0] for m in modes])
        frames["MODE"] = pd.DataFrame({"TimeUS": (mt * 1e6).astype(np.int64),
                                       "Mode": np.array([m[1] for m in modes], np.int8),
                                       "ModeNum": np.array([m[1] for m in modes], np.uint8),
                                       "Rsn": np.ones(len(modes), np.uint8), "time_s": mt})
    frames["MSG"] = pd.DataFrame({"TimeUS": np.array([0], np.int64), "Message": ["ArduCopter V4.5.7 (abcdef12)"],
                                  "time_s": np.array([0.0])})
    write_dataflash(path, frames)


def test_written_log_round_trip_two_flights(tmp_path):
    h1, e1 = one_flight()
    h2, e2 = one_flight(200.0)
    path = tmp_path / "two_flights.bin"
    _write_flight(path, h1[:-1] + h2[1:], e1 + e2, 330, modes=[(1.0, 5), (270.0, 9)])
    log = flightlog.read(path)
    flights = segment(log)
    assert len(flights) == 2
    # with throttle logged, touchdown is where the height reached the ground (105 s), not EV 18
    ph = phases_of(flights[0])
    assert ph["takeoff"] == (pytest.approx(14.0, abs=0.2), pytest.approx(25.0, abs=2.0))
    assert ph["land"] == (pytest.approx(85.0, abs=2.0), pytest.approx(106.0, abs=1.0))
    f2 = phases_of(flights[1])
    assert f2["takeoff"][0] == pytest.approx(214.0, abs=0.2)
    assert f2["land"][0] == pytest.approx(270.0, abs=0.01)  # LAND mode entered at 270 s and held
    assert f2["land"][1] == pytest.approx(306.0, abs=1.0)
    assert [f.ending for f in flights] == ["landed", "landed"]


def test_written_log_ev_arming_with_chatter(tmp_path):
    height, events = one_flight()
    chatter = [(14.0, 28), (14.3, 18), (15.0, 28), (103.5, 28), (104.0, 18), (104.2, 28), (106.0, 18)]
    events = [e for e in events if e[1] not in (28, 18)] + chatter
    path = tmp_path / "chatter.bin"
    _write_flight(path, height, events, 120, arm_as_ev=True)
    log = flightlog.read(path)
    assert "ARM" not in log.messages
    flights = segment(log)
    assert len(flights) == 1
    f = flights[0]
    assert (f.start_s, f.end_s) == (10.0, 110.0)
    ph = phases_of(f)
    # a 0.3 s NOT_LANDED blip (14.0-14.3 s) lifts nothing: liftoff where throttle and height rise
    assert f.liftoff_s == pytest.approx(15.0, abs=0.2)
    assert ph["flight"] == (pytest.approx(25.0, abs=2.0), pytest.approx(85.0, abs=2.0))
    assert ph["land"][1] == pytest.approx(106.0, abs=1.0)


# --------------------------------------------------------------------------- real logs

# The phases of the real logs are held to the judged truth table in tests/test_truth_table.py.


@pytest.mark.parametrize("name", ["erlerobot__pxf_plane_2014-12-05_E.BIN", "erlerobot__pxf_rover_2014-08-25_61.BIN",
                                  "amc__backend_log_80k_truncated.bin", "gridlines__kresge_01.tlog",
                                  "andy8901__log_11_2026-6-3-09-17-42.bin"])
def test_real_log_other_vehicles_do_not_crash(name):
    path = REAL_LOGS / name
    if not path.exists():
        pytest.skip(f"{path} not present")
    seg = segment_log(flightlog.read(path))
    for f in seg.flights:
        assert f.start_s <= f.phases[0].start_s <= f.phases[-1].end_s <= f.end_s + 1e-9
