"""DataFlash writer: read -> write -> read identity, pymavlink agreement, layouts, errors."""

from __future__ import annotations

import array
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import REPO, real_log_paths
from flightlog.errors import WriteError
from flightlog.formats.dataflash import read_dataflash
from flightlog.formats.dataflash_writer import GENERATED, write_dataflash
from flightlog.formats.dfformat import SCALE
from flightlog.formats.standard_formats import STANDARD_FORMATS
from flightlog.formats.timecheck import BACKWARDS_TOLERANCE_S
from flightlog.log import MessageFormat

SAMPLE = REPO / "sample_logs" / "sample_copter.bin"


def _fmt(name: str, type_id: int, fmt: str, columns: str) -> MessageFormat:
    return MessageFormat(name=name, type_id=type_id, format=fmt, columns=tuple(columns.split(",")))


def _frame(time_us, **columns) -> pd.DataFrame:
    time_us = np.asarray(time_us, dtype=np.uint64)
    frame = pd.DataFrame({"TimeUS": time_us, **columns})
    frame["time_s"] = time_us / 1e6
    return frame


def _assert_same_frames(original, reread, skip=GENERATED):
    for name, frame in original.items():
        if name in skip:
            continue
        assert name in reread, f"{name} missing after the round trip"
        pd.testing.assert_frame_equal(frame.reset_index(drop=True), reread[name].reset_index(drop=True),
                                      check_exact=True, obj=name)


def _pymavlink_messages(path: Path) -> dict[str, list[dict]]:
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    out: dict[str, list[dict]] = {}
    while True:
        msg = reader.recv_msg()
        if msg is None:
            break
        name = msg.get_type()
        if name in GENERATED:
            continue
        out.setdefault(name, []).append({c: getattr(msg, c) for c in msg.get_fieldnames()})
    return out


def _same_value(ours, theirs) -> bool:
    if isinstance(theirs, array.array):
        return list(theirs) == [int(v) for v in ours]
    if isinstance(theirs, float) and math.isnan(theirs):
        return isinstance(ours, (float, np.floating)) and math.isnan(ours)
    return ours == theirs


def _assert_pymavlink_agrees(path: Path, frames) -> None:
    theirs = _pymavlink_messages(path)
    for name, frame in frames.items():
        if name in GENERATED:
            continue
        rows = theirs.get(name, [])
        assert len(rows) == len(frame), f"{name}: pymavlink reads {len(rows)} rows, we wrote {len(frame)}"
        for column in rows[0] if rows else []:
            ours = frame[column].tolist()
            bad = [k for k, (a, b) in enumerate(zip(ours, (r[column] for r in rows))) if not _same_value(a, b)]
            assert not bad, f"{name}.{column} row {bad[0]}: ours {ours[bad[0]]!r}, pymavlink {rows[bad[0]][column]!r}"


# --------------------------------------------------------------------------- synthetic logs
def _every_char_log() -> tuple[dict[str, pd.DataFrame], dict[str, MessageFormat]]:
    """One frame per format character family, with edge values."""
    rng = np.random.default_rng(7)
    n = 50
    t = 1_000_000 + np.arange(n, dtype=np.uint64) * 20_000
    ints = _frame(t,
                  b=rng.integers(-128, 128, n).astype(np.int8), B=rng.integers(0, 256, n).astype(np.uint8),
                  h=rng.integers(-2**15, 2**15, n).astype(np.int16), H=rng.integers(0, 2**16, n).astype(np.uint16),
                  i=rng.integers(-2**31, 2**31, n).astype(np.int32), I=rng.integers(0, 2**32, n).astype(np.uint32),
                  q=rng.integers(-2**62, 2**62, n).astype(np.int64), M=rng.integers(-128, 128, n).astype(np.int8))
    floats = _frame(t + 5,
                    f=rng.standard_normal(n).astype(np.float32), d=rng.standard_normal(n) * 1e6,
                    g=rng.standard_normal(n).astype(np.float16))
    floats.loc[3, "f"] = np.nan
    floats.loc[4, "d"] = np.inf
    # scaled chars: values exactly as pymavlink makes them from a stored integer
    stored = {c: rng.integers(-30000, 30000, n) for c in "ce"} | {c: rng.integers(0, 60000, n) for c in "CE"}
    stored["L"] = rng.integers(-1_800_000_000, 1_800_000_000, n)
    scaled = _frame(t + 7, **{c: stored[c] / (1 / SCALE[c]) for c in "cCeEL"})
    strings = _frame(t[:5] + 9, n4=["ABCD", "x", "", "é", "NaN"], N16=["SIXTEEN_CHARS_16", "a b", "", "ü", "z"],
                     Z64=["M" * 64, "text with spaces", "", "caf\u00e9", "pre-arm: failure"])
    arrays = _frame(t[:3] + 11, a=[array.array("h", rng.integers(-2**15, 2**15, 32).tolist()) for _ in range(3)])
    frames = {"INTS": ints, "FLTS": floats, "SCAL": scaled, "STRS": strings, "ARRS": arrays}
    formats = {
        "INTS": _fmt("INTS", 201, "QbBhHiIqM", "TimeUS,b,B,h,H,i,I,q,M"),
        "FLTS": _fmt("FLTS", 202, "Qfdg", "TimeUS,f,d,g"),
        "SCAL": _fmt("SCAL", 203, "QcCeEL", "TimeUS,c,C,e,E,L"),
        "STRS": _fmt("STRS", 204, "QnNZ", "TimeUS,n4,N16,Z64"),
        "ARRS": _fmt("ARRS", 205, "Qa", "TimeUS,a"),
    }
    return frames, formats


def test_every_format_char_round_trips_exactly(tmp_path):
    frames, formats = _every_char_log()
    path = tmp_path / "chars.bin"
    size = write_dataflash(path, frames, formats)
    assert size == path.stat().st_size
    parsed = read_dataflash(path)
    expected = dict(frames)
    expected["ARRS"] = frames["ARRS"].assign(a=[np.asarray(v) for v in frames["ARRS"]["a"]])
    reread = dict(parsed.messages)
    reread["ARRS"] = reread["ARRS"].assign(a=[np.asarray(v) for v in reread["ARRS"]["a"]])
    for name in ("INTS", "FLTS", "SCAL", "STRS"):
        pd.testing.assert_frame_equal(frames[name], reread[name], check_exact=True, check_dtype=False, obj=name)
    assert [list(v) for v in expected["ARRS"]["a"]] == [list(v) for v in reread["ARRS"]["a"]]
    assert {n: parsed.formats[n].type_id for n in formats} == {n: f.type_id for n, f in formats.items()}


def test_pymavlink_reads_what_we_write(tmp_path):
    frames, formats = _every_char_log()
    path = tmp_path / "chars.bin"
    write_dataflash(path, frames, formats)
    _assert_pymavlink_agrees(path, frames)


def test_scaled_values_are_exact_through_pymavlink_divisor(tmp_path):
    stored = np.arange(-32768, 32768, 7, dtype=np.int64)
    values = stored / (1 / 0.01)  # what pymavlink reads from these integers
    frame = _frame(np.arange(stored.size, dtype=np.uint64) * 1000 + 1, c=values)
    path = tmp_path / "c.bin"
    write_dataflash(path, {"CC": frame}, {"CC": _fmt("CC", 10, "Qc", "TimeUS,c")})
    raw = np.fromfile(path, dtype=np.uint8)
    reread = read_dataflash(path).messages["CC"]
    np.testing.assert_array_equal(reread["c"].to_numpy(), values)
    # the stored integers are the original ones (record = 3 header + 8 TimeUS + 2 value bytes)
    body = raw[-stored.size * 13:].reshape(-1, 13)
    np.testing.assert_array_equal(body[:, 11:13].copy().view("<i2").ravel(), stored)


def test_untimed_records_inherit_the_time_of_the_record_before(tmp_path):
    timed = _frame([1_000_000, 2_000_000, 3_000_000], X=np.array([1, 2, 3], dtype=np.uint8))
    untimed = pd.DataFrame({"Id": np.array([7, 8], dtype=np.uint8), "time_s": [2.0, 3.0]})
    formats = {"TIMD": _fmt("TIMD", 20, "QB", "TimeUS,X"), "EV": _fmt("EV", 21, "B", "Id")}
    path = tmp_path / "inherit.bin"
    write_dataflash(path, {"EV": untimed, "TIMD": timed}, formats)
    reread = read_dataflash(path).messages
    pd.testing.assert_frame_equal(reread["EV"], untimed, check_exact=True)
    pd.testing.assert_frame_equal(reread["TIMD"], timed, check_exact=True)


def test_rows_keep_their_order_when_time_goes_backwards(tmp_path):
    # steps back of less than a second (larger ones are damage to the reader: flightlog.formats.timecheck)
    a = _frame([5_000_000, 4_200_000, 6_000_000], V=np.array([1.0, 2.0, 3.0], dtype=np.float32))
    b = _frame([4_600_000, 5_500_000], V=np.array([9.0, 8.0], dtype=np.float32))
    formats = {"AAA": _fmt("AAA", 30, "Qf", "TimeUS,V"), "BBB": _fmt("BBB", 31, "Qf", "TimeUS,V")}
    path = tmp_path / "back.bin"
    write_dataflash(path, {"AAA": a, "BBB": b}, formats)
    _assert_same_frames({"AAA": a, "BBB": b}, read_dataflash(path).messages)


def test_inferred_layout_from_dtypes(tmp_path):
    n = 4
    frame = pd.DataFrame({
        "time_s": [0.5, 1.0, 1.5, 2.0],
        "F32": np.arange(n, dtype=np.float32), "F64": np.linspace(0, 1, n), "I8": np.arange(n, dtype=np.int8),
        "U16": np.arange(n, dtype=np.uint16), "I64": np.arange(n, dtype=np.int64) - 2**40,
        "Name": pd.Series(["a", "bb", "ccc", "dddd"], dtype="str"),
        "Long": ["x" * 40] * n,
    })
    path = tmp_path / "infer.bin"
    write_dataflash(path, {"SIM": frame})
    parsed = read_dataflash(path)
    fmt = parsed.formats["SIM"]
    assert fmt.format == "QfdbHqNZ"
    assert fmt.columns == ("TimeUS", "F32", "F64", "I8", "U16", "I64", "Name", "Long")
    reread = parsed.messages["SIM"]
    np.testing.assert_array_equal(reread["TimeUS"].to_numpy(), [500_000, 1_000_000, 1_500_000, 2_000_000])
    pd.testing.assert_frame_equal(reread.drop(columns="TimeUS"), frame[reread.columns.drop("TimeUS")],
                                  check_exact=True, check_dtype=False)


def test_standard_layouts_and_units_are_used_for_known_names(tmp_path):
    att_fmt = STANDARD_FORMATS["ATT"]
    n = 3
    att = _frame([1000, 2000, 3000], **{c: np.full(n, 1.5, dtype=np.float32) for c in att_fmt.columns[1:-1]},
                 AEKF=np.full(n, 3, dtype=np.uint8))
    path = tmp_path / "std.bin"
    write_dataflash(path, {"ATT": att})
    parsed = read_dataflash(path)
    fmt = parsed.formats["ATT"]
    assert (fmt.type_id, fmt.format, fmt.columns) == (att_fmt.type_id, att_fmt.format, att_fmt.columns)
    assert fmt.units == att_fmt.units
    assert fmt.multipliers[1:] == att_fmt.multipliers[1:]
    assert fmt.multipliers[0] == pytest.approx(1e-6)


def test_type_ids_are_unique_and_kept_when_free(tmp_path):
    frames = {name: _frame([1000], V=np.array([1.0], dtype=np.float32)) for name in ("AA", "BB", "CC")}
    formats = {"AA": _fmt("AA", 40, "Qf", "TimeUS,V"), "BB": _fmt("BB", 40, "Qf", "TimeUS,V"),
               "CC": _fmt("CC", 128, "Qf", "TimeUS,V")}
    path = tmp_path / "ids.bin"
    write_dataflash(path, frames, formats)
    ids = {n: f.type_id for n, f in read_dataflash(path).formats.items()}
    assert ids["AA"] == 40
    assert len({ids["AA"], ids["BB"], ids["CC"], ids["FMT"]}) == 4
    assert ids["FMT"] == 128


@pytest.mark.parametrize("frame, fmt, match", [
    (_frame([1], X=np.array([300])), _fmt("BAD", 50, "QB", "TimeUS,X"), r"BAD\.X: value 300 out of range"),
    (_frame([1], X=np.array([np.nan])), _fmt("BAD", 50, "QH", "TimeUS,X"), r"BAD\.X: NaN"),
    (_frame([1], X=np.array([1.5])), _fmt("BAD", 50, "Qi", "TimeUS,X"), r"BAD\.X: value 1\.5 is not an integer"),
    (_frame([1], X=np.array([400.0])), _fmt("BAD", 50, "Qc", "TimeUS,X"), r"BAD\.X: value 400\.0 \(stored 40000\) out of range"),
    (_frame([1], X=np.array([1e39])), _fmt("BAD", 50, "Qf", "TimeUS,X"), r"BAD\.X: value .* out of range"),
    (_frame([1], X=["seventeen chars!!"]), _fmt("BAD", 50, "QN", "TimeUS,X"), r"BAD\.X: string .* 17 bytes"),
    (_frame([1], Y=np.array([1])), _fmt("BAD", 50, "QB", "TimeUS,X"), r"BAD: frame has no column 'X'"),
    (_frame([1], X=np.array([1])), _fmt("TOOLONG", 50, "QB", "TimeUS,X"), r"TOOLONG.*1 to 4 characters"),
    (_frame([1], X=np.array([1])), _fmt("BAD", 50, "QB", "TimeUS"), r"BAD: format 'QB' has 2 fields"),
])
def test_bad_values_raise_write_error_naming_the_column(tmp_path, frame, fmt, match):
    with pytest.raises(WriteError, match=match):
        write_dataflash(tmp_path / "bad.bin", {fmt.name: frame}, {fmt.name: fmt})


def test_long_simulated_flight_round_trips(tmp_path):
    n = 1500 * 400  # 1500 s at 400 Hz
    rng = np.random.default_rng(1)
    t_us = np.arange(n, dtype=np.uint64) * 2500 + 1000
    att_fmt, rate_fmt = STANDARD_FORMATS["ATT"], STANDARD_FORMATS["RATE"]
    att = _frame(t_us, **{c: rng.standard_normal(n).astype(np.float32) for c in att_fmt.columns[1:-1]},
                 AEKF=np.full(n, 3, dtype=np.uint8))
    rate = _frame(t_us + 100, **{c: rng.standard_normal(n).astype(np.float32) for c in rate_fmt.columns[1:]})
    path = tmp_path / "long.bin"
    write_dataflash(path, {"ATT": att, "RATE": rate})  # its speed: bench/replay.py ("simulate CLI")
    reread = read_dataflash(path).messages
    _assert_same_frames({"ATT": att, "RATE": rate}, reread)


# --------------------------------------------------------------------------- real logs
REAL_BIN = [p for p in real_log_paths() if p.suffix.lower() == ".bin"]


@pytest.mark.real_logs
@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in REAL_BIN] or
                         [pytest.param(None, marks=pytest.mark.skip(reason="real logs not present"))])
def test_real_log_read_write_read_is_identical(tmp_path, path):
    parsed = read_dataflash(path)
    out = tmp_path / "copy.bin"
    write_dataflash(out, parsed.messages, parsed.formats)
    again = read_dataflash(out)
    # every frame, the log's own FMT, UNIT, MULT and FMTU rows included
    _assert_same_frames(parsed.messages, again.messages, skip={"FMT"})
    assert set(again.messages) == set(parsed.messages)
    fmt, fmt_again = parsed.messages["FMT"], again.messages["FMT"]
    pd.testing.assert_frame_equal(fmt.drop(columns="time_s"), fmt_again.drop(columns="time_s"), check_exact=True)
    # the one documented exception: where time runs back across types around an FMT row (the
    # writer orders records by time), its inherited time_s comes back as a neighbour's time
    moved = fmt["time_s"].to_numpy() != fmt_again["time_s"].to_numpy()
    shift = fmt["time_s"].to_numpy()[moved] - fmt_again["time_s"].to_numpy()[moved]
    assert np.all(np.abs(shift) < BACKWARDS_TOLERANCE_S), shift
    for name, fmt in parsed.formats.items():
        if name in GENERATED or name not in parsed.messages:
            continue
        new = again.formats[name]
        assert (new.format, new.columns, new.type_id) == (fmt.format, fmt.columns, fmt.type_id), name
        if fmt.units:
            assert new.units == fmt.units, name
            assert new.instance_column == fmt.instance_column, name


SMALLEST_BIN = sorted(REAL_BIN, key=lambda p: p.stat().st_size)[:2]  # a 4.6 and a 3.2 log today


@pytest.mark.real_logs
@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in SMALLEST_BIN] or
                         [pytest.param(None, marks=pytest.mark.skip(reason="real logs not present"))])
def test_pymavlink_reads_our_copy_of_a_real_log(tmp_path, path):
    parsed = read_dataflash(path)
    out = tmp_path / "copy.bin"
    write_dataflash(out, parsed.messages, parsed.formats)
    _assert_pymavlink_agrees(out, parsed.messages)


# --------------------------------------------------------------------------- sample log
def test_sample_log_is_reproducible_and_valid(tmp_path):
    assert SAMPLE.exists(), "run: python scripts/make_sample_log.py"
    out = tmp_path / "sample.bin"
    subprocess.run([sys.executable, str(REPO / "scripts" / "make_sample_log.py"), "--output", str(out)],
                   check=True, capture_output=True, cwd=tmp_path)
    assert out.read_bytes() == SAMPLE.read_bytes(), "sample_logs/sample_copter.bin is stale: regenerate it"
    assert SAMPLE.stat().st_size < 2_000_000
    import flightlog

    log = flightlog.read(SAMPLE)
    assert log.issues == ()
    assert log.firmware.string == "ArduCopter V4.5.7 (2a3dc4b7)"
    assert [m.name for m in log.modes] == ["LOITER", "AUTO", "LAND"]
    assert [e.id for e in log.events] == [10, 28, 18, 11]
    assert log.armed_intervals() == [(10.0, 107.0)]
    assert log.params["FRAME_CLASS"] == 1 and log.params["FRAME_TYPE"] == 1
    assert len(log.params) > 200 and any(n.startswith("ATC_") for n in log.params)
    att = log.messages["ATT"]
    rate_hz = 1 / np.median(np.diff(att["time_s"]))
    assert rate_hz == pytest.approx(50.0)
    ctun = log.messages["CTUN"]
    assert ctun["Alt"].max() == pytest.approx(8.0, abs=0.2)
    assert 0 < (ctun["DAlt"] - ctun["Alt"]).abs().mean() < 0.2
    _assert_pymavlink_agrees(SAMPLE, log.messages)


def test_a_flightlog_is_written_back_with_its_own_formats(tmp_path):
    import flightlog

    log = flightlog.read(SAMPLE)
    out = tmp_path / "again.bin"
    write_dataflash(out, log)
    again = flightlog.read(out)
    _assert_same_frames(log.messages, again.messages)
    assert (again.params, again.modes, again.events, again.arming) == (log.params, log.modes, log.events, log.arming)
    assert again.units("CTUN") == log.units("CTUN")


@pytest.mark.real_logs
def test_text_log_converts_to_binary_with_mode_names_as_numbers(tmp_path):
    import flightlog

    text_logs = [p for p in real_log_paths() if p.suffix.lower() == ".log"]
    if not text_logs:
        pytest.skip("no real text log present")
    log = flightlog.read(text_logs[0])
    out = tmp_path / "from_text.bin"
    write_dataflash(out, log)
    again = flightlog.read(out)
    assert [m.name for m in again.modes] == [m.name for m in log.modes]
    for name, frame in log.messages.items():
        if name in GENERATED or name == "MODE":
            continue
        # text values are decimal strings: an 'f' field keeps them to float32 precision
        pd.testing.assert_frame_equal(frame, again.messages[name], check_dtype=False, rtol=1e-6, obj=name)


def test_mavlink_names_cannot_be_written(tmp_path):
    frame = pd.DataFrame({"time_s": [1.0], "roll": np.array([0.1], dtype=np.float32)})
    with pytest.raises(WriteError, match="ATTITUDE.*MAVLink message name.*1 to 4 characters"):
        write_dataflash(tmp_path / "x.bin", {"ATTITUDE": frame})
    assert not (tmp_path / "x.bin").exists()


def test_a_tlog_is_refused_before_anything_is_written(tmp_path):
    tlogs = [p for p in real_log_paths() if p.suffix.lower() == ".tlog"]
    if not tlogs:
        pytest.skip("no real tlog present")
    import flightlog

    with pytest.raises(WriteError, match="MAVLink telemetry log.*nothing was written"):
        write_dataflash(tmp_path / "x.bin", flightlog.read(tlogs[0]))
    assert not (tmp_path / "x.bin").exists()


def test_a_value_out_of_range_writes_nothing(tmp_path):
    frames = {"AAA": _frame([1_000_000], V=np.array([300], dtype=np.int64))}
    with pytest.raises(WriteError, match="AAA.V"):
        write_dataflash(tmp_path / "x.bin", frames, {"AAA": _fmt("AAA", 30, "QB", "TimeUS,V")})
    assert not (tmp_path / "x.bin").exists()


def test_own_fmt_rows_round_trip_and_changed_frames_get_new_ones(tmp_path):
    log = read_dataflash(SAMPLE)
    write_dataflash(tmp_path / "same.bin", log)
    again = read_dataflash(tmp_path / "same.bin")
    for name in ("FMT", "UNIT", "MULT", "FMTU"):
        pd.testing.assert_frame_equal(log.messages[name], again.messages[name], check_exact=True, obj=name)
    frames = dict(log.messages)
    frames["ATT"] = frames["ATT"].drop(columns="AEKF")  # no longer the layout the FMT rows give
    with pytest.warns(UserWarning, match="FMT frame does not define ATT"):
        write_dataflash(tmp_path / "changed.bin", frames)
    changed = read_dataflash(tmp_path / "changed.bin")
    assert "AEKF" not in changed.messages["ATT"].columns
    assert changed.messages["ATT"]["Roll"].equals(log.messages["ATT"]["Roll"])


def test_a_name_with_two_layouts_is_refused(tmp_path):
    from logbytes import FMT_FMT, fmt_record, record

    from flightlog.formats.dataflash import parse_dataflash

    data = b"".join([FMT_FMT, fmt_record(220, "AAA", "QB", "TimeUS,X"), record(220, "QB", 1, 1),
                     fmt_record(221, "AAA", "QBh", "TimeUS,X,Z"), record(221, "QBh", 2, 2, -4)])
    with pytest.raises(WriteError, match="AAA: logged with 2 different layouts"):
        write_dataflash(tmp_path / "x.bin", parse_dataflash(data))
    assert not (tmp_path / "x.bin").exists()


def test_frames_without_time_s_are_interleaved_by_their_timeus(tmp_path):
    a = pd.DataFrame({"TimeUS": np.array([1, 3, 5], dtype=np.uint64), "V": np.array([1, 2, 3], dtype=np.uint8)})
    b = pd.DataFrame({"TimeUS": np.array([2, 4], dtype=np.uint64), "V": np.array([9, 8], dtype=np.uint8)})
    formats = {"AAA": _fmt("AAA", 30, "QB", "TimeUS,V"), "BBB": _fmt("BBB", 31, "QB", "TimeUS,V")}
    path = tmp_path / "order.bin"
    write_dataflash(path, {"AAA": a, "BBB": b}, formats)
    body = np.fromfile(path, dtype=np.uint8)[-5 * 12:].reshape(5, 12)
    assert body[:, 2].tolist() == [30, 31, 30, 31, 30]  # type ids in time order
    assert body[:, 3:11].copy().view("<u8").ravel().tolist() == [1, 2, 3, 4, 5]
