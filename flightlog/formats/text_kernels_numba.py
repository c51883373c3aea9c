"""The text reader's kernels compiled by numba: the fallback of :mod:`flightlog.formats.text_kernels`
when the C extension ``flightlog.formats._textscan`` was not built (same arguments, same results;
``tests/test_native_kernels.py`` holds the two to that). Loaded only when needed.

:func:`scan_lines` splits the file into lines and finds their delimiters in one pass;
:func:`column_bounds` locates one value of each line of a group, and :func:`parse_numbers`
converts the numeric values of all groups straight from the bytes. The
parsers only accept the plain spellings whose value they can give exactly as Python's
``float`` / ``int`` would, and flag everything else (spaces, underscores, ``nan``, too many
digits, non-ASCII digits, ...) so the caller converts those few fields with Python itself:

* a float field ``[+-]digits[.digits][(e|E)[+-]digits]`` is taken when its digits form an
  integer ``m <= 2**53`` and its decimal exponent ``k`` lies in ``[-22, 22]``; then ``m`` and
  ``10**k`` are exact doubles and ``m * 10**k`` (or ``m / 10**-k``) is one correctly rounded
  operation, the same double that Python's correctly rounded ``float()`` gives (Clinger's fast
  path). Zero with any exponent is taken too (signed, as ``float("-0e5")`` is ``-0.0``);
* an integer field ``[+-]digits`` with at most 17 significant digits (it fits in int64).
"""

from __future__ import annotations

import numpy as np
from flightlog.jit import njit

#: exact doubles 1e0 .. 1e22
POW10 = np.array([float(f"1e{k}") for k in range(23)], dtype=np.float64)
_MAX_EXACT = 2**53
_MAX_DIGITS = 17  # more significant digits than this never fit below 2**53 (nor overflow int64)


@njit(cache=True)
def _is_space(c):  # pragma: no cover - compiled
    """What ``bytes.rstrip()`` strips: ASCII space, tab, LF, VT, FF, CR."""
    return c == 32 or 9 <= c <= 13


@njit(cache=True)
def scan_lines(buf, start, comma_space, newlines, commas):  # pragma: no cover - compiled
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
    newlines, commas : int
        How many newline and comma bytes ``buf[start:]`` holds (sizes the outputs).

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
    n = buf.size
    nlines = newlines + (1 if buf[n - 1] != 10 else 0)
    table = np.zeros((6, nlines), dtype=np.int64)
    keys = np.zeros(nlines, dtype=np.uint64)
    high = np.zeros(nlines, dtype=np.bool_)
    lone = np.zeros(nlines, dtype=np.bool_)
    dpos = np.empty(commas, dtype=np.int64)
    dlen = 2 if comma_space else 1
    d = 0
    s = start
    for line in range(nlines):
        table[3, line] = d
        e = s
        while e < n:  # one pass: line end, high bytes, delimiters (some may lie in the tail)
            c = buf[e]
            if c == 10:
                break
            if c >= 128:
                high[line] = True
            elif c == 44 and (not comma_space or (e + 1 < n and buf[e + 1] == 32)):
                dpos[d] = e
                d += 1
            e += 1
        t = e
        while t > s and _is_space(buf[t - 1]):
            t -= 1
        while d > table[3, line] and dpos[d - 1] + dlen > t:  # delimiters in the stripped tail
            d -= 1
        table[0, line] = s
        table[1, line] = e
        table[2, line] = t
        count = d - table[3, line]
        table[4, line] = count
        if count > 0:
            table[5, line] = dpos[table[3, line]] - s
            key = np.uint64(0)
            for k in range(8):
                byte = np.uint64(buf[s + k]) if k < table[5, line] else np.uint64(0)
                key = (key << np.uint64(8)) | byte
            keys[line] = key
        lone[line] = (comma_space and count == 4 and t - s >= 3 and buf[t - 3] == 44 and buf[t - 2] == 32
                      and buf[t - 1] == 44)
        s = e + 1
    return table, keys, high, lone, dpos[:d]


@njit(cache=True)
def _bounds(dpos, table, lone, line, dlen, j):  # pragma: no cover - compiled
    """(start, stop) of value ``j`` of line number ``line`` (see :func:`column_bounds`)."""
    end = table[2, line]
    if lone[line] and j >= 3:  # pymavlink's "empty structure" fix-up: two empty values
        return end, end
    first = table[3, line]
    stop = dpos[first + j + 1] if j + 1 < table[4, line] else end
    return dpos[first + j] + dlen, stop


@njit(cache=True)
def column_bounds(dpos, table, lone, lines, dlen, j):  # pragma: no cover - compiled
    """Start and end offsets of value ``j`` of each of ``lines``.

    Parameters
    ----------
    dpos, table, lone
        As returned by :func:`scan_lines`.
    lines : int64 array
        Line numbers; each has at least ``j + 1`` delimiters (or is a lone line).
    dlen : int
        Length of the delimiter.
    j : int
        Which value (0 is the one after the name).

    Returns
    -------
    (starts, stops) : int64 arrays
    """
    n = lines.size
    starts = np.empty(n, dtype=np.int64)
    stops = np.empty(n, dtype=np.int64)
    for i in range(n):
        starts[i], stops[i] = _bounds(dpos, table, lone, lines[i], dlen, j)
    return starts, stops


@njit(cache=True)
def _sign(buf, pos, stop):  # pragma: no cover - compiled
    """(position after an optional sign, True when the sign is ``-``)."""
    if pos < stop and (buf[pos] == 43 or buf[pos] == 45):
        return pos + 1, buf[pos] == 45
    return pos, False


@njit(cache=True)
def _exponent(buf, pos, stop):  # pragma: no cover - compiled
    """Value of the exponent digits ``[+-]digits`` filling ``buf[pos:stop]`` (None if not that)."""
    pos, negative = _sign(buf, pos, stop)
    if pos == stop:
        return None
    value = 0
    while pos < stop:
        c = buf[pos]
        if c < 48 or c > 57 or value > 9999:
            return None
        value = value * 10 + (c - 48)
        pos += 1
    return -value if negative else value


@njit(cache=True)
def _one_float(buf, pos, stop):  # pragma: no cover - compiled
    """(value, exact) of the field ``buf[pos:stop]``; see the module docstring.

    One pass over the mantissa (a single loop is several times faster than helper scans)."""
    pos, negative = _sign(buf, pos, stop)
    whole = np.int64(0)
    significant = 0
    seen = 0
    exponent = 0
    dot = False
    while pos < stop:
        c = buf[pos]
        if 48 <= c <= 57:
            seen += 1
            if whole > 0 or c > 48:
                significant += 1
                if significant > _MAX_DIGITS:
                    return 0.0, False
                whole = whole * 10 + (c - 48)
            if dot:
                exponent -= 1
        elif c == 46 and not dot:  # "."
            dot = True
        else:
            break
        pos += 1
    if seen == 0:
        return 0.0, False
    if pos < stop:
        if buf[pos] != 101 and buf[pos] != 69:  # "e", "E"
            return 0.0, False
        power = _exponent(buf, pos + 1, stop)
        if power is None:
            return 0.0, False
        exponent += power
    if whole == 0:
        return -0.0 if negative else 0.0, True
    if whole > _MAX_EXACT or exponent < -22 or exponent > 22:
        return 0.0, False
    value = float(whole) * POW10[exponent] if exponent >= 0 else float(whole) / POW10[-exponent]
    return -value if negative else value, True


@njit(cache=True)
def _one_int(buf, pos, stop):  # pragma: no cover - compiled
    """(value, plain) of the field ``buf[pos:stop]``; see the module docstring."""
    pos, negative = _sign(buf, pos, stop)
    if pos == stop:
        return np.int64(0), False
    value = np.int64(0)
    significant = 0
    while pos < stop:
        c = buf[pos]
        if c < 48 or c > 57:
            return np.int64(0), False
        if value > 0 or c > 48:
            significant += 1
            if significant > _MAX_DIGITS:
                return np.int64(0), False
        value = value * 10 + (c - 48)
        pos += 1
    return -value if negative else value, True


@njit(cache=True)
def parse_numbers(buf, dpos, table, lone, dlen, group_of, row_of, layout, kinds, slots, ints, floats,
                  failures):  # pragma: no cover - compiled
    """Convert the numeric values of every grouped line straight from the bytes, in file order
    (so a big buffer is read once, in order).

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
        Per value of each group, how many lines it could not convert (see
        the bools of :func:`column_ok` for which).
    """
    for line in range(group_of.size):
        g = group_of[line]
        if g < 0:
            continue
        r = row_of[line]
        base = layout[g, 0]
        for j in range(layout[g, 1]):
            kind = kinds[base + j]
            if kind == 0:
                continue
            start, stop = _bounds(dpos, table, lone, line, dlen, j)
            if kind == 1:  # (a helper returning both kinds runs 2x slower)
                value, good = _one_int(buf, start, stop)
                ints[slots[base + j] + r] = value
            else:
                fvalue, good = _one_float(buf, start, stop)
                floats[slots[base + j] + r] = fvalue
            if not good:
                failures[base + j] += 1


@njit(cache=True)
def column_ok(buf, dpos, table, lone, lines, dlen, j, kind):  # pragma: no cover - compiled
    """Which of ``lines`` :func:`parse_numbers` converted right for value ``j`` of kind ``kind``."""
    ok = np.empty(lines.size, dtype=np.bool_)
    for i in range(lines.size):
        start, stop = _bounds(dpos, table, lone, lines[i], dlen, j)
        ok[i] = _one_int(buf, start, stop)[1] if kind == 1 else _one_float(buf, start, stop)[1]
    return ok
