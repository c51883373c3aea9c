"""Hostile paths and inputs at the reader: what is not a regular file, blank tails, files that
change while read, brittle format detection, logs joined end to end, time that runs back,
damaged stamps, values out of range, and read()'s own arguments. Each case that once broke is
built here from a small synthetic log (no real log needed)."""

from __future__ import annotations

import math
import os
import socket
import struct
import threading
import time

import numpy as np
import pytest

import flightlog
from flightlog import fileio
from flightlog.errors import CorruptLogError, MissingMessageError, UnknownFormatError, UnreadableLogError, UsageError
from flightlog.formats import detect_format, sniff_format
from flightlog.formats.dataflash import parse_dataflash
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.formats.textlog import parse_textlog
from flightlog.formats.tlog import parse_tlog
from flightlog.log import ISSUE_BLANK_TAIL, ISSUE_SUSPECT, ISSUE_TIME
from logbytes import FMT_FMT, fmt_record, record, text_log, tiny_text_log, tiny_tlog

SAMPLE = fileio.Path(__file__).resolve().parents[1] / "sample_logs" / "sample_copter.bin"


def _old(path):
    """Make ``path`` look settled (modified an hour ago), as a log on disk usually is."""
    past = time.time() - 3600
    os.utime(path, (past, past))
    return path


def _small_bin(n: int = 50, t0_us: int = 1_000_000, mode_type: int = 150) -> bytes:
    out = [FMT_FMT, fmt_record(mode_type, "MODE", "QMBB", "TimeUS,Mode,ModeNum,Rsn"),
           fmt_record(151, "ATT", "Qff", "TimeUS,Roll,Pitch"), fmt_record(152, "EV", "QB", "TimeUS,Id"),
           record(mode_type, "QMBB", t0_us, 0, 0, 1), record(152, "QB", t0_us + 10, 10)]
    for k in range(n):
        out.append(record(151, "Qff", t0_us + 100_000 * (k + 1), 0.1 * k, -0.1 * k))
    out.append(record(152, "QB", t0_us + 100_000 * (n + 1), 11))
    return b"".join(out)


# --------------------------------------------------------------------------- paths
def test_a_fifo_is_refused_at_once(tmp_path):
    fifo = tmp_path / "pipe.bin"
    os.mkfifo(fifo)
    done: list[BaseException] = []

    def attempt():
        try:
            flightlog.read(fifo)
        except BaseException as exc:  # noqa: BLE001 - handed to the main thread
            done.append(exc)

    worker = threading.Thread(target=attempt, daemon=True)
    worker.start()
    worker.join(20)  # a hang would leave the thread blocked in open()
    assert done and isinstance(done[0], UnreadableLogError), done
    assert "FIFO" in str(done[0]) and str(fifo) in str(done[0])


def test_devices_sockets_and_directories_are_refused(tmp_path):
    with pytest.raises(UnreadableLogError, match="character device"):
        flightlog.read("/dev/null")
    sock_path = tmp_path / "s.bin"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        with pytest.raises(UnreadableLogError, match="socket"):
            flightlog.read(sock_path)
    with pytest.raises(UnreadableLogError, match="directory"):
        flightlog.read(tmp_path)
    with pytest.raises(UnreadableLogError, match="no such file"):
        flightlog.read(tmp_path / "nope.bin")


def test_a_sparse_blank_tail_is_not_read(tmp_path):
    data = SAMPLE.read_bytes()
    path = tmp_path / "tail.bin"
    path.write_bytes(data)
    with open(path, "r+b") as handle:
        handle.truncate(len(data) + (1 << 30))  # a 1 GiB hole: nothing of it may be read
    _old(path)
    end = len(data.rstrip(b"\x00\xff")) + fileio.BLANK_TAIL_MARGIN_BYTES
    with fileio.LogFile(path) as f:
        assert f.data_end == end
    log = flightlog.read(path)
    tail = [i for i in log.issues if i.kind == ISSUE_BLANK_TAIL]
    assert [(i.offset, i.length) for i in tail] == [(end, len(data) + (1 << 30) - end)]
    clean = flightlog.read(SAMPLE)
    assert log.messages["ATT"].equals(clean.messages["ATT"])


def test_an_erased_flash_tail_is_left_out_and_accounted(tmp_path):
    data = SAMPLE.read_bytes()
    path = tmp_path / "erased.bin"
    path.write_bytes(data + b"\xff" * 300_000)
    parsed = flightlog.read(path)
    tail = [i for i in parsed.issues if i.kind == ISSUE_BLANK_TAIL]
    assert len(tail) == 1 and tail[0].offset + tail[0].length == len(data) + 300_000
    # the 4096 blank bytes still read are one more (skipped) span: every byte is accounted for
    spans = [i for i in parsed.issues if i.offset is not None and i.offset >= len(data)]
    assert sum(i.length for i in spans) == 300_000


def test_short_blank_tails_are_read_as_before(tmp_path):
    data = SAMPLE.read_bytes()
    path = tmp_path / "pad.bin"
    path.write_bytes(data + bytes(500))
    assert not [i for i in flightlog.read(path).issues if i.kind == ISSUE_BLANK_TAIL]


@pytest.mark.parametrize("settled", [True, False])
def test_a_file_that_shrinks_after_it_was_read_is_an_error(tmp_path, settled, monkeypatch):
    data = SAMPLE.read_bytes()
    path = tmp_path / "shrink.bin"
    path.write_bytes(data)
    if settled:
        _old(path)
    import flightlog.formats.dataflash as dataflash

    real_parse = dataflash.parse_dataflash

    def parse_then_shrink(buffer, **kwargs):
        result = real_parse(buffer, **kwargs)  # the whole file was seen ...
        os.truncate(path, 1000)  # ... then someone cut it
        return result

    monkeypatch.setattr(dataflash, "parse_dataflash", parse_then_shrink)
    with pytest.raises(UnreadableLogError, match="changed while it was read"):
        flightlog.read(path)


@pytest.mark.parametrize("settled", [True, False])
def test_a_file_cut_while_mapped_is_an_error_not_sigbus(tmp_path, settled, monkeypatch):
    # just written or long settled, the file is mapped; cut under the walk, its pages vanish and
    # the guarded kernels turn the SIGBUS into the same clean error
    path = tmp_path / "cut.bin"
    path.write_bytes(SAMPLE.read_bytes())
    if settled:
        _old(path)
    with fileio.LogFile(path) as f:
        buffer = f.buffer()
        assert not isinstance(buffer, np.ndarray)  # a mapping
        f.release(buffer)
    import flightlog.formats.dataflash as dataflash

    real_walk = dataflash._walk_log

    def cut_then_walk(buf):
        os.truncate(path, 0)
        return real_walk(buf)

    monkeypatch.setattr(dataflash, "_walk_log", cut_then_walk)
    with pytest.raises(UnreadableLogError, match="changed while it was read"):
        flightlog.read(path)


def test_a_file_that_grows_while_read_keeps_what_was_read(tmp_path, monkeypatch):
    data = SAMPLE.read_bytes()
    path = tmp_path / "grow.bin"
    path.write_bytes(data)
    import flightlog.formats.dataflash as dataflash

    real_parse = dataflash.parse_dataflash

    def parse_then_grow(buffer, **kwargs):
        result = real_parse(buffer, **kwargs)
        with open(path, "ab") as handle:
            handle.write(data[:1000])
        return result

    monkeypatch.setattr(dataflash, "parse_dataflash", parse_then_grow)
    log = flightlog.read(path)
    assert any("grew" in i.message for i in log.issues)
    assert log.messages["ATT"].equals(flightlog.read(SAMPLE).messages["ATT"])


# --------------------------------------------------------------------------- format detection
def test_text_log_with_a_nul_byte_near_the_start():
    data = bytearray(tiny_text_log())
    data[200] = 0  # damages one line
    assert sniff_format(bytes(data)) == "text"
    parsed = parse_textlog(bytes(data))
    assert len(parsed.messages["ATT"]) >= 39


def test_tlog_with_a_zeroed_first_stamp(tmp_path):
    data = bytearray(tiny_tlog())
    data[:8] = bytes(8)
    assert sniff_format(bytes(data)) == "tlog"
    path = tmp_path / "z.tlog"
    path.write_bytes(bytes(data))
    log = flightlog.read(path)
    hb = log.messages["HEARTBEAT"]
    assert len(hb) == 60
    # the zeroed stamp is no time: that heartbeat gets no time_s (not 1.7e9 s before boot)
    assert math.isnan(hb["time_s"].iloc[0]) and np.isfinite(hb["time_s"].iloc[1:]).all()
    assert any(i.kind == ISSUE_TIME and "2000-2100" in i.message for i in log.issues)


def test_tlog_with_damaged_bytes_before_the_first_entry():
    assert sniff_format(b"\x13\x37\x42" + tiny_tlog()) == "tlog"


def test_not_a_log_is_an_unknown_format_and_a_value_error(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(b"hello world\n" * 100)
    with pytest.raises(UnknownFormatError) as info:
        detect_format(path)
    assert isinstance(info.value, ValueError) and isinstance(info.value, UnreadableLogError)


def test_a_dataflash_file_without_one_readable_record_is_corrupt(tmp_path):
    path = tmp_path / "x.bin"
    path.write_bytes(b"\xa3\x95" + bytes(5000))
    with pytest.raises(CorruptLogError, match="no readable DataFlash record"):
        flightlog.read(path)


# --------------------------------------------------------------------------- two layouts, one name
def test_two_logs_joined_end_to_end_read_with_every_row(tmp_path):
    first = _small_bin(20, 1_000_000)
    # the second log: MODE gets another type id and another layout (no ModeNum), time restarts
    second = b"".join([FMT_FMT, fmt_record(160, "MODE", "QMB", "TimeUS,Mode,ThrCrs"),
                       fmt_record(151, "ATT", "Qff", "TimeUS,Roll,Pitch"),
                       record(160, "QMB", 500_000, 5, 0)] +
                      [record(151, "Qff", 600_000 + 100_000 * k, 1.0, 2.0) for k in range(10)])
    path = tmp_path / "joined.bin"
    path.write_bytes(first + second)
    log = flightlog.read(path)
    assert len(log.messages["ATT"]) == 30
    mode = log.messages["MODE"]
    assert len(mode) == 2 and {"ModeNum", "ThrCrs"} <= set(mode.columns)
    assert [m.name for m in log.modes] == ["STABILIZE", "LOITER"]  # ModeNum, else Mode
    assert any(i.kind == ISSUE_TIME and "goes back" in i.message for i in log.issues)
    assert any("defined 2 different ways" in i.message for i in log.issues)


def test_a_type_redefined_as_mode(tmp_path):
    data = _small_bin(20) + fmt_record(152, "MODE", "Qf", "TimeUS,Junk") + record(152, "Qf", 9_000_000, 1.5)
    path = tmp_path / "redef.bin"
    path.write_bytes(data)
    log = flightlog.read(path)  # raised ValueError (NaN to int) in assemble
    assert len(log.messages["MODE"]) == 2 and [m.name for m in log.modes] == ["STABILIZE"]


# --------------------------------------------------------------------------- time
def test_a_damaged_stamp_is_not_believed():
    data = bytearray(_small_bin(50))
    at = data.index(record(151, "Qff", 1_000_000 + 100_000 * 20, 0.1 * 19, -0.1 * 19)[:11])
    data[at + 3:at + 11] = struct.pack("<Q", 10_400_000_000_000_000_000)  # TimeUS ~ 1.04e19
    parsed = parse_dataflash(bytes(data))
    att = parsed.messages["ATT"]
    assert len(att) == 50 and att["TimeUS"].iloc[19] == 10_400_000_000_000_000_000
    assert math.isnan(att["time_s"].iloc[19]) and np.isfinite(att["time_s"].drop(index=19)).all()
    assert any(i.kind == ISSUE_TIME and "out of line" in i.message for i in parsed.issues)


def test_time_running_back_in_a_text_log():
    lines = text_log(["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
                      "FMT, 130, 11, ATT, Qf, TimeUS,Roll"]
                     + [f"ATT, {1_000_000 * k}, 0.5" for k in range(1, 30)]
                     + [f"ATT, {1_000_000 * k}, 0.5" for k in range(1, 10)])
    parsed = parse_textlog(lines)
    assert [i.kind for i in parsed.issues] == [ISSUE_TIME]
    assert "from 29.000 s to 1.000 s" in parsed.issues[0].message


def test_a_record_ending_where_a_zero_block_begins_is_suspect():
    data = _small_bin(50)
    at = data.index(record(151, "Qff", 1_000_000 + 100_000 * 20, 0.1 * 19, -0.1 * 19)[:11])
    damaged = data[:at + 5] + bytes(200) + data[at + 205:]  # zeros from inside a record
    parsed = parse_dataflash(damaged)
    suspect = [i for i in parsed.issues if i.kind == ISSUE_SUSPECT]
    assert [i.offset for i in suspect] == [at] and "ATT" in suspect[0].message


# --------------------------------------------------------------------------- values
def test_text_values_beyond_64_bits_are_nan_not_overflow():
    lines = text_log(["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
                      "FMT, 130, 12, EV, QB, TimeUS,Id", "FMT, 131, 31, PARM, QNf, TimeUS,Name,Value",
                      "EV, 1000000, 10", f"EV, {10 ** 30}, 11", f"PARM, {10 ** 400}, X, 1",
                      "EV, 2000000, 11"])
    parsed = parse_textlog(lines)  # the huge TimeUS made OverflowError when made into seconds
    ev = parsed.messages["EV"]
    assert ev["TimeUS"].dtype == np.float64 and math.isnan(ev["TimeUS"].iloc[1])
    assert ev["time_s"].tolist() == [1.0, 1.0, 2.0]
    log_issues = [i.message for i in parsed.issues]
    assert any("EV.TimeUS do not convert" in m for m in log_issues)


def test_text_integers_come_in_their_storage_dtypes():
    parsed = parse_textlog(tiny_text_log())
    att = parsed.messages["ATT"]
    assert att["TimeUS"].dtype == np.uint64 and att["AEKF"].dtype == np.uint8
    assert parsed.messages["EV"]["Id"].dtype == np.uint8


# --------------------------------------------------------------------------- read() arguments
@pytest.mark.parametrize("bad", [(0,), "0:10", (None, None), (300, 100), (5, 5), (math.nan, 3),
                                 (True, 4), ("a", 3), 7])
def test_time_range_must_be_a_pair(bad):
    with pytest.raises(UsageError, match="time_range"):
        flightlog.read(SAMPLE, time_range=bad)


def test_time_range_open_ends():
    full = flightlog.read(SAMPLE)
    t = full.messages["ATT"]["time_s"]
    head = flightlog.read(SAMPLE, time_range=(None, 50.0)).messages["ATT"]
    tail = flightlog.read(SAMPLE, time_range=(50.0, None)).messages["ATT"]
    assert len(head) == int((t < 50).sum()) and len(tail) == int((t >= 50).sum())


def test_a_time_range_outside_the_log_is_a_note_not_a_silent_empty():
    log = flightlog.read(SAMPLE, time_range=(5000, 6000))
    assert not any(len(f) for f in log.messages.values())
    assert any("no record lies in the time range" in i.message for i in log.issues)


def test_messages_as_one_name_and_missing_names():
    log = flightlog.read(SAMPLE, messages="ATT")
    assert list(log.messages) == ["ATT"]
    log = flightlog.read(SAMPLE, messages=["ATT", "NOPE"])
    assert any("NOPE" in i.message for i in log.issues)
    with pytest.raises(UsageError):
        flightlog.read(SAMPLE, messages=[b"ATT"])
    with pytest.raises(UsageError):
        flightlog.read(SAMPLE, messages=5)


def test_units_of_an_unknown_message_is_an_error():
    log = flightlog.read(SAMPLE)
    assert log.units("ATT")["Roll"] == "deg"
    for call in (lambda: log.units("NOPE"), lambda: log.multipliers("NOPE"), lambda: log.si("NOPE", "X"),
                 lambda: log.si("ATT", "NOPE")):
        with pytest.raises(MissingMessageError):
            call()


def test_repr_is_short_and_says_what_matters():
    log = flightlog.read(SAMPLE)
    text = repr(log)
    assert len(text.splitlines()) == 6 and len(text) < 700
    assert "sample_copter.bin" in text and "ArduCopter" in text and "ATT" in text and "issues" in text
    parsed = parse_dataflash(SAMPLE.read_bytes())
    assert len(repr(parsed)) < 200


def test_filtered_tlog_reads_map_time_like_full_ones(tmp_path):
    path = tmp_path / "t.tlog"
    path.write_bytes(tiny_tlog())
    full = flightlog.read(path)
    some = flightlog.read(path, messages=["ATTITUDE"])
    assert full.arming == some.arming and full.modes == some.modes
    assert parse_tlog(path.read_bytes(), messages={"HEARTBEAT"}).messages["HEARTBEAT"]["time_s"].equals(
        full.messages["HEARTBEAT"]["time_s"])


def test_a_text_log_round_trips_its_integers(tmp_path):
    path = tmp_path / "t.log"
    path.write_bytes(tiny_text_log())
    log = flightlog.read(path)
    write_dataflash(tmp_path / "t.bin", log)
    again = flightlog.read(tmp_path / "t.bin")
    for name in ("EV", "FMT", "PARM"):
        for column in log.messages[name].columns:
            if log.messages[name][column].dtype.kind in "iu":
                assert again.messages[name][column].equals(log.messages[name][column]), (name, column)


@pytest.mark.parametrize("times, outliers, restarts", [
    ([10, 11, 500, 12, 13], [2], []),  # a spike
    ([10, 11, 0, 0.5, 12, 13], [2, 3], []),  # a dip (zeroed stamps)
    ([10, 11, 900, 800, 12], [2, 3], []),
    ([1, 2, 3, 1e19, 4], [3], []),
    ([1, 2, -5, 3], [2], []),
    ([1, 2, 3, 2.4, 3.5], [], []),  # less than a second back: normal across message types
    (list(range(100, 130)) + [2, 3, 4], [], [30]),  # another boot
    ([1.1 + 0.1 * k for k in range(21)] + [0.5 + 0.1 * k for k in range(11)], [], [21]),  # short logs joined
    ([5.0, 2e8], [1], []),  # beyond years of uptime
])
def test_check_times(times, outliers, restarts):
    from flightlog.formats.timecheck import check_times

    check = check_times(np.array(times, dtype=float))
    assert np.flatnonzero(check.outliers).tolist() == outliers
    assert check.restarts.tolist() == restarts


def test_a_log_shorter_than_the_height_smoothing_window_evaluates(tmp_path):
    # found by bench/fuzz.py (amc log joined to itself): 12 CTUN rows over 0.44 s made
    # phases._nan_smooth raise IndexError (np.convolve "same" is as long as the longer input)
    import pandas as pd

    from flightlog.evaluation import evaluate

    us = (1_000_000 + 40_000 * np.arange(12)).astype(np.uint64)
    frames = {"CTUN": pd.DataFrame({"TimeUS": us, "DAlt": np.linspace(0, 1, 12).astype(np.float32),
                                    "Alt": np.linspace(0, 1.1, 12).astype(np.float32), "time_s": us / 1e6})}
    path = tmp_path / "short.bin"
    write_dataflash(path, frames)
    evaluate(flightlog.read(path))  # a result or a documented error, not IndexError
