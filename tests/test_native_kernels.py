"""The C kernels equal their numba fallbacks, field for field, and the readers' results are the
same whichever runs (real logs, damaged copies of them, and numbers spelled every way).

The C extensions are built at install time; where they were not (no compiler), the readers use
the numba kernels and these comparisons are skipped.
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

needs_native = pytest.mark.skipif(text_kernels._native is None, reason="C extension _textscan not built")

TEXT_LOGS = [p for p in real_log_paths() if p.suffix.lower() == ".log"]
TLOGS = [p for p in real_log_paths() if p.suffix.lower() == ".tlog"]


def _parsed_both_ways(data: bytes, monkeypatch, parse=parse_textlog, kernels=text_kernels):
    native = parse(data)
    with monkeypatch.context() as m:
        m.setattr(kernels, "_native", None)
        fallback = parse(data)
    return native, fallback


def _assert_same(a, b) -> None:
    assert list(a.messages) == list(b.messages)
    for name in a.messages:
        pd.testing.assert_frame_equal(a.messages[name], b.messages[name], check_exact=True)
    assert a.issues == b.issues
    assert a.formats == b.formats


def _damaged(data: bytes, seed: int) -> bytes:
    """A copy with a few random byte changes, insertions, deletions and cut lines."""
    rng = random.Random(seed)
    out = bytearray(data)
    for _ in range(rng.randint(1, 40)):
        at = rng.randrange(len(out))
        action = rng.random()
        if action < 0.4:
            out[at] = rng.choice(b"0123456789,. -+eE\n\x00\xff\xc3aZ_")
        elif action < 0.6:
            out[at:at] = bytes(rng.choice(b"0123456789,. \n") for _ in range(rng.randint(1, 8)))
        elif action < 0.8:
            del out[at:at + rng.randint(1, 30)]
        else:
            out[at:at] = b"\n"
    return bytes(out)


@needs_native
@pytest.mark.parametrize("path", TEXT_LOGS or [pytest.param(None, marks=pytest.mark.skip("no text log"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_text_reader_same_with_c_and_numba_kernels(path, monkeypatch):
    data = path.read_bytes()
    _assert_same(*_parsed_both_ways(data, monkeypatch))
    for seed in range(12):
        _assert_same(*_parsed_both_ways(_damaged(data, seed), monkeypatch))


@needs_native
def test_scan_lines_arrays_equal_numba():
    from flightlog.formats import text_kernels_numba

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
        ours = text_kernels.scan_lines(buf, 0, comma_space)
        theirs = text_kernels_numba.scan_lines(buf, 0, comma_space, data.count(b"\n"), data.count(b","))
        for a, b in zip(ours, theirs):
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


def test_numbers_convert_exactly_as_python_does(monkeypatch):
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
    if text_kernels._native is not None:
        _assert_same(*_parsed_both_ways(data, monkeypatch))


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


@pytest.mark.skipif(tlog_kernels._native is None, reason="C extension _tlogframe not built")
@pytest.mark.parametrize("path", TLOGS or [pytest.param(None, marks=pytest.mark.skip("no tlog"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_tlog_reader_same_with_c_and_numba_kernels(path, monkeypatch):
    data = path.read_bytes()
    _assert_same(*_parsed_both_ways(data, monkeypatch, parse_tlog, tlog_kernels))
    for seed in range(8):
        _assert_same(*_parsed_both_ways(_damaged_binary(data, seed), monkeypatch, parse_tlog, tlog_kernels))


@pytest.mark.skipif(tlog_kernels._native is None, reason="C extension _tlogframe not built")
def test_tlog_crc_of_every_length_and_byte():
    # the four-bytes-per-step CRC equals the byte-at-a-time definition for every length mod 4
    from flightlog.formats.tlog_kernels_numba import _x25

    rng = np.random.default_rng(3)
    data = rng.integers(0, 256, 600, dtype=np.uint8)
    crc_extra = np.full(256, -1, dtype=np.int16)
    crc_extra[0] = 50
    stamp = (1_600_000_000 * 1_000_000).to_bytes(8, "big")
    entries = b""
    for length in range(0, 40):  # v1 packets: length, seq, sysid, compid, msgid 0, payload, then the CRC
        body = bytes([length, 7, 1, 1, 0]) + bytes(data[:length].tolist())
        crc = int(_x25(np.frombuffer(body, dtype=np.uint8), 0, len(body), 50))
        entries += stamp + b"\xfe" + body + crc.to_bytes(2, "little")
    buf = np.frombuffer(entries, dtype=np.uint8)
    starts, status, span_start, _, _ = tlog_kernels.frame(buf, crc_extra, 0, 2**62, 3 * 24 * 3600 * 10**6)
    assert starts.size == 40 and not status.any() and span_start.size == 0


# --------------------------------------------------------------------------- DataFlash (prototype)
from flightlog.formats import dataflash, df_decode, df_walk, df_walk_native  # noqa: E402
from flightlog.formats.dataflash import parse_dataflash  # noqa: E402

BIN_LOGS = [p for p in real_log_paths() if p.suffix.lower() == ".bin"]
needs_dfwalk = pytest.mark.skipif(not df_walk_native.AVAILABLE, reason="C extension _dfwalk not built")


def _parse_with_c_dataflash_kernels(data: bytes, monkeypatch):
    with monkeypatch.context() as m:
        for name in ("_prescan", "_walk", "_copy_records", "_order_by_type"):
            m.setattr(df_walk, name, getattr(df_walk_native, name))
        m.setattr(dataflash, "inherit_time", df_walk_native.inherit_time)
        m.setattr(df_decode, "distinct_rows", df_walk_native.distinct_rows)
        return parse_dataflash(data)


@needs_dfwalk
@pytest.mark.parametrize("path", BIN_LOGS or [pytest.param(None, marks=pytest.mark.skip("no .bin log"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_dataflash_reader_same_with_c_and_numba_kernels(path, monkeypatch):
    data = path.read_bytes()
    variants = [data] + [_damaged_binary(data, seed) for seed in range(4)]
    variants.append(data + data[: len(data) // 3])  # a second log start, cut short
    for variant in variants:
        _assert_same(parse_dataflash(variant), _parse_with_c_dataflash_kernels(variant, monkeypatch))


@needs_dfwalk
def test_dataflash_kernels_equal_numba_one_by_one():
    data = BIN_LOGS[0].read_bytes() if BIN_LOGS else b""
    if not data:
        pytest.skip("no .bin log")
    for variant in [data, _damaged_binary(data, 1), _damaged_binary(data, 2)]:
        buf = np.frombuffer(variant, dtype=np.uint8)
        out_a = np.zeros(buf.size // 89 + 1, np.int64)
        out_b = np.zeros_like(out_a)
        assert df_walk._prescan(buf, out_a, True) == df_walk_native._prescan(buf, out_b, True)
        np.testing.assert_array_equal(out_a, out_b)
        for validate in (True, False):
            lengths = np.zeros(256, np.int64)
            arrays = [[np.zeros(buf.size // 16 + 16, np.int64), np.zeros(buf.size // 16 + 16, np.uint8),
                       np.zeros(2048, np.int64), np.zeros(2048, np.int64)] for _ in range(2)]
            a = df_walk._walk(buf, lengths, df_walk.CHAR_SIZES, validate, True, *arrays[0])
            b = df_walk_native._walk(buf, lengths, df_walk.CHAR_SIZES, validate, True, *arrays[1])
            assert tuple(a) == tuple(b)
            for x, y in zip(*arrays):
                np.testing.assert_array_equal(x, y)
        rec_type = np.frombuffer(variant[: 5000], dtype=np.uint8)
        order_a, order_b = np.empty(rec_type.size, np.int64), np.empty(rec_type.size, np.int64)
        np.testing.assert_array_equal(df_walk._order_by_type(rec_type, order_a),
                                      df_walk_native._order_by_type(rec_type, order_b))
        np.testing.assert_array_equal(order_a, order_b)
        rows = np.frombuffer(variant[: 64 * 700], dtype=np.uint8).reshape(700, 64)[:, 5:21]  # strided
        for x, y in zip(df_walk.distinct_rows(np.ascontiguousarray(rows)), df_walk_native.distinct_rows(rows)):
            np.testing.assert_array_equal(x, y)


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
