"""The DataFlash reader on hand-built logs (bytes made with struct here, not by the writer)."""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from flightlog.errors import UnreadableLogError
from flightlog.formats.dataflash import parse_dataflash, read_dataflash, record_index
from flightlog.log import ISSUE_BAD_FORMAT, ISSUE_UNKNOWN_TYPE
from logbytes import FMT_FMT, fmt_record, record

# every format character, spread over two messages (at most 16 fields each)
F1 = "QbBhHiIfdgnNZcCe"
C1 = "TimeUS,b,B,h,H,i,I,f,d,g,n,N,Z,c,C,e"
F2 = "QELMqa"
C2 = "TimeUS,E,L,M,q,a"
ARR = list(range(-16, 16))


def all_chars_log() -> bytes:
    out = [FMT_FMT, fmt_record(200, "TST1", F1, C1), fmt_record(201, "TST2", F2, C2),
           fmt_record(202, "FILE", "QZ", "TimeUS,Data")]
    for k in range(3):
        t = 1_000_000 * (k + 1)
        out.append(record(200, F1, t, -5 - k, 250, -30000, 65000, -2_000_000_000, 4_000_000_000,
                          1.1 + k, 2.2 + k, 0.333 + k, b"ab", "h\u00e9llo".encode(), b"x\x00garbage",
                          -12345, 54321, -7 - k))
        out.append(record(201, F2, t + 500, 4_000_000_001, -1_234_567_891, 200, -(2**62), ARR))
        out.append(record(202, "QZ", t + 700, b"bin\x00ary"))
    return b"".join(out)


def test_every_format_char_is_valued_like_pymavlink():
    log = parse_dataflash(all_chars_log())
    t1, t2, f = log.messages["TST1"], log.messages["TST2"], log.messages["FILE"]
    assert list(t1.columns) == C1.split(",") + ["time_s"]
    assert len(t1) == len(t2) == len(f) == 3
    row = t1.iloc[0]
    assert row["b"] == -5 and row["B"] == 250 and row["h"] == -30000 and row["H"] == 65000
    assert row["i"] == -2_000_000_000 and row["I"] == 4_000_000_000
    assert row["f"] == np.float32(1.1) and t1["f"].dtype == np.float32
    assert row["d"] == 2.2 and row["g"] == np.float16(0.333)
    assert row["n"] == "ab" and row["N"] == "h\u00e9llo" and row["Z"] == "x"
    # scaled chars: value / (1 / scale), not value * scale
    assert row["c"] == -12345 / (1 / 0.01) and row["C"] == 54321 / (1 / 0.01) and row["e"] == -7 / (1 / 0.01)
    r2 = t2.iloc[0]
    assert r2["E"] == 4_000_000_001 / (1 / 0.01) and r2["L"] == -1_234_567_891 / (1 / 1e-7)
    assert r2["M"] == 200 - 256  # the mode byte is read signed, as pymavlink does
    assert r2["q"] == -(2**62)
    assert r2["a"].dtype == np.int16 and r2["a"].tolist() == ARR
    assert f["Data"].iloc[0] == b"bin\x00ary" + b"\x00" * 57  # FILE data stays raw, not NUL-cut
    assert t1["time_s"].tolist() == [1.0, 2.0, 3.0]
    assert log.issues == []


def test_hand_built_log_matches_pymavlink(tmp_path):
    from pymavlink.DFReader import DFReader_binary

    path = tmp_path / "all.bin"
    path.write_bytes(all_chars_log())
    ours = read_dataflash(path)
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        reader = DFReader_binary(str(path))
        rows = {}
        while (m := reader.recv_msg()) is not None:
            rows.setdefault(m.get_type(), []).append({c: getattr(m, c) for c in m._fieldnames})
    for name, theirs in rows.items():
        frame = ours.messages[name]
        assert len(frame) == len(theirs)
        for k, want in enumerate(theirs):
            for col, value in want.items():
                got = frame[col].iloc[k]
                if col == "a":
                    assert list(got) == list(value)
                else:
                    assert got == value and type(value)(got) == value, (name, col)


def test_string_decoding_falls_back_to_latin1_before_cutting_at_nul():
    bad_utf8_after_nul = b"\xc3\xa9t\xc3\xa9\x00\xff\xfe"  # "été" then garbage that is not UTF-8
    data = FMT_FMT + fmt_record(210, "STR", "QN", "TimeUS,S") + record(210, "QN", 5, bad_utf8_after_nul)
    value = parse_dataflash(data).messages["STR"]["S"].iloc[0]
    assert value == bad_utf8_after_nul.decode("ISO-8859-1").split("\0")[0]  # like pymavlink
    assert value != "été"


def test_fmt_later_in_file_is_known_at_earlier_records():
    data = (FMT_FMT + record(211, "QH", 1_000, 7) + fmt_record(211, "LATE", "QH", "TimeUS,V")
            + record(211, "QH", 2_000, 8))
    log = parse_dataflash(data)
    assert log.messages["LATE"]["V"].tolist() == [7, 8]
    # FMT records carry no time: they inherit the previous timed record's, leading ones the first
    assert log.messages["FMT"]["time_s"].tolist() == [0.001, 0.001]


def test_units_multipliers_and_instance_column():
    unit = fmt_record(177, "UNIT", "QbZ", "TimeUS,Id,Label")
    mult = fmt_record(178, "MULT", "Qbd", "TimeUS,Id,Mult")
    fmtu = fmt_record(179, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds")
    imu = fmt_record(212, "IMU", "QBfc", "TimeUS,I,GyrX,Tmp")
    data = b"".join([
        FMT_FMT, unit, mult, fmtu, imu,
        record(177, "QbZ", 1, ord("s"), b"s"), record(177, "QbZ", 1, ord("#"), b"instance"),
        record(177, "QbZ", 1, ord("E"), b"rad/s"), record(177, "QbZ", 1, ord("O"), b"degC"),
        record(178, "Qbd", 1, ord("F"), np.float64(np.float32(1e-6))), record(178, "Qbd", 1, ord("-"), 0.0),
        record(178, "Qbd", 1, ord("B"), np.float64(np.float32(0.01))),
        record(179, "QBNN", 2, 212, b"s#EO", b"F--B"),
        record(212, "QBfc", 10, 0, 0.5, 2512), record(212, "QBfc", 11, 1, 0.25, 2600),
    ])
    log = parse_dataflash(data)
    fmt = log.formats["IMU"]
    assert fmt.units == ("s", "instance", "rad/s", "degC")
    assert fmt.multipliers == (1e-06, None, None, 0.01)  # MULT values rounded to 7 digits
    assert fmt.instance_column == "I"
    assert set(log.messages) >= {"UNIT", "MULT", "FMTU", "FMT", "IMU"}
    assert log.messages["IMU"]["Tmp"].tolist() == [25.12, 26.0]


def test_timems_log_uses_gps_boot_time_column():
    gps = fmt_record(130, "GPS", "BIHBcLLeeEefI", "Status,TimeMS,Week,NSats,HDop,Lat,Lng,RelAlt,Alt,Spd,GCrs,VZ,T")
    att = fmt_record(131, "ATT", "IccC", "TimeMS,Roll,Pitch,Yaw")
    parm = fmt_record(132, "PARM", "Nf", "Name,Value")
    data = b"".join([
        FMT_FMT, gps, att, parm,
        record(132, "Nf", b"RATE_RLL_P", 0.15),  # before any time: takes the first timed record's
        record(131, "IccC", 5000, 100, -200, 35000),
        record(130, "BIHBcLLeeEefI", 3, 388_000_000, 1800, 9, 150, 1, 2, 3, 4, 5, 6, 7, 5100),
        record(132, "Nf", b"RATE_PIT_P", 0.2),  # inherits the GPS record's boot time
        record(131, "IccC", 5200, 0, 0, 0),
    ])
    log = parse_dataflash(data)
    assert log.messages["ATT"]["time_s"].tolist() == [5.0, 5.2]
    assert log.messages["GPS"]["time_s"].tolist() == [5.1]  # T, not the GPS week time in TimeMS
    assert log.messages["GPS"]["TimeMS"].tolist() == [388_000_000]  # raw column kept
    assert log.messages["PARM"]["time_s"].tolist() == [5.0, 5.1]
    assert log.messages["PARM"]["Name"].tolist() == ["RATE_RLL_P", "RATE_PIT_P"]


def test_messages_filter_decodes_only_those_plus_metadata():
    data = (all_chars_log() + fmt_record(150, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn")
            + record(150, "QMBB", 9_000_000, 5, 5, 1))
    log = parse_dataflash(data, messages={"TST2"})
    assert set(log.messages) == {"TST2", "FMT", "MODE"}
    # time_s of untimed records still counts every record, asked for or not
    full = parse_dataflash(data)
    assert log.messages["FMT"].equals(full.messages["FMT"])
    assert "TST1" in log.formats  # formats are known for every type


def test_type_redefined_with_other_name_and_same_name_with_other_format():
    data = b"".join([
        FMT_FMT, fmt_record(220, "AAA", "QB", "TimeUS,X"), record(220, "QB", 1, 1),
        fmt_record(220, "BBB", "Qf", "TimeUS,Y"), record(220, "Qf", 2, 2.5),
        fmt_record(221, "CCC", "QB", "TimeUS,X"), record(221, "QB", 3, 3),
        fmt_record(221, "CCC", "QBh", "TimeUS,X,Z"), record(221, "QBh", 4, 4, -4),
        record(220, "Qf", 5, 5.5),
    ])
    log = parse_dataflash(data)
    assert log.messages["AAA"]["X"].tolist() == [1]
    assert log.messages["BBB"]["Y"].tolist() == [2.5, 5.5]
    ccc = log.messages["CCC"]
    assert ccc["X"].tolist() == [3, 4] and ccc["TimeUS"].tolist() == [3, 4]
    assert np.isnan(ccc["Z"].iloc[0]) and ccc["Z"].iloc[1] == -4
    assert list(ccc.columns)[-1] == "time_s"
    assert log.formats["CCC"].format == "QBh"


def test_unsupported_format_char_is_reported_and_its_records_skipped():
    data = (FMT_FMT + fmt_record(230, "BAD", "QX", "TimeUS,X", length=3 + 9) + record(230, "QB", 1, 1)
            + fmt_record(231, "OK", "QB", "TimeUS,V") + record(231, "QB", 2, 2))
    log = parse_dataflash(data)
    kinds = [i.kind for i in log.issues]
    assert ISSUE_BAD_FORMAT in kinds and ISSUE_UNKNOWN_TYPE in kinds
    bad = next(i for i in log.issues if i.kind == ISSUE_BAD_FORMAT)
    assert bad.offset == len(FMT_FMT) and "'X'" in bad.message
    unknown = next(i for i in log.issues if i.kind == ISSUE_UNKNOWN_TYPE)
    assert unknown.offset == 2 * 89 and unknown.length == 12 and "230" in unknown.message
    assert log.messages["OK"]["V"].tolist() == [2]
    assert "BAD" not in log.messages


def test_nothing_readable_raises():
    with pytest.raises(UnreadableLogError, match="no readable DataFlash record"):
        parse_dataflash(b"\x00" * 1000)
    with pytest.raises(UnreadableLogError, match="empty"):
        parse_dataflash(b"")


def test_read_dataflash_and_record_index(tmp_path):
    data = all_chars_log()
    path = tmp_path / "x.bin"
    path.write_bytes(data)
    assert read_dataflash(path).messages["TST1"].equals(parse_dataflash(np.frombuffer(data, np.uint8)).messages["TST1"])
    offsets, types = record_index(data)
    assert offsets[0] == 0 and types.tolist()[:4] == [128, 128, 128, 128]
    assert len(offsets) == 4 + 9


def test_log_without_any_time_column_says_so():
    data = FMT_FMT + fmt_record(240, "RAW", "BB", "A,B") + record(240, "BB", 1, 2)
    log = parse_dataflash(data)
    assert log.messages["RAW"]["A"].tolist() == [1]
    assert log.messages["RAW"]["time_s"].isna().all()
    assert [i.kind for i in log.issues] == ["time"]


def test_message_without_fields_still_gets_a_frame():
    data = (FMT_FMT + fmt_record(241, "TICK", "", "", length=3) + fmt_record(242, "T", "Q", "TimeUS")
            + record(242, "Q", 2_000_000) + bytes((0xA3, 0x95, 241)) + record(242, "Q", 3_000_000))
    log = parse_dataflash(data)
    assert list(log.messages["TICK"].columns) == ["time_s"]
    assert log.messages["TICK"]["time_s"].tolist() == [2.0]
