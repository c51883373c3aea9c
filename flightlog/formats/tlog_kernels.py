"""Kernels of the tlog reader: the C extension ``flightlog.formats._tlogframe``.

* :func:`frame` walks the entries (8-byte big-endian receive stamp, then a MAVLink 1 or 2
  packet), checks every packet's x25 CRC (with the message's CRC extra) and resynchronises
  after damage (``_tlogframe.c`` documents the rules);
* :func:`entry_fields` reads the header of every entry found;
* :func:`group_payloads` groups the entries by message id and copies each id's payloads into
  one zero-padded row-major run (MAVLink 2 truncates trailing zero bytes).

The C code (``flightlog/formats/_tlogframe.c``) is built at install time; it costs a shared
library load where numba cost its import and the loading of its cached machine code.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from flightlog.formats import _tlogframe as _native


def frame(data: np.ndarray, crc_extra: np.ndarray, min_us: int, max_us: int, window_us: int):
    """Walk a tlog: (entry starts, statuses (0 good, 1 unknown id), damage span starts, lengths,
    kinds (0 corrupt, 1 bad packet, 2 truncated))."""
    cap = data.shape[0] // 16 + 2  # an entry takes >= 16 bytes; each span precedes an entry or the end
    starts = np.empty(cap, dtype=np.int64)
    status = np.empty(cap, dtype=np.int8)
    span_start = np.empty(cap, dtype=np.int64)
    span_len = np.empty(cap, dtype=np.int64)
    span_kind = np.empty(cap, dtype=np.int8)
    count, spans = _native.frame(data, np.ascontiguousarray(crc_extra, dtype=np.int16), int(min_us), int(max_us),
                                 int(window_us), starts, status, span_start, span_len, span_kind)
    return (starts[:count].copy(), status[:count].copy(), span_start[:spans].copy(), span_len[:spans].copy(),
            span_kind[:spans].copy())


class EntryFields(NamedTuple):
    """Header fields of each entry: MAVLink 2 or not, payload length, system and component
    ids, message id, payload offset and the receive stamp (µs since the epoch, as stored)."""

    version2: np.ndarray
    length: np.ndarray
    sysid: np.ndarray
    compid: np.ndarray
    msgid: np.ndarray
    payload: np.ndarray
    stamp_us: np.ndarray


def entry_fields(data: np.ndarray, starts: np.ndarray) -> EntryFields:
    """The header fields of the entries starting at ``starts`` (as :func:`frame` found them)."""
    n = starts.size
    version2 = np.empty(n, dtype=np.bool_)
    length = np.empty(n, dtype=np.int64)
    sysid = np.empty(n, dtype=np.uint8)
    compid = np.empty(n, dtype=np.uint8)
    msgid = np.empty(n, dtype=np.int64)
    stamp = np.empty(n, dtype=np.uint64)
    _native.fields(data, np.ascontiguousarray(starts, dtype=np.int64), version2, length, sysid, compid, msgid, stamp)
    payload = starts + 8 + np.where(version2, 10, 6)
    return EntryFields(version2, length, sysid, compid, msgid, payload, stamp)


def _rows(data: np.ndarray, offsets: np.ndarray, lengths: np.ndarray, size: int) -> np.ndarray:
    """``(n, size)`` uint8 matrix of the bytes from ``offsets``, zero past ``lengths`` (numpy)."""
    if size == 0 or offsets.size == 0:
        return np.zeros((offsets.size, size), dtype=np.uint8)
    cols = np.arange(size, dtype=np.int64)
    index = offsets[:, None] + cols[None, :]
    valid = cols[None, :] < lengths[:, None]
    np.minimum(index, data.size - 1, out=index)
    out = data[index]
    out[~valid] = 0
    return out


def ids_present(msgid: np.ndarray, keep: np.ndarray, top: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Entries with ``keep`` grouped by message id (ids below ``top``): (order: entry indices, id
    after id, each in file order; the ids present, ascending; how many entries each has)."""
    order = np.empty(msgid.size, dtype=np.int64)
    counts = np.empty(top, dtype=np.int64)
    kept = _native.order_by_id(np.ascontiguousarray(msgid, dtype=np.int64), np.ascontiguousarray(keep, dtype=np.bool_),
                               order, counts)
    ids = np.flatnonzero(counts)
    return order[:kept], ids, counts[ids]


def group_payloads(data: np.ndarray, fields: EntryFields, order: np.ndarray, groups: list[tuple[int, int, int, int]],
                   top: int) -> list[np.ndarray]:
    """Per group ``(msgid, first, count, size)`` (its entries are ``order[first:first + count]``,
    as :func:`ids_present` ordered them), the ``(count, size)`` uint8 matrix of their payloads,
    zero-padded; views of one buffer filled in one pass over the entries in file order."""
    count = np.array([c for _, _, c, _ in groups], dtype=np.int64)
    size = np.array([w for _, _, _, w in groups], dtype=np.int64)
    base = np.concatenate(([0], np.cumsum(count * size))).astype(np.int64)
    group_of_id = np.full(top, -1, dtype=np.int64)
    group_of_id[[mid for mid, _, _, _ in groups]] = np.arange(len(groups))
    out = np.empty(int(base[-1]), dtype=np.uint8)
    _native.gather(data, fields.payload, fields.length, fields.msgid, group_of_id, size, base[:-1].copy(), out)
    return [out[base[g]:base[g + 1]].reshape(c, w) for g, (c, w) in enumerate(zip(count.tolist(), size.tolist()))]
