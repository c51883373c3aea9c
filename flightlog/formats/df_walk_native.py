"""The DataFlash kernels of :mod:`flightlog.formats.df_walk` in C (``flightlog/formats/_dfwalk.c``),
with the numba kernels' exact signatures and results, so the reader can take either.

``_prescan``, ``_walk``, ``_copy_records``, ``inherit_time``, ``distinct_rows`` and
``_order_by_type`` here take and return what the numba functions of the same names do; the
arrays they return are allocated with numpy and filled by the C code. ``AVAILABLE`` is False
when the extension was not built (no compiler at install time).
"""

from __future__ import annotations

import numpy as np

try:
    from flightlog.formats import _dfwalk as _native
except ImportError:  # pragma: no cover - an install without a C compiler
    _native = None

AVAILABLE = _native is not None


def _prescan(buf, out, store):
    """FMT records pymavlink's indexer takes (offsets into ``out`` when ``store``); their count."""
    return _native.prescan(buf, out, bool(store))


def _walk(buf, initial_lengths, char_sizes, validate_after_skip, store, rec_off, rec_type, skip_start, skip_end):
    """The sequential record walk: (records, spans, end state, end offset), outputs filled when ``store``."""
    return _native.walk(buf, np.ascontiguousarray(initial_lengths, dtype=np.int64),
                        np.ascontiguousarray(char_sizes, dtype=np.int64), bool(validate_after_skip), bool(store),
                        rec_off, rec_type, skip_start, skip_end)


def _copy_records(buf, rec_off, rec_group, group_src, group_len, group_base, out):
    """Every record's wanted bytes as the next row of its group's run in ``out``."""
    _native.copy_records(buf, rec_off, np.ascontiguousarray(rec_group, dtype=np.int32),
                         np.ascontiguousarray(group_src, dtype=np.int64), np.ascontiguousarray(group_len, dtype=np.int64),
                         np.ascontiguousarray(group_base, dtype=np.int64), out)


def inherit_time(rec_group, has_time, time_base, times):
    """Times of records without a time column from the records before them; whether any is timed."""
    return _native.inherit_time(np.ascontiguousarray(rec_group, dtype=np.int32),
                                np.ascontiguousarray(has_time, dtype=np.bool_),
                                np.ascontiguousarray(time_base, dtype=np.int64), times)


def distinct_rows(rows):
    """(codes int32, firsts int64) of the distinct rows of a 2-D uint8 array, by first occurrence."""
    n = rows.shape[0]
    codes = np.empty(n, dtype=np.int32)
    firsts = np.empty(n, dtype=np.int64)
    count = _native.distinct_rows(rows, codes, firsts)
    return codes, firsts[:count].copy()


def _order_by_type(rec_type, order):
    """Stable counting sort of the records by type id into ``order``; the counts per type id."""
    counts = np.empty(256, dtype=np.int64)
    _native.order_by_type(rec_type, order, counts)
    return counts
