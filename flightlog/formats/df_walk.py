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
its group's row-major run), :func:`timed_times` / :func:`timed_records` (the timed records in file order),
:func:`inherit_time` (time of records without a time column) and :func:`distinct_rows` (hash
dedupe of fixed-width strings). All work on ``uint8`` arrays and
never create a Python object per record.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from flightlog.jit import njit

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

#: walk end states (:attr:`Walk.end_state`)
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


@dataclass(frozen=True)
class Walk:
    """What :func:`walk_records` found.

    Attributes
    ----------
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

    rec_off: np.ndarray
    rec_type: np.ndarray
    skip_start: np.ndarray
    skip_end: np.ndarray
    end_state: int
    end_offset: int

    @property
    def truncated(self) -> bool:
        """The last record starts at ``end_offset`` but does not fit in the buffer."""
        return self.end_state == END_TRUNCATED


def walk_records(buf, initial_lengths, char_sizes=CHAR_SIZES, validate_after_skip=True) -> Walk:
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
    Walk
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
    return Walk(rec_off[:count].copy(), rec_type[:count].copy(), skip_start[:nskip].copy(),
                skip_end[:nskip].copy(), int(end_state), int(end_offset))


def copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, total):
    """Copy every record's wanted bytes into its group's row-major run, in one pass in file order.

    Record ``i`` belongs to group ``g = rec_group[i]`` (< 0: not wanted); its payload bytes
    ``[group_src[g], group_src[g] + group_len[g])`` land as the next row of the run starting at
    ``group_base[g]`` of a ``total``-byte buffer (returned), so a group's run is an
    ``(n, group_len[g])`` array of rows that a structured dtype turns into (strided) columns.
    """
    # allocated by numpy, not inside the kernel: numpy asks for huge pages on large buffers,
    # which spares thousands of page faults on a first read
    out = np.empty(total, dtype=np.uint8)
    _copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, out)
    return out


@njit(cache=True)
def _copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, out):
    """:func:`copy_records` into ``out``. Writes are one sequential stream per group. Unsigned
    indices let LLVM vectorise the byte loop (about 5x faster than signed ones)."""
    pos = group_base.copy()
    one = np.uintp(1)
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


@njit(cache=True)
def inherit_time(rec_group, has_time, time_base, times):
    """Give the records of groups without a time column the time of the records before them.

    Row ``r`` of group ``g`` (records in file order, ``rec_group`` as in :func:`copy_records`)
    has its time at ``times[time_base[g] + r]``: already there when ``has_time[g]``; otherwise
    set here to the last non-NaN time of an earlier record, or, for records before the first
    one, to that first time. Returns whether any record has a non-NaN time.
    """
    row = time_base.copy()
    last = np.nan
    first = -1
    for i in range(rec_group.shape[0]):
        g = np.intp(rec_group[i])
        if g < 0:
            continue
        if has_time[g]:
            t = times[row[g]]
            if not np.isnan(t):
                if first < 0:
                    first = i
                last = t
        else:
            times[row[g]] = last
        row[g] += 1
    if first > 0:  # the records before the first time: NaN so far, now that first time
        v = np.nan
        row[:] = time_base
        for i in range(first + 1):
            g = np.intp(rec_group[i])
            if g < 0:
                continue
            if i == first:
                v = times[row[g]]
            row[g] += 1
        row[:] = time_base
        for i in range(first):
            g = np.intp(rec_group[i])
            if g < 0:
                continue
            if not has_time[g]:
                times[row[g]] = v
            row[g] += 1
    return first >= 0


@njit(cache=True)
def timed_times(rec_group, has_time, time_base, times, count):
    """The own times of the records that carry one, in file order (``count`` of them), from
    ``times`` laid out as in :func:`inherit_time`."""
    row = time_base.copy()
    out = np.empty(count, dtype=np.float64)
    k = 0
    for i in range(rec_group.shape[0]):
        g = np.intp(rec_group[i])
        if g < 0:
            continue
        if has_time[g]:
            out[k] = times[row[g]]
            k += 1
        row[g] += 1
    return out


@njit(cache=True)
def timed_records(rec_group, has_time, time_base, positions):
    """For positions (ascending) in the sequence of :func:`timed_times`: each record's index in
    the walk and the slot of its time in ``times``."""
    row = time_base.copy()
    rec = np.empty(positions.shape[0], dtype=np.int64)
    slot = np.empty(positions.shape[0], dtype=np.int64)
    k = 0
    p = 0
    for i in range(rec_group.shape[0]):
        if p == positions.shape[0]:
            break
        g = np.intp(rec_group[i])
        if g < 0:
            continue
        if has_time[g]:
            if k == positions[p]:
                rec[p] = i
                slot[p] = row[g]
                p += 1
            k += 1
        row[g] += 1
    return rec, slot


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


def order_by_type(rec_type):
    """Stable counting sort of record indices by type id: (order, counts per type id)."""
    order = np.empty(rec_type.shape[0], dtype=np.int64)  # numpy's allocation: see copy_records
    return order, _order_by_type(rec_type, order)


@njit(cache=True)
def _order_by_type(rec_type, order):
    counts = np.zeros(256, dtype=np.int64)
    for i in range(rec_type.shape[0]):
        counts[rec_type[i]] += 1
    pos = np.zeros(256, dtype=np.int64)
    for t in range(1, 256):
        pos[t] = pos[t - 1] + counts[t - 1]
    for i in range(rec_type.shape[0]):
        t = rec_type[i]
        order[pos[t]] = i
        pos[t] += 1
    return counts

