"""The C kernels of the readers against known answers: plain-Python references of their rules
(line splitting, the DataFlash record walk and FMT pre-scan, the x25 CRC) on real logs, damaged
copies of them and random input; numbers spelled every way against Python's own conversion; the
SIGBUS guard of mapped reads. (That the readers' values equal pymavlink's is held by the
``test_*_vs_pymavlink`` tests.)
"""

from __future__ import annotations

import random

import numpy as np
import pandas as pd
import pytest

from flightlog.formats import text_kernels, tlog_kernels
from flightlog.formats.textlog import parse_textlog
from flightlog.formats.tlog import parse_tlog
from tests.conftest import real_log_paths
from logbytes import x25

TEXT_LOGS = [p for p in real_log_paths() if p.suffix.lower() == ".log"]
TLOGS = [p for p in real_log_paths() if p.suffix.lower() == ".tlog"]


def _assert_same(a, b) -> None:
    assert list(a.messages) == list(b.messages)
    for name in a.messages:
        pd.testing.assert_frame_equal(a.messages[name], b.messages[name], check_exact=True)
    assert a.issues == b.issues
    assert a.formats == b.formats


def _scan_lines_reference(data: bytes, start: int, comma_space: bool):
    """``text_kernels.scan_lines`` in plain Python, from its docstring."""
    dlen = 2 if comma_space else 1
    rows, keys, high, lone, dpos = [], [], [], [], []
    s = start
    nlines = data.count(b"\n", start) + (1 if not data.endswith(b"\n") else 0)
    for _ in range(nlines):
        e = data.find(b"\n", s)
        e = len(data) if e < 0 else e
        line = data[s:e]
        t = s + len(line.rstrip(b" \t\n\r\x0b\x0c"))
        found = [s + k for k, c in enumerate(line) if c == 44 and (not comma_space or data[s + k + 1:s + k + 2] == b" ")]
        found = [at for at in found if at + dlen <= t]
        first = len(dpos)
        dpos += found
        name_len = found[0] - s if found else 0
        rows.append((s, e, t, first, len(found), name_len))
        keys.append(int.from_bytes(data[s:s + min(name_len, 8)].ljust(8, b"\x00"), "big") if found else 0)
        high.append(any(c >= 0x80 for c in line))
        lone.append(comma_space and len(found) == 4 and t - s >= 3 and data[t - 3:t] == b", ,")
        s = e + 1
    table = np.array(rows, dtype=np.int64).reshape(nlines, 6).T
    return (table, np.array(keys, dtype=np.uint64), np.array(high, dtype=bool), np.array(lone, dtype=bool),
            np.array(dpos, dtype=np.int64))


def test_scan_lines_arrays_equal_the_reference():
    rng = random.Random(7)
    lines = []
    for _ in range(3000):
        fields = [rng.choice(["ATT", "GPS", "X" * rng.randint(1, 12), "", "FMT"])]
        fields += ["".join(rng.choice("0123456789.-e ,\xe9") for _ in range(rng.randint(0, 9)))
                   for _ in range(rng.randint(0, 7))]
        lines.append(", ".join(fields) + rng.choice(["", " ", ", ,", "\t", "\r"]))
    data = ("\n".join(lines) + rng.choice(["", "\n"])).encode("utf-8")
    buf = np.frombuffer(data, dtype=np.uint8)
    for comma_space in (True, False):
        for start in (0, 17):
            ours = text_kernels.scan_lines(buf, start, comma_space)
            theirs = _scan_lines_reference(data, start, comma_space)
            for a, b in zip(ours, theirs):
                np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("path", TEXT_LOGS or [pytest.param(None, marks=pytest.mark.skip("no text log"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_scan_lines_of_real_text_logs_equal_the_reference(path):
    data = path.read_bytes()[: 1 << 20]
    buf = np.frombuffer(data, dtype=np.uint8)
    for a, b in zip(text_kernels.scan_lines(buf, 0, True), _scan_lines_reference(data, 0, True)):
        np.testing.assert_array_equal(a, b)


def _number_spellings(rng: random.Random, n: int) -> list[str]:
    """Plain and odd spellings of numbers: signs, leading zeros, dots, exponents, long digit runs,
    values beyond the exact fast path, and things that are no number at all."""
    out = []
    for _ in range(n):
        kind = rng.random()
        if kind < 0.5:
            out.append(repr(rng.uniform(-1e6, 1e6) * 10.0 ** rng.randint(-30, 30)))
        elif kind < 0.7:
            sign = rng.choice(["", "-", "+"])
            whole = "".join(rng.choice("0123456789") for _ in range(rng.randint(0, 20)))
            frac = "".join(rng.choice("0123456789") for _ in range(rng.randint(0, 20)))
            exp = rng.choice(["", f"e{rng.randint(-40, 40)}", f"E+{rng.randint(0, 30)}", "e", "e-"])
            out.append(sign + whole + rng.choice([".", ""]) + frac + exp)
        elif kind < 0.9:
            out.append(str(rng.randint(-10**19, 10**19)))
        else:
            out.append(rng.choice(["nan", "inf", "-0", "0e999", "1_000", " 5", "5 ", "0x10", "", ".", "-.",
                                   "1.2.3", "٣", "00000000000000000000001", "9007199254740993"]))
    return out


def test_numbers_convert_exactly_as_python_does():
    # a text log with one float and one int column holding every spelling
    rng = random.Random(11)
    floats = _number_spellings(rng, 4000)
    ints = [str(rng.randint(-10**18, 10**18)) if k % 3 else s for k, s in enumerate(_number_spellings(rng, 4000))]
    lines = ["FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
             "FMT, 200, 16, NUMS, Qfq, TimeUS,F,I"]
    lines += [f"NUMS, {k}, {f}, {i}" for k, (f, i) in enumerate(zip(floats, ints))]
    data = ("\n".join(lines) + "\n").encode()
    log = parse_textlog(data)
    frame = log.messages["NUMS"]
    rows = frame["TimeUS"].tolist()  # lines whose last value is blank are skipped (too few values)
    assert set(range(len(floats))) - set(rows) == {k for k, i in enumerate(ints) if not i.strip()}
    floats = [floats[k] for k in rows]
    ints = [ints[k] for k in rows]
    for text, value in zip(floats, frame["F"].tolist()):
        try:
            expected = float(text)
        except ValueError:
            assert np.isnan(value), text
            continue
        assert value == expected or (np.isnan(value) and np.isnan(expected)), text
        assert np.signbit(value) == np.signbit(expected), text
    as_float = frame["I"].dtype == np.float64  # an int column with failures becomes float64 (NaN)
    for text, value in zip(ints, frame["I"].tolist()):
        try:
            expected = int(text)
        except ValueError:
            assert np.isnan(value), text
            continue
        if not -(2**63) <= expected < 2**64:  # no 64-bit field holds it: NaN with an issue (textlog._fallback)
            assert np.isnan(value), text
            continue
        assert value == (float(expected) if as_float else expected), text


def _damaged_binary(data: bytes, seed: int) -> bytes:
    """A copy with flipped bits, zeroed and garbage spans, deletions and a cut tail."""
    rng = random.Random(seed)
    out = bytearray(data)
    for _ in range(rng.randint(1, 30)):
        at = rng.randrange(len(out))
        action = rng.random()
        if action < 0.4:
            out[at] ^= 1 << rng.randrange(8)
        elif action < 0.6:
            out[at:at + rng.randint(1, 64)] = bytes(rng.randint(1, 64))
        elif action < 0.8:
            out[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
        else:
            del out[at:at + rng.randint(1, 40)]
    return bytes(out[: rng.randint(len(out) // 2, len(out))])


def test_tlog_crc_of_every_length_and_byte():
    # the four-bytes-per-step CRC of the C walk equals the byte-at-a-time definition for every
    # length mod 4; a packet with one CRC bit wrong is not taken
    rng = np.random.default_rng(3)
    data = rng.integers(0, 256, 600, dtype=np.uint8)
    crc_extra = np.full(256, -1, dtype=np.int16)
    crc_extra[0] = 50
    stamp = (1_600_000_000 * 1_000_000).to_bytes(8, "big")
    entries = b""
    for length in range(0, 40):  # v1 packets: length, seq, sysid, compid, msgid 0, payload, then the CRC
        body = bytes([length, 7, 1, 1, 0]) + bytes(data[:length].tolist())
        entries += stamp + b"\xfe" + body + x25(body, 50).to_bytes(2, "little")
    window = 3 * 24 * 3600 * 10**6
    starts, status, span_start, _, _ = tlog_kernels.frame(np.frombuffer(entries, dtype=np.uint8), crc_extra, 0,
                                                          2**62, window)
    assert starts.size == 40 and not status.any() and span_start.size == 0
    bad = bytearray(entries)
    bad[8 + 1 + 5] ^= 1  # the first packet's CRC (its payload is empty)
    starts, _, span_start, _, _ = tlog_kernels.frame(np.frombuffer(bytes(bad), dtype=np.uint8), crc_extra, 0,
                                                     2**62, window)
    assert starts.size == 39 and span_start.tolist() == [0]


# --------------------------------------------------------------------------- frames from blocks
@pytest.mark.parametrize("path", TEXT_LOGS + TLOGS or [pytest.param(None, marks=pytest.mark.skip("no logs"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_frames_from_blocks_equal_the_dict_constructor(path, monkeypatch):
    from flightlog.formats import textlog, tlog

    parse = parse_tlog if path.suffix.lower() == ".tlog" else parse_textlog
    module = tlog if parse is parse_tlog else textlog
    data = path.read_bytes()
    for variant in [data] + [_damaged_binary(data, seed) for seed in range(3)]:
        ours = parse(variant)
        with monkeypatch.context() as m:
            m.setattr(module, "frame_of", lambda columns, n: pd.DataFrame(columns, index=pd.RangeIndex(n)))
            theirs = parse(variant)
        _assert_same(ours, theirs)
        for name, frame in ours.messages.items():
            assert list(frame.dtypes) == list(theirs.messages[name].dtypes), name


# --------------------------------------------------------------------------- DataFlash walk
from flightlog.formats import df_walk  # noqa: E402

BIN_LOGS = sorted((p for p in real_log_paths() if p.suffix.lower() == ".bin"), key=lambda p: p.stat().st_size)


def _walk_reference(data: bytes, initial: list[int], validate: bool):
    """``df_walk.walk_records`` in plain Python, from its docstring (pymavlink's sequential walk)."""
    sizes = df_walk.CHAR_SIZES.tolist()
    lengths = list(initial)
    lengths[0x80] = 89
    n, off, skipping, span = len(data), 0, False, 0
    recs, spans, state = [], [], df_walk.END_CLEAN
    while n - off >= 3:
        if data[off] == 0xA3 and data[off + 1] == 0x95 and lengths[data[off + 2]] > 0:
            mlen = lengths[data[off + 2]]
            if n - off < mlen:
                state = df_walk.END_TRUNCATED
                break
            nxt = off + mlen
            if not (skipping and validate and n - nxt >= 2 and data[nxt:nxt + 2] != b"\xa3\x95"):
                if skipping:
                    spans.append((span, off))
                    skipping = False
                recs.append((off, data[off + 2]))
                if data[off + 2] == 0x80 and data[off + 3] != 0x80:
                    fmt = data[off + 9:off + 25].split(b"\x00")[0]
                    size = sum(sizes[c] for c in fmt) if all(sizes[c] for c in fmt) else -1
                    lengths[data[off + 3]] = data[off + 4] if size + 3 == data[off + 4] else 0
                off = nxt
                continue
        if not skipping:
            skipping, span = True, off
        off += 1
    if state == df_walk.END_CLEAN and (skipping or off < n):
        span = span if skipping else off
        skipping, off = True, n
    if skipping:
        spans.append((span, off))
    return recs, spans, state, off


def _fmt_prescan_reference(data: bytes) -> list[int]:
    """``df_walk.prescan_fmt_offsets`` in plain Python (pymavlink's indexer)."""
    lengths = [0] * 256
    lengths[0x80] = 89
    out, i, n = [], 0, len(data)
    while i + 3 < n:
        if data[i] != 0xA3 or data[i + 1] != 0x95:
            i += 1
            continue
        mtype = data[i + 2]
        if mtype == 0x80:
            if i + 4 >= n:
                break
            if data[i + 4] < 3:
                i += 1
                continue
            if data[i + 3] != 0x80:
                lengths[data[i + 3]] = data[i + 4]
        if lengths[mtype] == 0:
            i += 1
            continue
        if mtype == 0x80:
            out.append(i)
        i += lengths[mtype]
    return out


@pytest.mark.skipif(not BIN_LOGS, reason="no .bin log")
def test_dataflash_walk_equals_the_reference_on_damaged_logs():
    data = BIN_LOGS[0].read_bytes()[: 400_000]
    variants = [data] + [_damaged_binary(data, seed) for seed in range(3)] + [data + data[: len(data) // 3]]
    for variant in variants:
        buf = np.frombuffer(variant, dtype=np.uint8)
        assert df_walk.prescan_fmt_offsets(buf).tolist() == _fmt_prescan_reference(variant)
        for validate in (True, False):
            initial = [0] * 256
            if validate:  # a pre-scanned length table, as the reader uses after skipped bytes
                for off in _fmt_prescan_reference(variant):
                    if variant[off + 3] != 0x80:
                        initial[variant[off + 3]] = variant[off + 4]
            walk = df_walk.walk_records(buf, np.array(initial, dtype=np.int64), validate)
            recs, spans, state, end = _walk_reference(variant, initial, validate)
            assert list(zip(walk.rec_off.tolist(), walk.rec_type.tolist())) == recs
            assert list(zip(walk.skip_start.tolist(), walk.skip_end.tolist())) == spans
            assert (walk.end_state, walk.end_offset) == (state, end)


def test_dataflash_small_kernels_against_numpy():
    rng = np.random.default_rng(5)
    rec_type = rng.integers(0, 256, 5000).astype(np.uint8)
    order, counts = df_walk.order_by_type(rec_type)
    np.testing.assert_array_equal(order, np.argsort(rec_type, kind="stable"))
    np.testing.assert_array_equal(counts, np.bincount(rec_type, minlength=256))
    base = rng.integers(0, 4, (700, 64)).astype(np.uint8)
    rows = base[:, 5:9]  # strided, few distinct values
    codes, firsts = df_walk.distinct_rows(rows)
    keys = [bytes(r) for r in rows.tolist()]
    expected_firsts = sorted({k: i for i, k in reversed(list(enumerate(keys)))}.values())
    assert firsts.tolist() == expected_firsts
    assert [keys[firsts[c]] for c in codes.tolist()] == keys
    buf = rng.integers(0, 256, 1000).astype(np.uint8)
    np.testing.assert_array_equal(df_walk.take(buf, [0, 10, 996], 4), np.stack([buf[0:4], buf[10:14], buf[996:]]))
    assert df_walk.byte_range(buf, 990, 2000) == bytes(buf[990:])
    with pytest.raises(ValueError):
        df_walk.take(buf, [997], 4)


def test_timed_kernels_follow_file_order():
    # three groups (records in file order 0 1 2 0 1 0 2), group 1 without a time column
    rec_group = np.array([0, 1, 2, 0, 1, 0, 2, -1], dtype=np.int32)
    has_time = np.array([True, False, True])
    time_base = np.array([0, 3, 5], dtype=np.int64)
    times = np.array([1.0, 4.0, 6.0, np.nan, np.nan, 2.0, 7.0])
    own = df_walk.timed_times(rec_group, has_time, time_base, times, 5)
    assert own.tolist() == [1.0, 2.0, 4.0, 6.0, 7.0]
    rec, slot = df_walk.timed_records(rec_group, has_time, time_base, np.array([1, 4]))
    assert rec.tolist() == [2, 6] and slot.tolist() == [5, 6]
    assert df_walk.inherit_time(rec_group, has_time, time_base, times)
    assert times[3:5].tolist() == [1.0, 4.0]  # each untimed record has the time of the record before it


_SIGBUS_CHILD = """
import mmap, os, sys
import numpy as np
from flightlog.formats import df_walk
path = sys.argv[1]
fd = os.open(path, os.O_RDONLY)
size = os.fstat(fd).st_size
m = mmap.mmap(fd, size, flags=mmap.MAP_PRIVATE, prot=mmap.PROT_READ)
buf = np.frombuffer(m, dtype=np.uint8)
os.truncate(path, 0)  # the file is cut while mapped: its pages are gone
for call in (lambda: df_walk.walk_records(buf, np.zeros(256, dtype=np.int64)),
             lambda: df_walk.prescan_fmt_offsets(buf), lambda: df_walk.byte_range(buf, 0, 10)):
    try:
        call()
    except df_walk.BytesVanished as exc:
        print("OSError", exc)
print("alive")
"""


def test_a_mapped_file_truncated_under_the_kernels_raises_not_sigbus(tmp_path):
    import subprocess
    import sys

    path = tmp_path / "cut.bin"
    path.write_bytes(b"\xa3\x95\x80" + bytes(86) + bytes(1 << 20))
    out = subprocess.run([sys.executable, "-c", _SIGBUS_CHILD, str(path)], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.count("OSError") == 3 and out.stdout.strip().endswith("alive")
