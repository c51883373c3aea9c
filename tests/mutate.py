"""Seeded damage for logs: the 37 kinds of ``bench/fuzz.py`` and ``tests/test_fuzz.py``.

Each kind is a function ``(data, rng, other) -> bytes`` of a clean log's bytes, a
``numpy.random.Generator`` and, for the kinds that join logs, another clean log of the same
format. :data:`KINDS` maps a kind to the formats it applies to and its function; a variant is
fully given by (log, kind, seed), so every failure can be made again (:func:`variant`).
"""

from __future__ import annotations

import struct
import zlib
from typing import Callable

import numpy as np

HEADER = b"\xa3\x95"
FMT_LENGTH = 89

Mutator = Callable[[bytes, np.random.Generator, bytes], bytes]


# --------------------------------------------------------------------------- helpers
def _span(n: int, rng: np.random.Generator, longest: int) -> tuple[int, int]:
    start = int(rng.integers(0, max(1, n)))
    length = int(rng.integers(1, max(2, longest)))
    return start, min(n, start + length)


def _records(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and type ids of a clean DataFlash log's records (our reader's walk)."""
    from flightlog.formats.dataflash import record_index

    return record_index(data)


def _fmt_offsets(data: bytes) -> np.ndarray:
    offsets, types = _records(data)
    return offsets[types == 0x80]


def _time_fields(data: bytes) -> list[tuple[int, int]]:
    """(offset, size) of every record's first field when it is a Q (TimeUS), from the FMTs."""
    offsets, types = _records(data)
    first_q = {}
    for off in _fmt_offsets(data).tolist():
        type_id = data[off + 3]
        fmt = data[off + 9:off + 25].split(b"\0")[0]
        if fmt[:1] == b"Q":
            first_q[type_id] = True
    return [(int(o) + 3, 8) for o, t in zip(offsets.tolist(), types.tolist()) if first_q.get(t)]


def _fields(data: bytes, chars: str) -> list[tuple[int, int]]:
    """(offset, size) of every field whose format character is in ``chars``, in every record of a
    clean DataFlash log (layouts from its FMT records)."""
    from flightlog.formats.dfformat import STORAGE

    offsets, types = _records(data)
    layout: dict[int, list[tuple[int, int]]] = {}
    for off in _fmt_offsets(data).tolist():
        fmt = data[off + 9:off + 25].split(b"\0")[0].decode("latin-1")
        pos, at = 3, []
        for c in fmt:
            if c not in STORAGE:
                break
            if c in chars:
                at.append((pos, STORAGE[c].itemsize))
            pos += STORAGE[c].itemsize
        layout[data[off + 3]] = at
    return [(o + a, w) for o, t in zip(offsets.tolist(), types.tolist()) for a, w in layout.get(t, [])]


def _poke(data: bytes, rng: np.random.Generator, fields: list[tuple[int, int]], value_of, count: int = 3) -> bytes:
    if not fields:
        return data
    out = bytearray(data)
    for k in rng.choice(len(fields), size=min(count, len(fields)), replace=False).tolist():
        at, size = fields[k]
        out[at:at + size] = value_of(size)
    return bytes(out)


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def _tlog_entries(data: bytes) -> list[tuple[int, int]]:
    """(offset, length) of the entries of a clean tlog."""
    out, pos = [], 0
    while pos + 10 <= len(data):
        marker, length = data[pos + 8], data[pos + 9]
        if marker == 0xFE:
            total = 8 + 6 + length + 2
        elif marker == 0xFD:
            total = 8 + 10 + length + 2 + (13 if data[pos + 10] & 1 else 0)
        else:
            break
        if pos + total > len(data):  # a cut-short last entry
            break
        out.append((pos, total))
        pos += total
    return out


# --------------------------------------------------------------------------- generic kinds
def truncate(data, rng, other):
    return data[: int(rng.integers(1, len(data)))]


def bit_flips(data, rng, other):
    out = bytearray(data)
    for at in rng.integers(0, len(data), size=int(rng.integers(1, 20))).tolist():
        out[at] ^= 1 << int(rng.integers(0, 8))
    return bytes(out)


def byte_noise(data, rng, other):
    out = bytearray(data)
    at = rng.integers(0, len(data), size=int(rng.integers(1, 50)))
    out_arr = np.frombuffer(out, dtype=np.uint8).copy()
    out_arr[at] = rng.integers(0, 256, size=at.size)
    return out_arr.tobytes()


def insert_garbage(data, rng, other):
    at = int(rng.integers(0, len(data)))
    return data[:at] + rng.integers(0, 256, size=int(rng.integers(1, 600))).astype(np.uint8).tobytes() + data[at:]


def zero_block(data, rng, other):
    a, b = _span(len(data), rng, 4097)
    return data[:a] + bytes(b - a) + data[b:]


def ff_block(data, rng, other):
    a, b = _span(len(data), rng, 4097)
    return data[:a] + b"\xff" * (b - a) + data[b:]


def delete_span(data, rng, other):
    a, b = _span(len(data), rng, 2000)
    return data[:a] + data[b:]


def duplicate_span(data, rng, other):
    a, b = _span(len(data), rng, 2000)
    return data[:b] + data[a:b] + data[b:]


def move_span(data, rng, other):
    a, b = _span(len(data), rng, 3000)
    piece, rest = data[a:b], data[:a] + data[b:]
    at = int(rng.integers(0, len(rest) + 1))
    return rest[:at] + piece + rest[at:]


def zero_tail(data, rng, other):
    return data + bytes(int(rng.integers(1, 200_000)))


def ff_tail(data, rng, other):
    return data + b"\xff" * int(rng.integers(1, 200_000))


def prepend_garbage(data, rng, other):
    return rng.integers(0, 256, size=int(rng.integers(1, 300))).astype(np.uint8).tobytes() + data


def concat_self(data, rng, other):
    return data + data


def concat_other(data, rng, other):
    return data + other if rng.integers(0, 2) else other + data


# --------------------------------------------------------------------------- DataFlash kinds
def _one_fmt(edit: Callable[[bytearray, int, np.random.Generator, bytes], None]) -> Mutator:
    """A kind that edits one FMT record (not FMT's own) in place: ``edit(out, offset, rng, data)``."""

    def mutate(data, rng, other):
        offsets = _fmt_offsets(data)
        offsets = offsets[[data[o + 3] != 0x80 for o in offsets.tolist()]] if offsets.size else offsets
        if not offsets.size:
            return data
        out = bytearray(data)
        edit(out, int(offsets[int(rng.integers(0, offsets.size))]), rng, data)
        return bytes(out)

    mutate.__name__ = edit.__name__
    mutate.__doc__ = edit.__doc__
    return mutate


@_one_fmt
def fmt_length(out, off, rng, data):
    out[off + 4] = int(rng.integers(0, 256))


@_one_fmt
def fmt_format(out, off, rng, data):
    out[off + 9 + int(rng.integers(0, 16))] = int(rng.choice(list(b"bBhHiIfdnNZcCeELMqQaXY\x00")))


@_one_fmt
def fmt_name(out, off, rng, data):
    out[off + 5:off + 9] = rng.integers(0, 256, size=4).astype(np.uint8).tobytes()


@_one_fmt
def fmt_rename_existing(out, off, rng, data):
    """Give a type the name of another one (e.g. redefine a type as MODE or PARM)."""
    names = [b"MODE", b"PARM", b"ATT\0", b"EV\0\0", b"ARM\0", b"VER\0", b"MSG\0", b"CTUN"]
    out[off + 5:off + 9] = names[int(rng.integers(0, len(names)))]


@_one_fmt
def fmt_redefine(out, off, rng, data):
    """An FMT that redefines another existing type id."""
    offsets = _fmt_offsets(data)
    out[off + 3] = data[int(offsets[int(rng.integers(0, offsets.size))]) + 3]


@_one_fmt
def fmt_columns(out, off, rng, data):
    labels = bytes(out[off + 25:off + 89]).split(b"\0")[0]
    choice = int(rng.integers(0, 3))
    if choice == 0:
        labels = labels.replace(b",", b",,", 1)
    elif choice == 1:
        labels = (labels + b"," + labels.split(b",")[0])[:64]
    else:
        labels = labels[: int(rng.integers(0, max(1, len(labels))))]
    out[off + 25:off + 89] = labels.ljust(64, b"\0")[:64]


def splice_header(data, rng, other):
    offsets, types = _records(data)
    out = bytearray(data)
    for at in rng.integers(0, len(data), size=int(rng.integers(1, 10))).tolist():
        out[at:at + 3] = HEADER + bytes([int(rng.choice(types))])
    return bytes(out[: len(data)])


def repeat_header(data, rng, other):
    offsets, types = _records(data)
    first_data = int(offsets[np.flatnonzero(types != 0x80)[0]]) if (types != 0x80).any() else len(data)
    at = int(offsets[int(rng.integers(0, offsets.size))])
    return data[:at] + data[:first_data] + data[at:]


def long_strings(data, rng, other):
    return _poke(data, rng, _fields(data, "nNZ"), lambda w: rng.integers(1, 256, size=w).astype(np.uint8).tobytes(), 5)


def nan_values(data, rng, other):
    patterns = [struct.pack("<f", v) for v in (float("nan"), float("inf"), -float("inf"), 3.4e38)]
    return _poke(data, rng, _fields(data, "f"), lambda w: patterns[int(rng.integers(0, 4))], 20)


def time_huge(data, rng, other):
    stamps = [2**43 * 10**6, 10_400_000_000_000_000_000, 2**64 - 1]
    return _poke(data, rng, _time_fields(data), lambda w: struct.pack("<Q", stamps[int(rng.integers(0, 3))]), 2)


def time_zero(data, rng, other):
    return _poke(data, rng, _time_fields(data), lambda w: bytes(8), 3)


def time_backwards(data, rng, other):
    offsets, _ = _records(data)
    if offsets.size < 10:
        return data
    cut = int(offsets[int(rng.integers(offsets.size // 4, offsets.size))])
    return data[:cut] + data[int(offsets[offsets.size // 8]):cut] + data[cut:]


# --------------------------------------------------------------------------- text kinds
def text_cut_line(data, rng, other):
    lines = _lines(data)
    k = int(rng.integers(0, len(lines)))
    lines[k] = lines[k][: int(rng.integers(0, max(1, len(lines[k]))))]
    return b"\n".join(lines)


def text_drop_lines(data, rng, other):
    lines = _lines(data)
    keep = rng.random(len(lines)) > 0.1
    return b"\n".join(line for line, k in zip(lines, keep) if k)


def text_dup_lines(data, rng, other):
    lines = _lines(data)
    a = int(rng.integers(0, len(lines)))
    b = min(len(lines), a + int(rng.integers(1, 50)))
    return b"\n".join(lines[:b] + lines[a:b] + lines[b:])


def _replace_values(data: bytes, rng: np.random.Generator, spellings: list[bytes]) -> bytes:
    """Ten values of random lines replaced by one of ``spellings``."""
    lines = _lines(data)
    for k in rng.integers(0, len(lines), size=10).tolist():
        parts = lines[k].split(b",")
        if len(parts) > 1:
            parts[int(rng.integers(1, len(parts)))] = spellings[int(rng.integers(0, len(spellings)))]
            lines[k] = b",".join(parts)
    return b"\n".join(lines)


def text_value_garbage(data, rng, other):
    return _replace_values(data, rng, [b" x", b" 1..2", b" nan", b" -inf", b" ", b" 0x1f", b" \xc3\x28"])


def text_value_huge(data, rng, other):
    return _replace_values(data, rng, [b" 1e400", b" -1e400", b" " + b"9" * 40, b" -" + b"9" * 30,
                                       b" 18446744073709551616"])


def text_nul_bytes(data, rng, other):
    out = bytearray(data)
    for at in rng.integers(0, min(len(data), 8192), size=int(rng.integers(1, 5))).tolist():
        out[at] = int(rng.choice([0, 0xFF, 0xC3]))
    return bytes(out)


def text_fmt_damage(data, rng, other):
    lines = _lines(data)
    fmts = [k for k, line in enumerate(lines) if line.startswith(b"FMT")]
    if not fmts:
        return data
    k = int(rng.choice(fmts))
    parts = lines[k].split(b", ")
    if len(parts) > 4:
        j = int(rng.integers(1, 5))
        parts[j] = bytes(rng.choice([b"x", b"999", b"QQQQQQQQQQQQQQQQQQQQ", b"MODE", b"", b"Qa"]))
        lines[k] = b", ".join(parts)
    return b"\n".join(lines)


# --------------------------------------------------------------------------- tlog kinds
def tlog_stamp(data, rng, other):
    out = bytearray(data)
    entries = _tlog_entries(data)
    for k in rng.integers(0, max(1, len(entries)), size=5).tolist():
        if k < len(entries):
            off = entries[k][0]
            out[off:off + 8] = struct.pack(">Q", [0, 2**63 - 1, 1, 4_102_444_800_000_001][int(rng.integers(0, 4))])
    return bytes(out)


def tlog_packet(data, rng, other):
    out = bytearray(data)
    entries = _tlog_entries(data)
    for k in rng.integers(0, max(1, len(entries)), size=10).tolist():
        if k < len(entries):
            off, total = entries[k]
            at = off + 8 + int(rng.integers(1, total - 8))
            out[at] = int(rng.integers(0, 256))
    return bytes(out)


def tlog_nan(data, rng, other):
    """NaN / inf in float fields, with the CRC made good again (so the packet is accepted)."""
    from flightlog.formats.tlog import _definitions
    from logbytes import x25

    layouts, crc_extra = _definitions()
    buf = np.frombuffer(data, dtype=np.uint8).copy()
    for off, total in _tlog_entries(data):
        p = off + 8
        v2 = buf[p] == 0xFD
        header = 10 if v2 else 6
        msgid = (int(buf[p + 7]) | int(buf[p + 8]) << 8 | int(buf[p + 9]) << 16) if v2 else int(buf[p + 5])
        layout = layouts.get(msgid)
        length = int(buf[p + 1])
        if layout is None or rng.random() > 0.3:
            continue
        floats = [layout.wire_dtype.fields[n][1] for n, f in layout.fields.items() if f.kind == "scalar" and f.dtype == "<f4"]
        floats = [a for a in floats if a + 4 <= length]
        if not floats:
            continue
        at = p + header + int(rng.choice(floats))
        buf[at:at + 4] = np.frombuffer(struct.pack("<f", float(rng.choice([np.nan, np.inf, -np.inf]))), np.uint8)
        crc = x25(buf[p + 1:p + header + length].tobytes(), int(crc_extra[msgid]))
        buf[p + header + length] = crc & 0xFF
        buf[p + header + length + 1] = crc >> 8
    return buf.tobytes()


#: kind -> (formats it applies to, mutator)
KINDS: dict[str, tuple[frozenset[str], Mutator]] = {}
_ALL = frozenset({"dataflash", "text", "tlog"})
for _fn in (truncate, bit_flips, byte_noise, insert_garbage, zero_block, ff_block, delete_span, duplicate_span,
            move_span, zero_tail, ff_tail, prepend_garbage, concat_self):
    KINDS[_fn.__name__] = (_ALL, _fn)
KINDS["concat_other"] = (frozenset({"dataflash", "tlog"}), concat_other)
for _fn in (fmt_length, fmt_format, fmt_name, fmt_rename_existing, fmt_redefine, fmt_columns, splice_header,
            repeat_header, long_strings, nan_values, time_huge, time_zero, time_backwards):
    KINDS[_fn.__name__] = (frozenset({"dataflash"}), _fn)
for _fn in (text_cut_line, text_drop_lines, text_dup_lines, text_value_garbage, text_value_huge, text_nul_bytes,
            text_fmt_damage):
    KINDS[_fn.__name__] = (frozenset({"text"}), _fn)
for _fn in (tlog_stamp, tlog_packet, tlog_nan):
    KINDS[_fn.__name__] = (frozenset({"tlog"}), _fn)
assert len(KINDS) == 37, len(KINDS)


def kinds_for(fmt: str) -> list[str]:
    """The kinds that apply to logs of format ``fmt``."""
    return [k for k, (formats, _) in KINDS.items() if fmt in formats]


def variant(data: bytes, kind: str, seed: int, other: bytes = b"") -> bytes:
    """The damaged variant ``(kind, seed)`` of ``data`` (deterministic)."""
    rng = np.random.default_rng([seed, zlib.crc32(kind.encode())])
    return KINDS[kind][1](data, rng, other or data)
