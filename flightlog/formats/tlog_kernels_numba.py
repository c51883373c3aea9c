"""The tlog reader's framing walk compiled by numba: the fallback of
:mod:`flightlog.formats.tlog_kernels` when the C extension ``flightlog.formats._tlogframe`` was
not built (same arguments, same results; ``tests/test_native_kernels.py`` holds the two to that).
Loaded only when needed.
"""

from __future__ import annotations

import numpy as np

from flightlog.jit import njit


@njit(cache=True, nogil=True)
def _x25(data, start, stop, extra):
    crc = 0xFFFF
    for k in range(start, stop):
        tmp = (data[k] ^ (crc & 0xFF)) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    tmp = (extra ^ (crc & 0xFF)) & 0xFF
    tmp = (tmp ^ (tmp << 4)) & 0xFF
    crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


@njit(cache=True, nogil=True)
def _stamp(data, pos):
    value = np.uint64(0)
    for k in range(8):
        value = (value << np.uint64(8)) | np.uint64(data[pos + k])
    return value


@njit(cache=True, nogil=True)
def _entry(data, pos, crc_extra):
    """Examine a possible entry (stamp + packet) at ``pos``.

    Returns (code, total_length, msgid): code 0 = good packet, 1 = well-framed packet with an
    unknown id (CRC not checkable), -1 = not a packet, -2 = bad CRC, -3 = runs past the end.
    """
    n = data.shape[0]
    p = pos + 8
    if p + 1 >= n:
        return -3, 0, -1
    magic = data[p]
    if magic == 0xFE:
        header = 6
        signature = 0
    elif magic == 0xFD:
        header = 10
        signature = 0
        if p + 2 >= n:
            return -3, 0, -1
        flags = data[p + 2]
        if flags & 0xFE:
            return -1, 0, -1
        if flags & 1:
            signature = 13
    else:
        return -1, 0, -1
    length = data[p + 1]
    total = header + length + 2 + signature
    if p + total > n:
        return -3, 8 + total, -1
    if header == 6:
        msgid = np.int64(data[p + 5])
    else:
        msgid = np.int64(data[p + 7]) | (np.int64(data[p + 8]) << 8) | (np.int64(data[p + 9]) << 16)
    if msgid >= crc_extra.shape[0] or crc_extra[msgid] < 0:
        return 1, 8 + total, msgid
    crc = _x25(data, p + 1, p + header + length, crc_extra[msgid])
    stored = np.int64(data[p + header + length]) | (np.int64(data[p + header + length + 1]) << 8)
    if crc != stored:
        return -2, 8 + total, msgid
    return 0, 8 + total, msgid


@njit(cache=True, nogil=True)
def _frame(data, crc_extra, min_us, max_us, window_us):
    """Walk a tlog; return entry starts, statuses and damage spans (start, length, kind)."""
    n = data.shape[0]
    cap = n // 16 + 2  # an entry takes at least 16 bytes; each damage span precedes an entry or EOF
    starts = np.empty(cap, dtype=np.int64)
    status = np.empty(cap, dtype=np.int8)
    span_start = np.empty(cap, dtype=np.int64)
    span_len = np.empty(cap, dtype=np.int64)
    span_kind = np.empty(cap, dtype=np.int8)
    count = 0
    spans = 0
    last = np.int64(-1)  # last good stamp (µs); -1 = none yet
    pos = 0
    while pos < n:
        code, total, msgid = _entry(data, pos, crc_extra)
        if code == 0:
            starts[count] = pos
            status[count] = 0
            count += 1
            # a good packet with a wild stamp must not move the resync window
            stamp = np.int64(_stamp(data, pos) & np.uint64(0x7FFFFFFFFFFFFFFF))
            if last >= 0:
                if abs(stamp - last) <= window_us:
                    last = stamp
            elif min_us <= stamp <= max_us:
                last = stamp
            pos += total
            continue
        if code == 1:
            # unknown id: believe the framing only when the next entry is good (or at EOF)
            nxt = pos + total
            ok = nxt == n
            if not ok:
                code2, _t2, _m2 = _entry(data, nxt, crc_extra)
                ok = code2 == 0
            if ok:
                starts[count] = pos
                status[count] = 1
                count += 1
                pos = nxt
                continue
        first_code = code
        # resynchronise: next position holding a good packet with a believable stamp
        q = pos + 1
        found = False
        while q < n:
            if q + 8 < n and (data[q + 8] == 0xFE or data[q + 8] == 0xFD):
                stamp = np.int64(_stamp(data, q) & np.uint64(0x7FFFFFFFFFFFFFFF))
                if last >= 0:
                    plausible = abs(stamp - last) <= window_us
                else:
                    plausible = min_us <= stamp <= max_us
                if plausible:
                    c2, _t2, _m2 = _entry(data, q, crc_extra)
                    if c2 == 0:
                        found = True
                        break
            q += 1
        span_start[spans] = pos
        span_len[spans] = q - pos
        if not found and first_code == -3:
            span_kind[spans] = 2
        elif first_code == -2 or first_code == 1:
            span_kind[spans] = 1
        else:
            span_kind[spans] = 0
        spans += 1
        pos = q
    return starts[:count], status[:count], span_start[:spans], span_len[:spans], span_kind[:spans]


