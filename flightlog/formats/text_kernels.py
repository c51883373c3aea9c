"""Kernels of the text DataFlash reader: the compiled C extension when it was built, else numba.

:func:`scan_lines` splits the file into lines and finds their delimiters in one pass;
:func:`column_bounds` locates one value of each line of a group, :func:`parse_numbers`
converts the numeric values of all groups straight from the bytes and :func:`column_ok`
says which of a column's values it converted. The parsers accept only the plain spellings
whose value they can give exactly as Python's ``float`` / ``int`` would (Clinger's fast path:
an integer mantissa up to 2**53 times or divided by 1e0..1e22; integers of up to 17 digits)
and flag everything else, which the caller converts with Python itself.

The kernels are C (``flightlog/formats/_textscan.c``, built at install time): loading them costs
a shared-library load, where numba costs about 0.5 s and 130 MB to import plus the loading of
its cached machine code. Without a compiler the install skips the extension and the same
kernels run from :mod:`flightlog.formats.text_kernels_numba` (imported only then). The arrays
are allocated here with numpy; the C code only fills them.
"""

from __future__ import annotations

import numpy as np

try:
    from flightlog.formats import _textscan as _native
except ImportError:  # pragma: no cover - an install without a C compiler
    _native = None


def _numba():
    from flightlog.formats import text_kernels_numba

    return text_kernels_numba


def scan_lines(buf, start, comma_space):
    """Lines and delimiters of ``buf[start:]``; see ``text_kernels_numba.scan_lines``.

    Returns ``(table, keys, high, lone, dpos)``: ``table`` int64 ``(6, lines)`` (start, end
    before the newline, end after right-stripping, index in ``dpos`` of the first delimiter,
    delimiters inside the stripped line, name length), ``keys`` uint64 (first 8 name bytes,
    big-endian), ``high`` (line has a byte >= 0x80), ``lone`` (four delimiters ending ``", ,"``),
    ``dpos`` int64 delimiter offsets.
    """
    if _native is None:
        tail = buf[start:]
        newlines, commas = int(np.count_nonzero(tail == 10)), int(np.count_nonzero(tail == 44))
        return _numba().scan_lines(buf, start, comma_space, newlines, commas)
    newlines, commas = _native.count_bytes(buf, int(start))
    nlines = newlines + (1 if buf[buf.size - 1] != 10 else 0)
    table = np.empty((6, nlines), dtype=np.int64)  # the kernel writes every entry
    keys = np.empty(nlines, dtype=np.uint64)
    high = np.empty(nlines, dtype=np.bool_)
    lone = np.empty(nlines, dtype=np.bool_)
    dpos = np.empty(commas, dtype=np.int64)
    found = _native.scan_lines(buf, int(start), bool(comma_space), table, keys, high, lone, dpos)
    return table, keys, high, lone, dpos[:found]


def column_bounds(dpos, table, lone, lines, dlen, j):
    """(starts, stops) int64: the byte range of value ``j`` of each of ``lines``."""
    if _native is None:
        return _numba().column_bounds(dpos, table, lone, lines, dlen, j)
    lines = np.ascontiguousarray(lines, dtype=np.int64)
    starts = np.empty(lines.size, dtype=np.int64)
    stops = np.empty(lines.size, dtype=np.int64)
    _native.column_bounds(dpos, table, lone, lines, int(dlen), int(j), starts, stops)
    return starts, stops


def parse_numbers(buf, dpos, table, lone, dlen, group_of, row_of, layout, kinds, slots, ints, floats, failures):
    """Convert every numeric value of the grouped lines into ``ints`` / ``floats`` (filled), counting
    per value the lines it could not convert in ``failures``; see ``text_kernels_numba``."""
    if _native is None:
        return _numba().parse_numbers(buf, dpos, table, lone, dlen, group_of, row_of, layout, kinds, slots, ints,
                                      floats, failures)
    _native.parse_numbers(buf, dpos, table, lone, int(dlen), group_of, row_of, np.ascontiguousarray(layout),
                          kinds, slots, ints, floats, failures)
    return None


def column_ok(buf, dpos, table, lone, lines, dlen, j, kind):
    """Which of ``lines`` :func:`parse_numbers` converted right for value ``j`` of kind ``kind``."""
    if _native is None:
        return _numba().column_ok(buf, dpos, table, lone, lines, dlen, j, kind)
    lines = np.ascontiguousarray(lines, dtype=np.int64)
    ok = np.empty(lines.size, dtype=np.bool_)
    _native.column_ok(buf, dpos, table, lone, lines, int(dlen), int(j), int(kind), ok)
    return ok


def group_keys(keys: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Group equal uint64 ``keys``: (the distinct keys, ascending; per distinct key the positions
    holding it, ascending). One hash pass and a counting sort in C; a stable sort without it."""
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    if _native is None or not keys.size:
        order = np.argsort(keys, kind="stable")
        ordered = keys[order]
        heads = np.flatnonzero(np.concatenate(([True], ordered[1:] != ordered[:-1])))[: ordered.size]
        bounds = np.append(heads, ordered.size).tolist()
        return ordered[heads], [order[a:b] for a, b in zip(bounds[:-1], bounds[1:])]
    order = np.empty(keys.size, dtype=np.int64)
    firsts = np.empty(keys.size, dtype=np.int64)
    counts = np.empty(keys.size, dtype=np.int64)
    distinct = _native.group_keys(keys, order, firsts, counts)
    values = keys[firsts[:distinct]]
    bounds = np.concatenate(([0], np.cumsum(counts[:distinct]))).tolist()
    ascending = np.argsort(values).tolist()
    return values[ascending], [order[bounds[d]:bounds[d + 1]] for d in ascending]
