"""Logging gaps, isolated stamps, the one armed-interval rule and the one tlog vehicle-rows rule."""

from __future__ import annotations

import numpy as np
import pandas as pd

from flightlog.arming import armed_intervals
from flightlog.log import ArmingChange, FlightLog, MessageFormat, SourceInfo
from flightlog.timegaps import GapParameters, find_gaps, isolated_stamps, resume_untimed, split_at_gaps
from flightlog.vehicle_rows import vehicle_rows


def _timed(t):
    return pd.DataFrame({"TimeUS": (np.asarray(t) * 1e6).astype(np.int64), "time_s": np.asarray(t, float)})


def test_gap_found_merged_and_outliers_ignored():
    t = np.concatenate([np.arange(0, 50, 0.02), np.arange(80, 120, 0.02)])
    sparse = np.array([60.0, 70.0])  # a parameter written every 10 s while disarmed
    frames = {"A": _timed(t), "P": _timed(sparse)}
    formats = {"A": MessageFormat("A", 1, "Q", ("TimeUS",)), "P": MessageFormat("P", 2, "Q", ("TimeUS",))}
    gaps, interval = find_gaps(frames, formats)
    assert interval == np.float64(0.02) or abs(interval - 0.02) < 1e-6
    (gap,) = gaps
    assert abs(gap.start_s - 49.98) < 1e-6 and gap.end_s == 80.0 and gap.records_inside == 2
    # one corrupted stamp far in the future is an isolated outlier, not a gap to resume after
    bad = t.copy()
    bad[100] = 2.0 ** 43 / 1e6
    assert isolated_stamps(bad).sum() == 1 and isolated_stamps(bad)[100]
    gaps2, _ = find_gaps({"A": _timed(bad), "P": _timed(sparse)}, formats)
    assert [(round(g.start_s, 2), g.end_s) for g in gaps2] == [(49.98, 80.0)]
    # nothing shorter than the floor is a gap
    assert find_gaps({"A": _timed(np.arange(0, 10, 0.5))}, formats, GapParameters(min_gap_s=1.0))[0] == ()


def test_untimed_arming_takes_the_resumption_time():
    t = np.concatenate([np.arange(0, 50, 0.1), np.arange(80, 100, 0.1)])
    last = float(t[t < 50][-1])
    ev = pd.DataFrame({"Id": np.array([10, 11, 10, 15], np.uint8), "time_s": [1.0, last, last, 80.0]})
    mode = pd.DataFrame({"Mode": np.array([0, 0], np.uint8), "time_s": [1.0, last]})
    frames = {"A": _timed(t), "EV": ev, "MODE": mode}
    formats = {"A": MessageFormat("A", 1, "Q", ("TimeUS",)), "EV": MessageFormat("EV", 2, "B", ("Id",)),
               "MODE": MessageFormat("MODE", 3, "B", ("Mode",))}
    gaps, _ = find_gaps(frames, formats)
    out, moved = resume_untimed(frames, formats, gaps)
    # the DISARMED written before the pause stays; the ARMED (and what follows it) moves
    assert out["EV"]["time_s"].tolist() == [1.0, last, 80.0, 80.0]
    assert out["MODE"]["time_s"].tolist() == [1.0, 80.0]
    assert moved[gaps[0]] == 2
    first = split_at_gaps(np.array([10.0, last, 80.0, 81.0]), gaps)
    assert first.tolist() == [False, False, True, False]


def test_one_armed_interval_rule():
    src = SourceInfo("a.bin", "dataflash", 0)
    frames = {"A": _timed(np.arange(0, 100, 1.0))}
    log = FlightLog(messages=frames, formats={}, source=src,
                    arming=(ArmingChange(20.0, False, "ARM"), ArmingChange(30.0, True, "ARM"),
                            ArmingChange(40.0, False, "ARM"), ArmingChange(60.0, True, "ARM")))
    got = [(i.start_s, i.end_s, i.start_reason, i.end_reason) for i in armed_intervals(log)]
    assert got == [(0.0, 20.0, "log starts while armed", "disarmed (ARM)"),
                   (30.0, 40.0, "armed (ARM)", "disarmed (ARM)"),
                   (60.0, 99.0, "armed (ARM)", "log ends while armed")]
    assert log.armed_intervals() == [(a, b) for a, b, _, _ in got]


def test_vehicle_rows_one_rule():
    hb = pd.DataFrame({"sysid": [1, 1, 255, 1], "compid": [1, 1, 190, 1], "autopilot": [3, 3, 8, 3],
                       "base_mode": [0, 128, 0, 0], "timestamp": [1.0, 2.0, 2.5, 3.0], "time_s": [1.0, 2.0, 2.5, 3.0]})
    att = pd.DataFrame({"sysid": [1, 255, 1, 1], "compid": [1, 190, 154, 1], "roll": [0.1, 9.0, 8.0, 0.2],
                        "timestamp": [1.0, 1.5, 2.0, 3.0], "time_s": [1.0, 1.5, 2.0, 3.0]})
    rows = vehicle_rows({"HEARTBEAT": hb, "ATTITUDE": att}, "ATTITUDE")
    assert rows["roll"].tolist() == [0.1, 0.2]  # the vehicle's autopilot, not the GCS nor a gimbal
    assert vehicle_rows({"HEARTBEAT": hb, "ATTITUDE": att}, "ATTITUDE", component=None)["roll"].tolist() == \
        [0.1, 8.0, 0.2]
    # without heartbeats: not the ground station's own packets
    assert vehicle_rows({"ATTITUDE": att}, "ATTITUDE")["roll"].tolist() == [0.1, 0.2]


def test_vehicle_rows_drop_a_boot_that_never_armed():
    # boot 1 (receive time 0-10 s) never armed; the vehicle reboots, boot 2's time_s starts again
    t1, t2 = np.arange(0, 10, 1.0), np.arange(0, 10, 1.0)
    hb = pd.DataFrame({"sysid": 1, "compid": 1, "autopilot": 3,
                       "base_mode": np.r_[np.zeros(10), np.r_[np.zeros(3), np.full(7, 128)]].astype(int),
                       "timestamp": np.r_[t1, t2 + 20], "time_s": np.r_[t1 + 100, t2]})
    att = pd.DataFrame({"sysid": 1, "compid": 1, "roll": np.r_[np.full(10, 1.0), np.full(10, 2.0)],
                        "timestamp": np.r_[t1, t2 + 20], "time_s": np.r_[t1 + 100, t2]})
    rows = vehicle_rows({"HEARTBEAT": hb, "ATTITUDE": att}, "ATTITUDE")
    assert set(rows["roll"]) == {2.0} and len(rows) == 10
