"""The text-log and tlog readers against pymavlink on every real .log / .tlog file.

Every message type, row count and field value (and, for tlogs, the receive timestamp) must
be identical to what pymavlink returns reading the same file message by message.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from conftest import real_log_params

pymavlink = pytest.importorskip("pymavlink")


def _params(suffix: str):
    params = [p for p in real_log_params() if p.values[0] is None or p.values[0].suffix.lower() == suffix]
    if not params:
        params = [pytest.param(None, marks=pytest.mark.skip(reason=f"no {suffix} file among the real logs"))]
    return params


def _same(expected, got) -> bool:
    if isinstance(got, np.ndarray):
        got = got.tolist()
    if isinstance(expected, float) and math.isnan(expected):
        return isinstance(got, float) and math.isnan(got)
    if isinstance(expected, list):
        return isinstance(got, list) and len(got) == len(expected) and all(_same(a, b) for a, b in zip(expected, got))
    # same value and same kind of value (a str stays a str, an int an int)
    if isinstance(expected, str) or isinstance(got, str):
        return type(expected) is type(got) and expected == got
    return expected == got and isinstance(got, (int, float)) and isinstance(expected, (int, float)) and (
        isinstance(expected, float) or not isinstance(got, float))


def _compare(by_type: dict, frames: dict, *, timestamps: bool) -> None:
    assert set(frames) == set(by_type)
    for name, msgs in by_type.items():
        frame = frames[name]
        assert len(frame) == len(msgs), name
        for field in msgs[0]._fieldnames:
            column = frame[field].tolist()
            wrong = [k for k, m in enumerate(msgs) if not _same(getattr(m, field), column[k])]
            assert not wrong, (
                f"{name}.{field}: {len(wrong)} rows differ, first row {wrong[0]}: "
                f"pymavlink {getattr(msgs[wrong[0]], field)!r} vs {column[wrong[0]]!r}"
            )
        if timestamps:
            expected = np.array([m._timestamp for m in msgs])
            np.testing.assert_array_equal(frame["timestamp"].to_numpy(), expected, err_msg=name)


@pytest.mark.parametrize("path", _params(".log"))
def test_textlog_matches_pymavlink(path):
    from pymavlink import DFReader

    from flightlog.formats.textlog import read_textlog

    reader = DFReader.DFReader_text(str(path))
    by_type: dict[str, list] = {}
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        by_type.setdefault(m.get_type(), []).append(m)
    parsed = read_textlog(path)
    assert parsed.format == "text"
    _compare(by_type, parsed.messages, timestamps=False)
    for frame in parsed.messages.values():
        assert frame["time_s"].dtype == np.float64
        assert np.isfinite(frame["time_s"]).all()


@pytest.mark.parametrize("path", _params(".tlog"))
def test_tlog_matches_pymavlink(path):
    from pymavlink import mavutil

    from flightlog.formats.tlog import read_tlog

    conn = mavutil.mavlink_connection(str(path))
    by_type: dict[str, list] = {}
    unknown: dict[int, int] = {}
    try:
        while True:
            m = conn.recv_msg()
            if m is None:
                break
            if m.get_type() == "BAD_DATA":
                continue
            if m.get_type().startswith("UNKNOWN_"):
                unknown[m.get_msgId()] = unknown.get(m.get_msgId(), 0) + 1
                continue
            by_type.setdefault(m.get_type(), []).append(m)
    finally:
        conn.close()
    parsed = read_tlog(path)
    assert parsed.format == "tlog"
    # ids pymavlink's (MAVLink 1) dialect does not know are decoded by us from the v2 dialect
    frames = {name: f for name, f in parsed.messages.items()
              if parsed.formats[name].type_id not in unknown}
    for name, f in parsed.messages.items():
        if parsed.formats[name].type_id in unknown:
            assert len(f) == unknown[parsed.formats[name].type_id]
    _compare(by_type, frames, timestamps=True)
    for name, frame in parsed.messages.items():
        assert frame["time_s"].dtype == np.float64
        if "time_boot_ms" in frame:
            np.testing.assert_array_equal(frame["time_s"], frame["time_boot_ms"] / 1e3)
