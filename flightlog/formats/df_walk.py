"""Compiled kernels over a DataFlash buffer: the C extension ``flightlog.formats._dfwalk``
(``flightlog/formats/_dfwalk.c``), wrapped here; these docstrings are its specification.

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

The buffer may be a memory map of the user's file: every kernel that reads it, and
:func:`take` / :func:`byte_range` (the way other code reads its bytes), runs under a SIGBUS
guard in C, so a file truncated while mapped makes the kernel raise :data:`BytesVanished` (the file
opener turns it into :class:`~flightlog.errors.UnreadableLogError`) instead of killing the
process. The arrays are allocated here with numpy; the C code only fills them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.formats import _dfwalk as _native

#: raised (an ``OSError``) by a kernel whose mapped buffer lost its pages (the file was cut)
BytesVanished = _native.BytesVanished
from flightlog.formats.dfformat import FMT_LENGTH, STORAGE

#: byte value of a format character -> payload bytes it takes (0 = unsupported character)
CHAR_SIZES = np.zeros(256, dtype=np.int64)
for _char, _dtype in STORAGE.items():
    CHAR_SIZES[ord(_char)] = _dtype.itemsize

#: walk end states (:attr:`Walk.end_state`)
END_CLEAN = 0  # every byte consumed by records (or by skipped spans reaching the end)
END_TRUNCATED = 1  # a header with a known type whose record does not fit: stopped there


def prescan_fmt_offsets(buf):
    """Offsets of the FMT records pymavlink's indexer takes, in file order (int64 array).

    The indexer walks from the start: at ``A3 95`` with a type whose length it knows (FMT: 89
    bytes; a type whose FMT it met: the FMT's declared Length, unless below 3) it jumps the
    record, else it moves one byte on; it stops at an FMT whose Length byte lies past the end.
    """
    out = np.empty(buf.shape[0] // FMT_LENGTH + 1, dtype=np.int64)  # FMT records cannot overlap
    return out[: _native.prescan(buf, out, True)].copy()


def _walk(buf, initial_lengths, validate_after_skip, rec_off, rec_type, skip_start, skip_end):
    """One sequential walk (C), storing what fits in the given arrays.

    Returns (records, spans, end_state, end_offset) counted in full even when the arrays were
    too small, so the caller can rerun with exact sizes. A record length comes from the table
    (``initial_lengths``, FMT always 89); an FMT record met redefines its type's length to what
    its format characters add up to (:data:`CHAR_SIZES`) plus 3, or 0 (unusable) when a
    character is unsupported or the sum disagrees with its Length field.
    """
    return _native.walk(buf, np.ascontiguousarray(initial_lengths, dtype=np.int64), CHAR_SIZES,
                        bool(validate_after_skip), True, rec_off, rec_type, skip_start, skip_end)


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


def walk_records(buf, initial_lengths, validate_after_skip=True) -> Walk:
    """Sequential record walk.

    Parameters
    ----------
    buf : uint8 array
        The whole log.
    initial_lengths : int64 array (256,)
        Record length per type id at the start (0 = unknown / unusable type).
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
    count, nskip, end_state, end_offset = _walk(buf, initial_lengths, validate_after_skip,
                                                rec_off, rec_type, skip_start, skip_end)
    if count > rec_off.shape[0] or nskip > skip_start.shape[0]:
        rec_off = np.empty(count, dtype=np.int64)
        rec_type = np.empty(count, dtype=np.uint8)
        skip_start = np.empty(nskip, dtype=np.int64)
        skip_end = np.empty(nskip, dtype=np.int64)
        _walk(buf, initial_lengths, validate_after_skip, rec_off, rec_type, skip_start, skip_end)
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
    _native.copy_records(buf, rec_off, np.ascontiguousarray(rec_group, dtype=np.int32),
                         np.ascontiguousarray(group_src, dtype=np.int64),
                         np.ascontiguousarray(group_len, dtype=np.int64),
                         np.ascontiguousarray(group_base, dtype=np.int64), out)
    return out


def take(buf, offsets, width: int) -> np.ndarray:
    """``(len(offsets), width)`` uint8 copy of ``buf[off:off + width]`` for each offset.

    The one way code outside the kernels reads bytes of a (possibly memory-mapped) log: the
    copy runs under the kernels' SIGBUS guard.
    """
    offsets = np.ascontiguousarray(offsets, dtype=np.int64).reshape(-1)
    out = np.empty((offsets.size, int(width)), dtype=np.uint8)
    _native.take(buf, offsets, int(width), out.reshape(-1))
    return out


def byte_range(buf, start: int, stop: int) -> bytes:
    """``bytes(buf[start:stop])`` (clipped to the buffer), read under the SIGBUS guard."""
    start, stop = max(0, int(start)), min(int(buf.shape[0]), int(stop))
    if stop <= start:
        return b""
    return take(buf, [start], stop - start).tobytes()


def _groups(rec_group, has_time, time_base):
    return (np.ascontiguousarray(rec_group, dtype=np.int32), np.ascontiguousarray(has_time, dtype=np.bool_),
            np.ascontiguousarray(time_base, dtype=np.int64))


def inherit_time(rec_group, has_time, time_base, times):
    """Give the records of groups without a time column the time of the records before them.

    Row ``r`` of group ``g`` (records in file order, ``rec_group`` as in :func:`copy_records`)
    has its time at ``times[time_base[g] + r]``: already there when ``has_time[g]``; otherwise
    set here to the last non-NaN time of an earlier record, or, for records before the first
    one, to that first time. Returns whether any record has a non-NaN time.
    """
    return _native.inherit_time(*_groups(rec_group, has_time, time_base), times)


def timed_times(rec_group, has_time, time_base, times, count):
    """The own times of the records that carry one, in file order (``count`` of them), from
    ``times`` laid out as in :func:`inherit_time`."""
    out = np.empty(int(count), dtype=np.float64)
    found = _native.timed_times(*_groups(rec_group, has_time, time_base), times, out)
    if found != out.size:
        raise ValueError(f"timed_times: {found} timed records, {out.size} expected")
    return out


def timed_records(rec_group, has_time, time_base, positions):
    """For positions (ascending) in the sequence of :func:`timed_times`: each record's index in
    the walk and the slot of its time in ``times``."""
    positions = np.ascontiguousarray(positions, dtype=np.int64)
    rec = np.empty(positions.size, dtype=np.int64)
    slot = np.empty(positions.size, dtype=np.int64)
    found = _native.timed_records(*_groups(rec_group, has_time, time_base), positions, rec, slot)
    if found != positions.size:
        raise ValueError(f"timed_records: {found} of {positions.size} positions found")
    return rec, slot


def distinct_rows(rows):
    """Dedupe the rows of a 2-D uint8 array (fixed-width byte strings) with a hash table.

    Returns ``codes`` (int32, one per row: which distinct value) and ``firsts`` (int64: the row
    where each distinct value first occurs, in order of first occurrence). ``rows`` may be a
    strided view (a column of a row-major run).
    """
    n = rows.shape[0]
    codes = np.empty(n, dtype=np.int32)
    firsts = np.empty(n, dtype=np.int64)
    count = _native.distinct_rows(rows, codes, firsts)
    return codes, firsts[:count].copy()


def order_by_type(rec_type):
    """Stable counting sort of record indices by type id: (order, counts per type id)."""
    order = np.empty(rec_type.shape[0], dtype=np.int64)  # numpy's allocation: see copy_records
    counts = np.empty(256, dtype=np.int64)
    _native.order_by_type(rec_type, order, counts)
    return order, counts
