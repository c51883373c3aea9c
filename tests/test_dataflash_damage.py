"""Damaged DataFlash logs: truncated, garbage inserted, zeroed blocks.

For each damage: no unhandled exception; every record lying entirely outside the damaged bytes
is recovered byte for byte at its (shifted) offset; the damage is reported in ``issues`` at the
right place with the right kind. Seeded loops, bounded in time.
"""

from __future__ import annotations

import struct

import numpy as np
import pytest

from conftest import REAL_LOGS, real_log_paths
from flightlog.errors import UnreadableLogError
from flightlog.formats.dataflash import parse_dataflash, record_index
from flightlog.formats.df_walk import walk_records
from flightlog.log import ISSUE_CORRUPT, ISSUE_SUSPECT, ISSUE_TRUNCATED, ISSUE_ZERO_BLOCK

MAX_RECORD = 255
REAL_SMALL = REAL_LOGS / "amc__backend_log_80k_truncated.bin"


def _fmt(type_id, name, fmt, columns, length):
    return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, length, name.encode(), fmt.encode(),
                                         columns.encode())


def synthetic_log(n_cycles: int = 300) -> bytes:
    """A clean log: FMTs, then cycles of four message types, an FMT in the middle."""
    out = [_fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", 89),
           _fmt(10, "ATT", "Qccc", "TimeUS,Roll,Pitch,Yaw", 17),
           _fmt(11, "GPS", "QBiif", "TimeUS,St,Lat,Lng,Alt", 24),
           _fmt(12, "MSG", "QZ", "TimeUS,Message", 75)]
    t = 1_000_000
    for k in range(n_cycles):
        if k == n_cycles // 2:
            out.append(_fmt(13, "RATE", "Qffff", "TimeUS,R,P,Y,A", 27))
        out.append(b"\xa3\x95\x0a" + struct.pack("<Qhhh", t, k, -k, 3 * k))
        t += 2500
        out.append(b"\xa3\x95\x0b" + struct.pack("<QBiif", t, 3, 47 * 10**7 + k, 8 * 10**7 - k, 400.5 + k))
        t += 2500
        if k % 10 == 0:
            out.append(b"\xa3\x95\x0c" + struct.pack("<Q64s", t, f"message {k}".encode()))
            t += 2500
        if k >= n_cycles // 2:
            out.append(b"\xa3\x95\x0d" + struct.pack("<Qffff", t, 0.1 * k, 0.2, 0.3, 9.8))
            t += 2500
    return b"".join(out)


def clean_records(data: bytes) -> list[tuple[int, bytes]]:
    """(offset, bytes) of every record of a clean (contiguous, complete) log."""
    offsets, _ = record_index(data)
    ends = np.append(offsets[1:], len(data))
    assert offsets[0] == 0
    return [(int(o), data[o:e]) for o, e in zip(offsets.tolist(), ends.tolist())]


def recovered(data: bytes) -> set[tuple[int, bytes]]:
    offsets, _ = record_index(data)
    ends = np.append(offsets[1:], len(data))
    out = set()
    for o, e in zip(offsets.tolist(), ends.tolist()):
        out.add((o, data[o:e]))
    return out


def assert_outside_records_recovered(records, damaged: bytes, lo: int, hi: int, shift: int) -> None:
    """Records entirely before ``lo`` keep their offset; those from ``hi`` on move by ``shift``."""
    got_offsets, _ = record_index(damaged)
    got = set(got_offsets.tolist())
    # a type whose FMT record was hit cannot be decoded anywhere (pymavlink neither)
    lost_types = {raw[3] for off, raw in records if raw[2] == 0x80 and off < hi and off + len(raw) > lo}
    for off, raw in records:
        end = off + len(raw)
        if raw[2] in lost_types:
            continue
        if end <= lo:
            new = off
        elif off >= hi:
            new = off + shift
        else:
            continue
        assert new in got, f"record at {off} (now {new}) lost"
        assert damaged[new:new + len(raw)] == raw


def assert_reported(issues, lo: int, hi: int) -> None:
    hits = [i for i in issues if i.offset is not None and i.offset <= hi + MAX_RECORD
            and i.offset + max(i.length, 1) >= lo]
    assert hits, f"no issue near damaged bytes [{lo}, {hi}): {issues}"


@pytest.fixture(scope="module")
def real_clean() -> bytes:
    if not REAL_SMALL.exists():
        pytest.skip(f"{REAL_SMALL} not present")
    data = REAL_SMALL.read_bytes()
    cut = [i.offset for i in parse_dataflash(data).issues if i.kind == ISSUE_TRUNCATED]
    return data[: min(cut, default=len(data))]


@pytest.fixture(scope="module")
def synthetic() -> bytes:
    return synthetic_log()


@pytest.fixture(params=["synthetic", "real"])
def clean(request, synthetic):
    return synthetic if request.param == "synthetic" else request.getfixturevalue("real_clean")


def test_clean_logs_have_no_issues(clean):
    assert [i for i in parse_dataflash(clean).issues if i.kind != "note"] == []


def test_truncation_at_many_offsets(clean):
    records = clean_records(clean)
    starts = {o for o, _ in records}
    full = parse_dataflash(clean)
    rng = np.random.default_rng(1)
    cuts = sorted(set(rng.integers(1, len(clean), 40).tolist()) | {len(clean) - 1, 89 + 3, 89 + 1})
    for cut in cuts:
        data = clean[:cut]
        try:
            log = parse_dataflash(data)
        except UnreadableLogError:
            assert cut < 2 * 89, f"cut at {cut} unreadable"
            continue
        assert_outside_records_recovered(records, data, cut, len(clean) + 1, 0)
        cut_record = max(o for o in starts if o < cut) if cut not in starts else None
        trunc = [i for i in log.issues if i.kind == ISSUE_TRUNCATED]
        if cut_record is None:
            assert trunc == []
        else:
            assert len(trunc) == 1 and trunc[0].offset == cut_record, (cut, log.issues)
        for name, frame in log.messages.items():
            whole = full.messages[name].iloc[: len(frame)].reset_index(drop=True)
            cols = [c for c in frame.columns if c != "time_s"]
            assert frame[cols].equals(whole[cols]), (cut, name)


def test_random_garbage_inserted(clean):
    records = clean_records(clean)
    types = sorted(set(record_index(clean)[1].tolist()))
    rng = np.random.default_rng(7)
    for trial in range(25):
        at = int(rng.integers(0, len(clean)))
        garbage = bytearray(rng.integers(0, 256, int(rng.integers(1, 700))).astype(np.uint8).tobytes())
        for _ in range(int(rng.integers(0, 4))):  # plant false headers of known types
            k = int(rng.integers(0, max(1, len(garbage) - 3)))
            garbage[k:k + 3] = bytes((0xA3, 0x95, int(rng.choice(types))))
        damaged = clean[:at] + bytes(garbage) + clean[at:]
        log = parse_dataflash(damaged)
        assert_outside_records_recovered(records, damaged, at, at, len(garbage))
        assert_reported(log.issues, at, at + len(garbage))


def test_zeroed_blocks(clean):
    records = clean_records(clean)
    rng = np.random.default_rng(11)
    for trial in range(15):
        lo = int(rng.integers(89, max(90, len(clean) - 4096)))
        hi = min(len(clean), lo + 4096)
        damaged = clean[:lo] + bytes(hi - lo) + clean[hi:]
        log = parse_dataflash(damaged)
        assert_outside_records_recovered(records, damaged, lo, hi, 0)
        assert_reported(log.issues, lo, hi)


def test_zero_block_on_record_boundaries_is_one_zero_block_issue_and_a_suspect_record(synthetic):
    records = clean_records(synthetic)
    lo = records[40][0]  # well before the FMT in the middle
    hi = next(o for o, _ in records if o >= lo + 4096)
    damaged = synthetic[:lo] + bytes(hi - lo) + synthetic[hi:]
    issues = [i for i in parse_dataflash(damaged).issues if i.kind != "note"]
    # the record before the block is intact here, but from the bytes alone the block may as well
    # have begun inside it: it is kept, and named as suspect (length 0: its bytes are a record's)
    assert [(i.kind, i.offset, i.length) for i in issues] == [(ISSUE_ZERO_BLOCK, lo, hi - lo),
                                                              (ISSUE_SUSPECT, records[39][0], 0)]


def test_false_header_in_garbage_does_not_swallow_real_records(synthetic):
    """A3 95 + a known type inside garbage, whose length would reach into the next real record.

    pymavlink's greedy resync takes it (and loses the real record); the validated resync does not.
    """
    records = clean_records(synthetic)
    at = records[100][0]
    garbage = b"\x11\x22" + b"\xa3\x95\x0c" + b"\x00" * 10  # MSG is 75 bytes long
    damaged = synthetic[:at] + garbage + synthetic[at:]
    buf = np.frombuffer(damaged, dtype=np.uint8)
    lengths = np.zeros(256, dtype=np.int64)
    for type_id, length in ((10, 17), (11, 24), (12, 75), (13, 27)):
        lengths[type_id] = length
    greedy = set(walk_records(buf, lengths, validate_after_skip=False).rec_off.tolist())
    assert at + len(garbage) not in greedy  # the naive walk really loses the record
    log = parse_dataflash(damaged)
    assert_outside_records_recovered(records, damaged, at, at, len(garbage))
    corrupt = [i for i in log.issues if i.kind == ISSUE_CORRUPT]
    assert [(i.offset, i.length) for i in corrupt] == [(at, len(garbage))]


REAL_BINS = [p for p in real_log_paths() if p.suffix.lower() == ".bin"]


@pytest.mark.parametrize("path", [pytest.param(p, id=p.name) for p in REAL_BINS]
                         or [pytest.param(None, marks=pytest.mark.skip(reason=f"{REAL_LOGS} not present"))])
def test_every_byte_of_a_real_log_is_a_record_or_a_skipped_span(path):
    from flightlog.formats.dataflash import read_dataflash
    from flightlog.log import skipped_bytes

    parsed = read_dataflash(path)
    records = sum(len(frame) * parsed.formats[name].length for name, frame in parsed.messages.items())
    assert records + skipped_bytes(parsed.issues) == path.stat().st_size
