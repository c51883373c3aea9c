"""The one time-column rule (flightlog.formats.dfformat.time_column) and the readers and writer
that share it: which field gives a record its time_s, whatever the read asks for."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from flightlog.formats.dataflash import parse_dataflash
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.formats.dfformat import GPS_BOOT_MS, TIME_MS, TIME_US, time_column
from flightlog.formats.textlog import parse_textlog
from flightlog.log import MessageFormat
from logbytes import FMT_FMT, fmt_record, record, text_log


@pytest.mark.parametrize("name, labels, fmt, expected", [
    ("ATT", ("TimeUS", "Roll"), "Qf", TIME_US),
    ("CTUN", ("TimeMS", "Alt"), "If", TIME_MS),
    ("GPS", ("Status", "TimeMS", "Week", "T"), "BIHI", GPS_BOOT_MS),  # TimeMS-era GPS: T is boot time
    ("GPS2", ("Status", "TimeMS", "T"), "BII", GPS_BOOT_MS),
    ("GPS", ("TimeUS", "GMS", "T"), "QIf", TIME_US),  # TimeUS wins wherever it is
    ("GPSB", ("TimeMS", "X"), "IB", TIME_MS),  # only GPS, GPS2, ... are TimeMS-era GPS
    ("GPS", ("Status", "TimeMS"), "BI", None),  # old GPS without T: no boot time
    ("IMU", ("TimeUS", "T"), "Qf", TIME_US),  # IMU.T is a temperature
    ("EV", ("Id",), "B", None),
    ("X", ("TimeUS", "A"), "NB", None),  # a string is no time
    ("X", ("A", "TimeUS"), "B", None),  # a label beyond the format has no field
    ("X", ("TimeMS", "A", "TimeUS"), "IB", TIME_MS),  # ... so it cannot win over TimeMS
    ("X", ("TimeUS", "TimeUS"), "NQ", TIME_US),  # repeated label: the last field counts
    ("X", ("TimeUS", "TimeUS"), "QN", None),
    ("X", ("TimeUS", "A"), None, TIME_US),  # frames without a format: every label has a field
])
def test_rule(name, labels, fmt, expected):
    assert time_column(name, labels, fmt) == expected


def test_seconds_per_unit_is_the_exact_literal():
    assert TIME_US.seconds_per_unit == 1e-6 and TIME_MS.seconds_per_unit == 1e-3


def _surplus_label_log() -> bytes:
    """TST has TimeMS as a field and TimeUS only as a label beyond its format; EV has no time."""
    return b"".join([
        FMT_FMT,
        fmt_record(200, "TST", "IB", "TimeMS,X,TimeUS"),
        fmt_record(201, "EV", "B", "Id"),
        fmt_record(202, "ATT", "If", "TimeMS,Roll"),
        record(202, "If", 1000, 1.0),
        record(200, "IB", 2500, 7),
        record(201, "B", 10),
        record(202, "If", 3000, 2.0),
    ])


def test_surplus_time_label_gives_the_same_times_whatever_the_read_asks_for():
    data = _surplus_label_log()
    full = parse_dataflash(data)
    some = parse_dataflash(data, messages={"ATT"})
    assert full.messages["TST"]["time_s"].tolist() == [2.5]
    # EV inherits from TST before it, also when TST itself is not asked for
    assert full.messages["EV"]["time_s"].tolist() == [2.5]
    assert some.messages["EV"]["time_s"].tolist() == [2.5]
    assert "TST" not in some.messages


def test_time_s_is_always_the_frame_column_over_its_unit():
    data = b"".join([FMT_FMT, fmt_record(200, "DUP", "QQB", "TimeUS,TimeUS,X"),
                     record(200, "QQB", 5, 7_000_000, 1)])
    frame = parse_dataflash(data).messages["DUP"]
    assert frame["TimeUS"].tolist() == [7_000_000]  # pymavlink: the last field of a repeated label
    assert frame["time_s"].tolist() == [7.0]


def test_text_and_binary_readers_agree():
    lines = [
        "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
        "FMT, 200, 8, TST, IB, TimeMS,X,TimeUS",
        "FMT, 201, 4, EV, B, Id",
        "FMT, 202, 11, ATT, If, TimeMS,Roll",
        "FMT, 203, 10, GPSX, IB, TimeMS,Y",
        "ATT, 1000, 1.0",
        "TST, 2500, 7",
        "EV, 10",
        "GPSX, 4000, 3",
        "EV, 11",
    ]
    text = parse_textlog(text_log(lines))
    data = b"".join([FMT_FMT, fmt_record(200, "TST", "IB", "TimeMS,X,TimeUS"), fmt_record(201, "EV", "B", "Id"),
                     fmt_record(202, "ATT", "If", "TimeMS,Roll"), fmt_record(203, "GPSX", "IB", "TimeMS,Y"),
                     record(202, "If", 1000, 1.0), record(200, "IB", 2500, 7), record(201, "B", 10),
                     record(203, "IB", 4000, 3), record(201, "B", 11)])
    binary = parse_dataflash(data)
    for name in ("ATT", "TST", "EV", "GPSX"):
        assert text.messages[name]["time_s"].tolist() == binary.messages[name]["time_s"].tolist(), name
    assert text.messages["EV"]["time_s"].tolist() == [2.5, 4.0]


def test_text_log_time_in_a_mode_field_is_no_time():
    # the text reader leaves M fields as the text it read, so they cannot time a record (this
    # raised ValueError for text that is no number)
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 200, 4, ODD, M, TimeUS", "FMT, 201, 11, ATT, Qf, TimeUS,Roll",
             "ATT, 1000000, 1.0", "ODD, 5", "ODD, abc"]
    parsed = parse_textlog(text_log(lines))
    assert parsed.messages["ODD"]["time_s"].tolist() == [1.0, 1.0]
    assert parsed.messages["ODD"]["TimeUS"].tolist() == ["5", "abc"]


def test_writer_makes_the_time_column_the_reader_uses(tmp_path):
    gps = MessageFormat(name="GPS", type_id=50, format="BIHI", columns=("Status", "TimeMS", "Week", "T"))
    frame = pd.DataFrame({"Status": np.array([3, 3], np.uint8), "TimeMS": np.array([9, 9], np.uint32),
                          "Week": np.array([1, 1], np.uint16), "time_s": [1.5, 2.5]})
    path = tmp_path / "gps.bin"
    write_dataflash(path, {"GPS": frame}, formats={"GPS": gps})
    back = parse_dataflash(path.read_bytes()).messages["GPS"]
    assert back["T"].tolist() == [1500, 2500] and back["time_s"].tolist() == [1.5, 2.5]
