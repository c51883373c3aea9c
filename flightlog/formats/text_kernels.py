"""Kernels of the text DataFlash reader: the C extension ``flightlog.formats._textscan``.

:func:`scan_lines` splits the file into lines and finds their delimiters in one pass;
:func:`column_bounds` locates one value of each line of a group, :func:`parse_numbers`
converts the numeric values of all groups straight from the bytes and :func:`column_ok`
says which of a column's values it converted. The parsers accept only the plain spellings
whose value they can give exactly as Python's ``float`` / ``int`` would (Clinger's fast path:
an integer mantissa up to 2**53 times or divided by 1e0..1e22; integers of up to 17 digits)
and flag everything else, which the caller converts with Python itself.

The kernels are C (``flightlog/formats/_textscan.c``, built at install time): loading them costs
a shared-library load, where numba cost about 0.5 s and 130 MB to import plus the loading of
its cached machine code. The arrays are allocated here with numpy; the C code only fills them.

:func:`scan_lines` rules: a line ends at ``\n`` (its end before the newline is kept, and a
stripped end without trailing whitespace / ``\r``); its delimiters are the commas of the
stripped line (with ``comma_space`` only ``", "`` counts); its name is the bytes before the
first delimiter.
"""

from __future__ import annotations

import numpy as np

from flightlog.formats import _textscan as _native

def scan_lines(buf, start, comma_space):
    """Split the buffer from ``start`` into lines and find their delimiters, in one pass.

    Parameters
    ----------
    buf : uint8 array
        The whole file.
    start : int
        Offset of the first line.
    comma_space : bool
        The delimiter is ``", "`` (else ``","``). ``", "`` cannot overlap itself, so its
        occurrences are exactly where ``str.split`` cuts.

    Returns
    -------
    tuple of arrays
        ``table`` int64 ``(6, lines)``: start, end before the newline, end after right-stripping
        (as ``bytes.rstrip()``), index in ``dpos`` of the first delimiter, number of
        delimiters inside the stripped line, length of the name (bytes before the first
        delimiter, 0 without one); ``keys`` uint64: the first (up to) 8 name bytes as a
        big-endian number; ``high`` bool: the line has a byte >= 0x80; ``lone`` bool: the
        stripped line has four delimiters and ends in ``", ,"``; ``dpos`` int64: the
        delimiter offsets, ascending.
    """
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
    """(starts, stops) int64: the byte range of value ``j`` (0: the one after the name) of each of
    ``lines`` (int64 line numbers, each with at least ``j + 1`` delimiters or a lone line);
    ``dlen`` is the delimiter's length."""
    lines = np.ascontiguousarray(lines, dtype=np.int64)
    starts = np.empty(lines.size, dtype=np.int64)
    stops = np.empty(lines.size, dtype=np.int64)
    _native.column_bounds(dpos, table, lone, lines, int(dlen), int(j), starts, stops)
    return starts, stops


def parse_numbers(buf, dpos, table, lone, dlen, group_of, row_of, layout, kinds, slots, ints, floats, failures):
    """Convert the numeric values of every grouped line straight from the bytes, in file order.

    Parameters
    ----------
    buf, dpos, table, lone, dlen
        As for :func:`column_bounds`.
    group_of, row_of : int64 arrays
        Per line: its group (-1: none) and its row in the group.
    layout : int64 array ``(groups, 2)``
        Per group: index of its first value in ``kinds`` / ``slots``, values per line.
    kinds : int8 array
        Per value of each group: 0 not converted here, 1 integer, 2 float.
    slots : int64 array
        Per value of each group: offset of its column in ``ints`` or ``floats``.
    ints, floats : int64, float64 arrays (filled)
        The values.
    failures : int64 array (filled)
        Per value of each group, how many lines it could not convert (:func:`column_ok` says which).
    """
    _native.parse_numbers(buf, dpos, table, lone, int(dlen), group_of, row_of, np.ascontiguousarray(layout),
                          kinds, slots, ints, floats, failures)
    return None


def column_ok(buf, dpos, table, lone, lines, dlen, j, kind):
    """Which of ``lines`` :func:`parse_numbers` converted right for value ``j`` of kind ``kind``."""
    lines = np.ascontiguousarray(lines, dtype=np.int64)
    ok = np.empty(lines.size, dtype=np.bool_)
    _native.column_ok(buf, dpos, table, lone, lines, int(dlen), int(j), int(kind), ok)
    return ok


def group_keys(keys: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Group equal uint64 ``keys``: (the distinct keys, ascending; per distinct key the positions
    holding it, ascending). One hash pass and a counting sort in C."""
    keys = np.ascontiguousarray(keys, dtype=np.uint64)
    if not keys.size:
        return keys[:0], []
    order = np.empty(keys.size, dtype=np.int64)
    firsts = np.empty(keys.size, dtype=np.int64)
    counts = np.empty(keys.size, dtype=np.int64)
    distinct = _native.group_keys(keys, order, firsts, counts)
    values = keys[firsts[:distinct]]
    bounds = np.concatenate(([0], np.cumsum(counts[:distinct]))).tolist()
    ascending = np.argsort(values).tolist()
    return values[ascending], [order[bounds[d]:bounds[d + 1]] for d in ascending]
