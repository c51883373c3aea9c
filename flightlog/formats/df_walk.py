"""Compiled kernels over a DataFlash buffer (numba, ``cache=True``).

Two walks, both following pymavlink 2.4.50:

* :func:`prescan_fmt_offsets` mimics pymavlink's indexer (``dfindexer.scan_offsets``): it learns
  record lengths only from FMT records met on its way and returns the offsets of the FMT
  records it took. pymavlink defines its initial formats from exactly these records, which is
  why a type whose FMT comes later in the file is still known at its earlier records.
* :func:`walk_records` mimics the sequential ``DFReader_binary._parse_next`` walk: take a record
  at a header with a known type when the whole record fits, otherwise skip one byte. FMT records
  met update the length table at once. Beyond pymavlink, a header found *after skipped bytes* is
  only believed when the next record also starts with ``A3 95`` (or the buffer ends there), so a
  false header inside garbage cannot swallow real records. On clean contiguous data nothing is
  skipped and the walk is exactly pymavlink's.

Then :func:`order_by_type` (counting sort), :func:`copy_records` (each record's bytes as a row of
its group's row-major run), :func:`distinct_rows` (hash dedupe of fixed-width strings) and :func:`fill_time` (inherited time stamps). All work on ``uint8``
arrays and never create a Python object per record.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from flightlog.formats.dfformat import FMT_LENGTH, FMT_TYPE, HEAD1, HEAD2, STORAGE

#: byte value of a format character -> payload bytes it takes (0 = unsupported character)
CHAR_SIZES = np.zeros(256, dtype=np.int64)
for _char, _dtype in STORAGE.items():
    CHAR_SIZES[ord(_char)] = _dtype.itemsize

# FMT payload layout (after the 3 header bytes): Type B, Length B, Name n(4), Format N(16), Columns Z(64)
FMT_TYPE_AT = 3
FMT_LENGTH_AT = 4
FMT_FORMAT_AT = 3 + 1 + 1 + 4
FMT_FORMAT_SIZE = 16

#: walk end states (``walk_records(...)[4]``)
END_CLEAN = 0  # every byte consumed by records (or by skipped spans reaching the end)
END_TRUNCATED = 1  # a header with a known type whose record does not fit: stopped there


@njit(cache=True)
def _format_length(buf, off, char_sizes):
    """Record length that FMT record at ``off`` defines, or 0 when the definition is unusable.

    Unusable: an unsupported format character, or a Length field that disagrees with the
    format (pymavlink cannot unpack such records either).
    """
    declared = np.int64(buf[off + FMT_LENGTH_AT])
    size = np.int64(0)
    for k in range(FMT_FORMAT_SIZE):
        ch = buf[off + FMT_FORMAT_AT + k]
        if ch == 0:
            break
        s = char_sizes[ch]
        if s == 0:
            return np.int64(0)
        size += s
    if size + 3 != declared:
        return np.int64(0)
    return declared


@njit(cache=True)
def _prescan(buf, out, store):
    n = buf.shape[0]
    lengths = np.zeros(256, dtype=np.int64)
    lengths[FMT_TYPE] = FMT_LENGTH
    count = 0
    i = 0
    while i + 3 < n:
        if buf[i] != HEAD1 or buf[i + 1] != HEAD2:
            i += 1
            continue
        mtype = buf[i + 2]
        if mtype == FMT_TYPE:
            if i + FMT_LENGTH_AT >= n:
                break
            declared = buf[i + FMT_LENGTH_AT]
            if declared < 3:
                i += 1
                continue
            if buf[i + FMT_TYPE_AT] != FMT_TYPE:  # FMT keeps its 89 bytes (as in walk_records)
                lengths[buf[i + FMT_TYPE_AT]] = declared
        mlen = lengths[mtype]
        if mlen == 0:
            i += 1
            continue
        if mtype == FMT_TYPE:
            if store:
                out[count] = i
            count += 1
        i += mlen
    return count


def prescan_fmt_offsets(buf):
    """Offsets of the FMT records pymavlink's indexer takes, in file order (int64 array)."""
    out = np.empty(buf.shape[0] // FMT_LENGTH + 1, dtype=np.int64)  # FMT records cannot overlap
    return out[: _prescan(buf, out, True)].copy()


@njit(cache=True)
def _walk(buf, initial_lengths, char_sizes, validate_after_skip, store, rec_off, rec_type, skip_start, skip_end):
    """One sequential walk; stores what fits in the given arrays when ``store``.

    The output arrays are never reallocated inside the loop (that would make numba manage
    references on every iteration). Returns (records, spans, end_state, end_offset) counted in
    full even when the arrays were too small, so the caller can rerun with exact sizes.
    """
    n = buf.shape[0]
    lengths = initial_lengths.copy()
    lengths[FMT_TYPE] = FMT_LENGTH
    count = 0
    nskip = 0
    skipping = False
    span_start = 0
    end_state = END_CLEAN
    off = 0
    while n - off >= 3:
        if buf[off] == HEAD1 and buf[off + 1] == HEAD2:
            mtype = buf[off + 2]
            mlen = lengths[mtype]
            if mlen > 0:
                if n - off < mlen:
                    end_state = END_TRUNCATED
                    break
                nxt = off + mlen
                if not (skipping and validate_after_skip and n - nxt >= 2
                        and (buf[nxt] != HEAD1 or buf[nxt + 1] != HEAD2)):
                    if skipping:
                        if store and nskip < skip_start.shape[0]:
                            skip_start[nskip] = span_start
                            skip_end[nskip] = off
                        nskip += 1
                        skipping = False
                    if store and count < rec_off.shape[0]:
                        rec_off[count] = off
                        rec_type[count] = mtype
                    count += 1
                    if mtype == FMT_TYPE:
                        defined = buf[off + FMT_TYPE_AT]
                        if defined != FMT_TYPE:
                            lengths[defined] = _format_length(buf, off, char_sizes)
                    off = nxt
                    continue
        if not skipping:
            skipping = True
            span_start = off
        off += 1
    if end_state == END_CLEAN and (skipping or off < n):
        # ran out of bytes while skipping, or 1-2 bytes (no full header) remain: a span to the end
        if not skipping:
            span_start = off
        skipping = True
        off = n
    if skipping:
        if store and nskip < skip_start.shape[0]:
            skip_start[nskip] = span_start
            skip_end[nskip] = off
        nskip += 1
    return count, nskip, end_state, off


def walk_records(buf, initial_lengths, char_sizes=CHAR_SIZES, validate_after_skip=True):
    """Sequential record walk.

    Parameters
    ----------
    buf : uint8 array
        The whole log.
    initial_lengths : int64 array (256,)
        Record length per type id at the start (0 = unknown / unusable type).
    char_sizes : int64 array (256,)
        :data:`CHAR_SIZES`.
    validate_after_skip : bool
        Believe a header met after skipped bytes only when the next record starts with
        ``A3 95`` or the buffer ends there.

    Returns
    -------
    rec_off : int64 array
        Offset of every record taken, in file order.
    rec_type : uint8 array
        Its type id.
    skip_start, skip_end : int64 arrays
        Contiguous skipped spans ``[start, end)``.
    end_state : int
        ``END_CLEAN`` or ``END_TRUNCATED``.
    end_offset : int
        Where the walk stopped (offset of the truncated record for ``END_TRUNCATED``).
    """
    n = buf.shape[0]
    # first try with room for records averaging >= 16 bytes (real logs: ~40); else count exactly
    rec_off = np.empty(n // 16 + 16, dtype=np.int64)
    rec_type = np.empty(n // 16 + 16, dtype=np.uint8)
    skip_start = np.empty(1024, dtype=np.int64)
    skip_end = np.empty(1024, dtype=np.int64)
    count, nskip, end_state, end_offset = _walk(buf, initial_lengths, char_sizes, validate_after_skip, True,
                                                rec_off, rec_type, skip_start, skip_end)
    if count > rec_off.shape[0] or nskip > skip_start.shape[0]:
        rec_off = np.empty(count, dtype=np.int64)
        rec_type = np.empty(count, dtype=np.uint8)
        skip_start = np.empty(nskip, dtype=np.int64)
        skip_end = np.empty(nskip, dtype=np.int64)
        _walk(buf, initial_lengths, char_sizes, validate_after_skip, True, rec_off, rec_type, skip_start, skip_end)
    return (rec_off[:count].copy(), rec_type[:count].copy(), skip_start[:nskip].copy(),
            skip_end[:nskip].copy(), int(end_state), int(end_offset))


@njit(cache=True)
def fill_time(time_rec):
    """Forward-fill NaNs in place (file order), then give leading NaNs the first value."""
    n = time_rec.shape[0]
    last = np.nan
    first = -1
    for i in range(n):
        t = time_rec[i]
        if np.isnan(t):
            time_rec[i] = last
        else:
            if first < 0:
                first = i
            last = t
    if first > 0:
        v = time_rec[first]
        for i in range(first):
            time_rec[i] = v
    return first >= 0



#: ``copy_records`` time field kinds (how the stored bytes read as a number)
TIME_NONE = -1
TIME_KINDS = {"B": 0, "M": 1, "b": 1, "H": 2, "C": 2, "h": 3, "c": 3, "I": 4, "E": 4, "i": 5, "e": 5, "L": 5,
              "Q": 6, "q": 7, "f": 8, "d": 9, "g": 10}


@njit(cache=True)
def _half_to_double(bits):
    """IEEE binary16 bit pattern -> its (exact) float64 value."""
    sign = -1.0 if bits & 0x8000 else 1.0
    exp = (bits >> 10) & 0x1F
    frac = bits & 0x3FF
    if exp == 0:
        return sign * math.ldexp(float(frac), -24)
    if exp == 31:
        return sign * np.inf if frac == 0 else np.nan
    return sign * math.ldexp(float(frac + 1024), exp - 25)


@njit(cache=True)
def _read_number(buf, at, kind):
    """The number stored little-endian at ``buf[at]`` as float64 (``TIME_KINDS`` ``kind``)."""
    if kind == 8 or kind == 9:
        size = 4 if kind == 8 else 8
        bits = np.uint64(0)
        for b in range(size):
            bits |= np.uint64(buf[at + b]) << np.uint64(8 * b)
        if kind == 8:
            return np.float64(np.array([np.uint32(bits)]).view(np.float32)[0])
        return np.array([bits]).view(np.float64)[0]
    if kind == 10:
        return _half_to_double(np.int64(buf[at]) | (np.int64(buf[at + 1]) << 8))
    size = 1 << (kind >> 1)
    bits = np.uint64(0)
    for b in range(size):
        bits |= np.uint64(buf[at + b]) << np.uint64(8 * b)
    if kind & 1 and size < 8:  # signed: sign-extend
        top = np.uint64(1) << np.uint64(8 * size - 1)
        if bits & top:
            return np.float64(np.int64(bits) - np.int64(top << np.uint64(1)))
        return np.float64(np.int64(bits))
    if kind & 1:
        return np.float64(np.int64(bits))
    return np.float64(bits)


@njit(cache=True)
def copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, total,
                 time_at, time_kind, time_inv, time_div, time_base, n_time):
    """Copy every record's wanted bytes into its group's row-major run, in one pass in file order.

    Record ``i`` belongs to group ``g = rec_group[i]`` (< 0: not wanted); its payload bytes
    ``[group_src[g], group_src[g] + group_len[g])`` land as the next row of the run starting at
    ``group_base[g]``, so a group's run is an ``(n, group_len[g])`` array of rows that a
    structured dtype turns into (strided) columns. Writes are one sequential stream per group.
    Unsigned indices let LLVM vectorise the byte loop (about 5x faster than signed ones).

    Time in the same pass: a group with a time field (``time_kind[g] != TIME_NONE``, stored at
    payload offset ``time_at[g]``) gets ``stored / time_inv[g]`` (when ``time_inv[g]`` is not 0:
    pymavlink's scaled value) ``/ time_div[g]`` seconds; a group without one inherits the last
    non-NaN time before the record (records before the first one get the first). Row ``r`` of
    group ``g`` gets its time at ``times[time_base[g] + r]``.

    Returns (rows buffer, times, whether any record had a non-NaN time).
    """
    out = np.empty(total, dtype=np.uint8)
    times = np.empty(n_time, dtype=np.float64)
    pos = group_base.copy()
    row = time_base.copy()
    one = np.uintp(1)
    last = np.nan
    first = -1
    for i in range(rec_off.shape[0]):
        g = np.intp(rec_group[i])
        if g < 0:
            continue
        size = np.uintp(group_len[g])
        src = np.uintp(rec_off[i] + 3 + group_src[g])
        dst = np.uintp(pos[g])
        j = np.uintp(0)
        while j < size:
            out[dst + j] = buf[src + j]
            j += one
        pos[g] = dst + size
        kind = time_kind[g]
        if kind == TIME_NONE:
            times[row[g]] = last
        else:
            t = _read_number(buf, rec_off[i] + 3 + time_at[g], kind)
            if time_inv[g] != 0.0:
                t = t / time_inv[g]
            t = t / time_div[g]
            times[row[g]] = t
            if not np.isnan(t):
                if first < 0:
                    first = i
                    v = t
                last = t
        row[g] += 1
    if first > 0:  # records before the first time inherit it
        row[:] = time_base
        for i in range(first):
            g = np.intp(rec_group[i])
            if g < 0:
                continue
            if time_kind[g] == TIME_NONE:
                times[row[g]] = v
            row[g] += 1
    return out, times, first >= 0


@njit(cache=True)
def distinct_rows(rows):
    """Dedupe the rows of a 2-D uint8 array (fixed-width byte strings) with a hash table.

    Returns ``codes`` (int32, one per row: which distinct value) and ``firsts`` (int64: the row
    where each distinct value first occurs, in order of first occurrence).
    """
    n, width = rows.shape
    slots = 16
    while slots < 2 * n:
        slots *= 2
    mask = slots - 1
    table = np.full(slots, -1, dtype=np.int64)  # slot -> index into firsts
    codes = np.empty(n, dtype=np.int32)
    firsts = np.empty(n, dtype=np.int64)
    count = 0
    for i in range(n):
        h = np.uint64(14695981039346656037)
        for j in range(width):
            h = (h ^ np.uint64(rows[i, j])) * np.uint64(1099511628211)
        slot = np.intp(h & np.uint64(mask))
        while True:
            k = table[slot]
            if k < 0:
                table[slot] = count
                firsts[count] = i
                codes[i] = count
                count += 1
                break
            r = firsts[k]
            same = True
            for j in range(width):
                if rows[r, j] != rows[i, j]:
                    same = False
                    break
            if same:
                codes[i] = k
                break
            slot = (slot + 1) & mask
    return codes, firsts[:count].copy()


@njit(cache=True)
def order_by_type(rec_type):
    """Stable counting sort of record indices by type id: (order, counts per type id)."""
    counts = np.zeros(256, dtype=np.int64)
    for i in range(rec_type.shape[0]):
        counts[rec_type[i]] += 1
    pos = np.zeros(256, dtype=np.int64)
    for t in range(1, 256):
        pos[t] = pos[t - 1] + counts[t - 1]
    order = np.empty(rec_type.shape[0], dtype=np.int64)
    for i in range(rec_type.shape[0]):
        t = rec_type[i]
        order[pos[t]] = i
        pos[t] += 1
    return order, counts
