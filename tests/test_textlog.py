"""Text DataFlash log reader on synthetic files: pymavlink agreement where pymavlink copes,
known answers and issues where it does not."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightlog.formats import ALWAYS_READ
from flightlog.formats.textlog import parse_textlog, read_textlog
from flightlog.log import ISSUE_BAD_FORMAT, ISSUE_BAD_LINE, ISSUE_TRUNCATED, ISSUE_UNKNOWN_TYPE

HEADER = [
    "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
    "FMT, 1, 23, PARM, QNf, TimeUS,Name,Value",
    "FMT, 2, 20, ATT, QccC, TimeUS,Roll,Pitch,Yaw",
    "FMT, 3, 7, MODE, QMBB, TimeUS,Mode,ModeNum,Rsn",
    "FMT, 4, 10, EV, B, Id",
    "FMT, 5, 70, MSG, QZ, TimeUS,Message",
]
BODY = [
    "EV, 10",  # before any timed record: takes the first time
    "PARM, 1000000, RATE_RLL_P, 0.135",
    "ATT, 1500000, 1.25, -2.5, 359.99",
    "EV, 11",  # inherits 1.5 s
    "MODE, 2000000, STABILIZE, 0, 1",
    "MSG, 2500000, ArduCopter V4.0.0 (abcdef12)",
    "ATT, 3000000, -0.01, 0.5, 0.00",
]


def _text(lines, delim=", ", newline="\r\n"):
    return newline.join(line.replace(", ", delim) for line in lines).encode() + newline.encode()


def _pymavlink_rows(path):
    from pymavlink import DFReader

    reader = DFReader.DFReader_text(str(path))
    out: dict[str, list[dict]] = {}
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        out.setdefault(m.get_type(), []).append({c: getattr(m, c) for c in m._fieldnames})
    return out


def _assert_same_as_pymavlink(path, parsed):
    expected = _pymavlink_rows(path)
    assert set(parsed.messages) == set(expected)
    for name, rows in expected.items():
        frame = parsed.messages[name]
        assert len(frame) == len(rows), name
        for col in rows[0]:
            got = frame[col].tolist()
            for k, row in enumerate(rows):
                want = row[col]
                if isinstance(want, float) and math.isnan(want):
                    assert math.isnan(got[k])
                else:
                    assert got[k] == want and type(got[k]) is type(want), (name, col, k, got[k], want)


@pytest.mark.parametrize("delim", [", ", ","])
def test_values_and_times_match_pymavlink(tmp_path, delim):
    path = tmp_path / "a.log"
    path.write_bytes(_text(HEADER + BODY, delim))
    parsed = read_textlog(path)
    assert parsed.format == "text"
    _assert_same_as_pymavlink(path, parsed)
    att = parsed.messages["ATT"]
    assert att["Roll"].tolist() == [1.25, -0.01]
    assert att["TimeUS"].dtype == np.uint64  # the dtype a binary log stores Q in
    np.testing.assert_array_equal(att["time_s"], [1.5, 3.0])
    np.testing.assert_array_equal(parsed.messages["EV"]["time_s"], [1.0, 1.5])
    assert parsed.messages["MODE"]["Mode"].tolist() == ["STABILIZE"]  # 'M' stays the raw text
    assert parsed.messages["PARM"]["Name"].tolist() == ["RATE_RLL_P"]
    # the bare-"," FMT Columns field is re-joined
    assert parsed.formats["ATT"].columns == ("TimeUS", "Roll", "Pitch", "Yaw")
    assert parsed.formats["ATT"].format == "QccC"
    assert not [i for i in parsed.issues if i.kind != "note"]


def test_timems_log_and_old_gps_t_column():
    lines = [
        "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
        "FMT, 130, 45, GPS, BIHBcLLeeEefI, Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T",
        "FMT, 131, 31, IMU, Iffffff, TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ",
        "FMT, 1, 17, ATT, cccccCC, RollIn,Roll,PitchIn,Pitch,YawIn,Yaw,NavYaw",
        "ATT, 0.00, -0.30, 0.00, -4.66, 0.00, 358.89, 358.89",
        "IMU, 66000, 0.1, 0.2, 0.3, 0.0, 0.0, -9.8",
        "ATT, 0.00, -0.39, 0.00, -4.71, 0.00, 358.90, 358.90",
        "GPS, 3, 109206800, 1774, 9, 2.42, -35.1, 149.2, 1.0, 584.0, 0.03, 202.77, 0.08, 66937",
        "ATT, 0.00, -0.49, 0.00, -4.76, 0.00, 358.92, 358.92",
    ]
    parsed = parse_textlog(_text(lines))
    np.testing.assert_array_equal(parsed.messages["ATT"]["time_s"], [66.0, 66.0, 66.937])
    np.testing.assert_array_equal(parsed.messages["GPS"]["time_s"], [66.937])  # T, not TimeMS (time of week)
    np.testing.assert_array_equal(parsed.messages["IMU"]["time_s"], [66.0])


def test_gps_without_week_number_is_nan_with_one_issue():
    lines = HEADER + [
        "FMT, 6, 45, GPS, QBIHBcLLefffB, TimeUS,Status,GMS,GWk,NSats,HDop,Lat,Lng,Alt,Spd,GCrs,VZ,U",
        "GPS, 1000000, 3, 120000, , 9, 1.2, -35.1, 149.2, 584.0, 0.1, 20.0, 0.0, 1",
        "GPS, 1200000, 3, 120200, , 9, 1.2, -35.1, 149.2, 584.0, 0.1, 20.0, 0.0, 1",
        "GPS, 1400000, 3, 120400, 2200, 9, 1.2, -35.1, 149.2, 584.0, 0.1, 20.0, 0.0, 1",
    ]
    data = _text(lines)
    parsed = parse_textlog(data)
    gps = parsed.messages["GPS"]
    assert gps["GWk"].isna().tolist() == [True, True, False]
    assert gps["GWk"].iloc[2] == 2200
    np.testing.assert_array_equal(gps["time_s"], [1.0, 1.2, 1.4])
    week_issues = [i for i in parsed.issues if "GPS.GWk" in i.message]
    assert len(week_issues) == 1 and week_issues[0].kind == ISSUE_BAD_LINE
    assert "2 value(s)" in week_issues[0].message
    assert week_issues[0].offset == data.index(b"GPS, 1000000")


def test_bad_lines_become_issues_at_their_offsets():
    short = "ATT, 1600000, 1.0"
    lines = HEADER + BODY[:3] + [short, "XYZ, 1, 2", "just words", ""] + BODY[3:]
    data = bytearray(_text(lines))
    # a line with bytes that are not UTF-8
    bad = b"MSG, 2600000, caf\xe9\r\n"
    cut = data.index(b"\nMODE, 2000000") + 1
    data[cut:cut] = bad
    data = bytes(data)
    parsed = parse_textlog(data)
    assert parsed.messages["ATT"]["TimeUS"].tolist() == [1500000, 3000000]
    assert parsed.messages["MSG"]["Message"].tolist() == ["ArduCopter V4.0.0 (abcdef12)"]
    kinds = {(i.kind, i.offset) for i in parsed.issues}
    assert (ISSUE_BAD_LINE, data.index(short.encode())) in kinds
    assert (ISSUE_BAD_LINE, data.index(b"just words")) in kinds
    assert (ISSUE_BAD_LINE, data.index(bad)) in kinds
    assert (ISSUE_UNKNOWN_TYPE, data.index(b"XYZ, 1")) in kinds
    non_utf8 = next(i for i in parsed.issues if i.offset == data.index(bad))
    assert non_utf8.length == len(bad) - 1 and "UTF-8" in non_utf8.message


def test_truncated_last_line(tmp_path):
    data = _text(HEADER + BODY)
    for cut in (data[: data.rindex(b", 0.5")], data[:-3]):  # cut inside the line, or in its last value
        path = tmp_path / "cut.log"
        path.write_bytes(cut)
        parsed = read_textlog(path)
        # a last line without its line end is dropped, exactly as pymavlink drops it
        _assert_same_as_pymavlink(path, parsed)
        assert parsed.messages["ATT"]["TimeUS"].tolist() == [1500000]
        tail = [i for i in parsed.issues if i.kind == ISSUE_TRUNCATED]
        assert len(tail) == 1 and tail[0].offset == cut.rindex(b"ATT, 3000000")
        assert tail[0].length == len(cut) - tail[0].offset


def test_extra_fields_are_ignored_like_pymavlink(tmp_path):
    path = tmp_path / "extra.log"
    path.write_bytes(_text(HEADER + BODY + ["ATT, 3100000, 1.0, 2.0, 3.0, 4.0, 5.0", "MSG, 3200000, Hello, world"]))
    parsed = read_textlog(path)
    _assert_same_as_pymavlink(path, parsed)
    assert parsed.messages["MSG"]["Message"].tolist()[-1] == "Hello"
    assert any("more values than the format" in i.message for i in parsed.issues)


def test_nul_cut_strings_and_empty_structures_match_pymavlink(tmp_path):
    lines = HEADER + ["FMT, 10, 3, STRT, , "] + BODY + ["MSG, 2700000, abc\0def"]
    path = tmp_path / "nul.log"
    path.write_bytes(_text(lines))
    parsed = read_textlog(path)
    _assert_same_as_pymavlink(path, parsed)
    assert parsed.messages["MSG"]["Message"].tolist()[-1] == "abc"
    assert parsed.formats["STRT"].columns == ()


def test_messages_filter_keeps_metadata_and_times():
    lines = [
        "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
        "FMT, 2, 20, ATT, QccC, TimeUS,Roll,Pitch,Yaw",
        "FMT, 7, 20, IMU, Qfff, TimeUS,GyrX,GyrY,GyrZ",
        "FMT, 4, 10, EV, B, Id",
        "FMT, 8, 10, CTUN, ff, Alt,DAlt",
        "IMU, 5000000, 0, 0, 0",
        "CTUN, 1.5, 2.5",
        "EV, 10",
        "ATT, 6000000, 1, 2, 3",
    ]
    parsed = parse_textlog(_text(lines), messages={"CTUN"})
    assert set(parsed.messages) == {"FMT", "EV", "CTUN"}
    assert "ATT" not in ALWAYS_READ["text"] and "IMU" not in ALWAYS_READ["text"]
    # untimed records still inherit from the (unrequested) IMU before them
    assert parsed.messages["CTUN"]["time_s"].tolist() == [5.0]
    assert parsed.messages["EV"]["time_s"].tolist() == [5.0]
    everything = parse_textlog(_text(lines))
    assert set(everything.messages) == {"FMT", "ATT", "IMU", "EV", "CTUN"}


def test_format_redefinition_and_unknown_format_char():
    lines = HEADER + [
        "ATT, 1000000, 1.0, 2.0, 3.0",
        "FMT, 2, 22, ATT, QcccB, TimeUS,Roll,Pitch,Yaw,AEKF",
        "ATT, 2000000, 1.5, 2.5, 3.5, 3",
        "FMT, 9, 22, BAD, Qw, TimeUS,What",
        "BAD, 3000000, 1",
    ]
    data = _text(lines)
    parsed = parse_textlog(data)
    att = parsed.messages["ATT"]
    assert att["TimeUS"].tolist() == [1000000, 2000000]
    assert math.isnan(att["AEKF"].iloc[0]) and att["AEKF"].iloc[1] == 3
    assert parsed.formats["ATT"].columns[-1] == "AEKF"
    assert "BAD" not in parsed.messages
    bad_fmt = [i for i in parsed.issues if i.kind == ISSUE_BAD_FORMAT]
    assert len(bad_fmt) == 1 and bad_fmt[0].offset == data.index(b"FMT, 9,")


def test_no_fmt_and_empty_input():
    for data in (b"", b"hello\nworld\n"):
        parsed = parse_textlog(data)
        assert parsed.messages == {}
        assert parsed.issues and parsed.issues[0].kind == ISSUE_BAD_LINE


def test_random_damage_never_raises():
    data = _text(HEADER + BODY * 20)
    clean = parse_textlog(data)
    total = sum(len(f) for f in clean.messages.values())
    rng = np.random.default_rng(3)
    for _ in range(40):
        damaged = bytearray(data)
        for pos in rng.integers(0, len(data), int(rng.integers(1, 8))).tolist():
            damaged[pos] = int(rng.integers(0, 256))
        cut = int(rng.integers(len(data) // 2, len(data) + 1))
        parsed = parse_textlog(bytes(damaged[:cut]))
        assert sum(len(f) for f in parsed.messages.values()) <= total + 8
        for frame in parsed.messages.values():
            assert frame["time_s"].dtype == np.float64


def test_empty_structure_fixup_on_data_lines_matches_pymavlink(tmp_path):
    lines = HEADER + ["FMT, 11, 20, QUAD, QBZZZ, TimeUS,A,B,C,D", "QUAD, 1000, 7, x, ,", "QUAD, 2000, 8, x, y, z"]
    path = tmp_path / "quad.log"
    path.write_bytes(_text(lines))
    parsed = read_textlog(path)
    _assert_same_as_pymavlink(path, parsed)
    assert parsed.messages["QUAD"]["D"].tolist() == ["", "z"]


def test_numeric_spellings_match_python_conversion_like_pymavlink(tmp_path):
    # values the compiled parser takes itself and ones it leaves to Python's float() / int()
    floats = ["0", "-0", "-0.0", "+1.5", "1.", ".5", "007.250", "1e5", "1E-05", "-2.5e+3", "0e999",
              "1e400", "-1e-400", "nan", "-inf", "1_0.5", "3.141592653589793238462643383279",
              "9007199254740993", "123456789012345678901234567890", "0.000000000000000000000001",
              "1.7976931348623157e308", "4.9e-324", "٣.٥", "12345678901234567e-22"]
    ints = ["0", "-0", "+7", "007", "1_000", "٤٢", "99999999999999999", "-999999999999999999"]
    lines = HEADER + ["FMT, 20, 30, NUMF, Qd, TimeUS,V", "FMT, 21, 30, NUMI, Qq, TimeUS,V",
                      "FMT, 22, 30, BIGQ, QQ, TimeUS,V"]
    lines += [f"NUMF, {k}, {v}" for k, v in enumerate(floats)]
    lines += [f"NUMI, {k}, {v}" for k, v in enumerate(ints)]
    lines += ["BIGQ, 1, 18446744073709551615", "BIGQ, 2, 5"]
    path = tmp_path / "numbers.log"
    path.write_bytes(_text(lines))
    parsed = read_textlog(path)
    _assert_same_as_pymavlink(path, parsed)
    got = parsed.messages["NUMF"]["V"].to_numpy()
    want = np.array([float(v) for v in floats])
    assert np.array_equal(got.view(np.int64)[~np.isnan(want)], want.view(np.int64)[~np.isnan(want)])  # bit-exact
    assert parsed.messages["NUMI"]["V"].dtype == np.int64
    assert parsed.messages["BIGQ"]["V"].tolist() == [2**64 - 1, 5]


def test_bad_numbers_are_nan_with_one_issue_per_column():
    lines = HEADER + ["ATT, 1000, 1.5, x, 2", "ATT, 2000, 1..5, 2, 3", "ATT, 3000, 4, 5, 6",
                      "EV, 1.0", "EV, 7"]
    parsed = parse_textlog(_text(lines))
    att = parsed.messages["ATT"]
    assert att["Roll"].tolist()[0] == 1.5 and math.isnan(att["Roll"].tolist()[1])
    assert math.isnan(att["Pitch"].tolist()[0]) and att["Pitch"].tolist()[1:] == [2.0, 5.0]
    ev = parsed.messages["EV"]["Id"]
    assert ev.dtype == np.float64 and math.isnan(ev.tolist()[0]) and ev.tolist()[1:] == [7.0]
    messages = [i.message for i in parsed.issues if i.kind == ISSUE_BAD_LINE]
    assert sum("ATT.Roll" in m for m in messages) == 1 and sum("ATT.Pitch" in m for m in messages) == 1
    assert any("EV.Id do not convert to a 64-bit int" in m for m in messages)


def test_odd_lines_match_pymavlink(tmp_path):
    lines = HEADER + [
        "FMT, 30, 40, LONGERNAME12, Qf, TimeUS,V",  # a name longer than 8 bytes
        "LONGERNAME12, 1000, 0.5",
        "MSG, 2000, ends in a separator\x1c",  # bytes.rstrip() keeps \x1c (str.rstrip would not)
        "MSG, 2500, trailing comma,",
        "ATT, 3000, 1, 2, 3, 4, 5",  # extra values ignored
        "ATT, 3500, 1, 2",  # too few values: skipped
        "NOPE, 1, 2",  # no FMT: skipped
        "ATT, 4000,  7, 8 , 9\t",  # spaces around values
        "PARM, 5000, ÄÖÜ_µ, 1.25",  # non-ASCII text
        "",
        "   ",
        "ATT, 6000, 1, 2, 3",
    ]
    for newline in ("\r\n", "\n"):
        path = tmp_path / "odd.log"
        path.write_bytes(_text(lines, newline=newline))
        parsed = read_textlog(path)
        _assert_same_as_pymavlink(path, parsed)
        assert parsed.messages["MSG"]["Message"].tolist()[-2:] == ["ends in a separator\x1c", "trailing comma,"]
        kinds = [i.kind for i in parsed.issues]
        assert ISSUE_UNKNOWN_TYPE in kinds and ISSUE_BAD_LINE in kinds


def test_name_longer_than_64_bytes_is_an_unknown_type():
    name = "X" * 70
    parsed = parse_textlog(_text(HEADER + [f"{name}, 1, 2", "ATT, 1000, 1, 2, 3"]))
    assert len(parsed.messages["ATT"]) == 1
    assert any(i.kind == ISSUE_UNKNOWN_TYPE and name in i.message for i in parsed.issues)
