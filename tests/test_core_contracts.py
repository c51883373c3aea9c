"""Rules the core keeps in one place: the error hierarchy, the FMTU/UNIT/MULT join, the file
hash, the MAVLink-name test and the messages every read decodes."""

from __future__ import annotations

import hashlib
import pickle

import pytest

import flightlog
from flightlog import errors
from flightlog.fileio import file_sha256
from flightlog.formats import ALWAYS_READ, is_mavlink
from flightlog.formats.dataflash import parse_dataflash
from flightlog.formats.df_meta import unit_tables, with_units
from flightlog.formats.textlog import parse_textlog
from flightlog.log import MessageFormat
from logbytes import FMT_FMT, fmt_record, record, text_log


# --------------------------------------------------------------------------- errors
@pytest.mark.parametrize("cls, builtins", [
    (errors.UnreadableLogError, (OSError,)),
    (errors.UnknownFormatError, (OSError, ValueError, errors.UnreadableLogError)),
    (errors.CorruptLogError, (OSError, ValueError, errors.UnreadableLogError)),
    (errors.UsageError, (ValueError,)),
    (errors.WriteError, (ValueError,)),
    (errors.MissingMessageError, (KeyError,)),
    (errors.StoreError, (RuntimeError,)),
    (errors.StoreVersionError, (RuntimeError, errors.StoreError)),
])
def test_hierarchy_as_documented(cls, builtins):
    assert issubclass(cls, errors.FlightLogError)
    for base in builtins:
        assert issubclass(cls, base), (cls, base)
    assert getattr(flightlog, cls.__name__, cls) is cls


@pytest.mark.parametrize("exc", [
    errors.UnreadableLogError("/x/a.bin", "no such file"),
    errors.UnknownFormatError("/x/a.bin", "is not an ArduPilot log"),
    errors.CorruptLogError("/x/a.bin", "contains no readable DataFlash record", offset=12, msg_type="ATT"),
    errors.MissingMessageError({"ATT", "RATE"}, {"GPS"}, "roll"),
    errors.UsageError("bad"),
    errors.WriteError("ATT.Roll: bad"),
    errors.StoreError("locked"),
])
def test_errors_pickle_and_keep_their_message(exc):
    # batch workers send errors across processes
    back = pickle.loads(pickle.dumps(exc))
    assert type(back) is type(exc) and str(back) == str(exc)
    assert vars(back) == vars(exc)


def test_unreadable_message_names_the_file():
    exc = errors.CorruptLogError("/x/a.bin", "contains no readable DataFlash record")
    assert str(exc) == "/x/a.bin: contains no readable DataFlash record" and exc.path == "/x/a.bin"


def test_nothing_readable_is_a_corrupt_log():
    with pytest.raises(errors.CorruptLogError, match="no readable DataFlash record"):
        parse_dataflash(b"\xa3\x95" + b"\x00" * 1000)


# --------------------------------------------------------------------------- units
UNITS_TEXT = [
    "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
    "FMT, 177, 31, UNIT, QbZ, TimeUS,Id,Label",
    "FMT, 178, 17, MULT, Qbd, TimeUS,Id,Mult",
    "FMT, 179, 44, FMTU, QBNN, TimeUS,FmtType,UnitIds,MultIds",
    "FMT, 20, 19, BAT, QBfe, TimeUS,Inst,Volt,CurrTot",
    "UNIT, 1000, 115, s",
    "UNIT, 1000, 35, instance",
    "UNIT, 1000, 118, V",
    "UNIT, 1000, 97, Ah",
    "MULT, 1000, 70, 1e-06",
    "MULT, 1000, 67, 0.0010000000474974513",
    "FMTU, 1000, 20, s#va, F-0C",
    "BAT, 2000000, 0, 15.2, 1234",
]


def _units_binary() -> bytes:
    return b"".join([
        FMT_FMT, fmt_record(177, "UNIT", "QbZ", "TimeUS,Id,Label"), fmt_record(178, "MULT", "Qbd", "TimeUS,Id,Mult"),
        fmt_record(179, "FMTU", "QBNN", "TimeUS,FmtType,UnitIds,MultIds"),
        fmt_record(20, "BAT", "QBfe", "TimeUS,Inst,Volt,CurrTot"),
        record(177, "QbZ", 1000, 115, b"s"), record(177, "QbZ", 1000, 35, b"instance"),
        record(177, "QbZ", 1000, 118, b"V"), record(177, "QbZ", 1000, 97, b"Ah"),
        record(178, "Qbd", 1000, 70, 1e-06), record(178, "Qbd", 1000, 67, 0.0010000000474974513),
        record(179, "QBNN", 1000, 20, b"s#va", b"F-0C"), record(20, "QBfe", 2_000_000, 0, 15.2, 1234),
    ])


def test_text_and_binary_logs_join_units_the_same_way():
    text = parse_textlog(text_log(UNITS_TEXT)).formats["BAT"]
    binary = parse_dataflash(_units_binary()).formats["BAT"]
    for fmt in (text, binary):
        assert fmt.units == ("s", "instance", "V", "Ah")
        assert fmt.multipliers == (1e-6, None, None, 0.001)  # '-', and ids without MULT: none
        assert fmt.instance_column == "Inst"


def test_damaged_unit_rows_are_left_out():
    import pandas as pd

    frames = {
        "UNIT": pd.DataFrame({"Id": [115, float("nan"), 400, -61], "Label": ["s", "x", "y", "deg"]}),
        "MULT": pd.DataFrame({"Id": [70, 71, 72], "Mult": [1e-6, float("nan"), float("inf")]}),
        "FMTU": pd.DataFrame({"FmtType": [20.0, float("nan")], "UnitIds": ["s\u00c3", "s"], "MultIds": ["FG", "F"]}),
    }
    labels, mults = unit_tables(frames)
    assert labels == {"s": "s", "\u00c3": "deg"}  # int8 -61 is the byte 0xC3
    assert mults == {"F": 1e-6}
    fmt = MessageFormat(name="BAT", type_id=20, format="QB", columns=("TimeUS", "Inst"))
    joined = with_units({"BAT": fmt}, frames)["BAT"]
    assert joined.units == ("s", "deg") and joined.multipliers == (1e-6, None)


# --------------------------------------------------------------------------- the rest
def test_file_sha256(tmp_path):
    path = tmp_path / "x.bin"
    data = bytes(range(256)) * 40_000  # more than one read chunk
    path.write_bytes(data)
    assert file_sha256(path) == hashlib.sha256(data).hexdigest()


@pytest.mark.parametrize("name, expected", [
    ("ATTITUDE", True), ("NAV_CONTROLLER_OUTPUT", True), ("LOCAL_POSITION_NED", True), ("VFR_HUD", True),
    ("ATT", False), ("PSCN", False), ("CTUN", False), ("XKF1", False),
])
def test_is_mavlink(name, expected):
    assert is_mavlink(name) is expected


def test_always_read_holds_what_the_model_is_built_from():
    for fmt in ("dataflash", "text"):
        assert {"PARM", "MODE", "EV", "ARM", "MSG", "VER", "FMTU", "UNIT", "MULT"} <= ALWAYS_READ[fmt]
    assert {"HEARTBEAT", "PARAM_VALUE", "STATUSTEXT"} <= ALWAYS_READ["tlog"]
