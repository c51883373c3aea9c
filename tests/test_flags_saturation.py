"""Saturation flags: MOTB.ThLimit is the throttle limit (1 = none), motors at the top of their range.

Known answers on written logs: a flight with ThLimit 1 throughout has no thrust-limit flag; a
2 s stretch at 0.8 gives exactly one flag over that stretch; pre-3.4 parameter sets (no
MOT_SPIN_*/MOT_THST_EXPO) drive the motors to the top of RC3's range.
"""

from __future__ import annotations

import numpy as np

from analysis_logs import flight_frames, read_quiet, write
from flightlog import ardupilot
from flightlog.evaluation.flags import saturation_flags


def _thrust_limit_flags(log):
    return [f for f in saturation_flags(log) if "ThLimit" in f.message]


def test_no_flag_while_nothing_limits_the_throttle(tmp_path):
    log = read_quiet(write(tmp_path / "free.bin", flight_frames()))
    assert np.all(log.messages["MOTB"]["ThLimit"].to_numpy() == 1.0)
    assert _thrust_limit_flags(log) == []


def test_a_limited_stretch_is_one_flag_over_that_stretch(tmp_path):
    frames = flight_frames()
    t = frames["MOTB"]["TimeUS"].to_numpy() / 1e6
    frames["MOTB"]["ThLimit"] = np.where((t > 40) & (t < 42), 0.8, 1.0).astype(np.float32)
    flags = _thrust_limit_flags(read_quiet(write(tmp_path / "limited.bin", frames)))
    assert len(flags) == 1
    assert abs(flags[0].start_s - 40.1) < 0.11 and abs(flags[0].end_s - 41.9) < 0.11


def test_spin_max_by_generation():
    assert ardupilot.spin_max({"MOT_SPIN_MAX": 0.9, "MOT_SPIN_MIN": 0.15}) == 0.9
    assert ardupilot.spin_max({"MOT_SPIN_MIN": 0.15, "MOT_THST_EXPO": 0.65}) == 0.95  # 3.4+, default
    assert ardupilot.spin_max({"RC3_MIN": 1100.0, "RC3_MAX": 1900.0, "THR_MAX": 1000.0}) == 1.0  # 3.2/3.3
