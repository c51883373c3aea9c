"""MAVLink telemetry log (``.tlog``) reader (LOGFORMAT.md section 4).

A tlog is a sequence of entries: an 8-byte big-endian uint64 receive time (µs since the Unix
epoch; MAVProxy keeps a link number in the two low bits) followed by one MAVLink v1 or v2
packet. Decoding follows pymavlink's ``mavutil.mavlink_connection(path)`` + ``recv_msg()``
field for field, but is done in bulk:

1. a compiled walk (:mod:`flightlog.formats.tlog_kernels`) frames every entry and verifies its
   x25 CRC (with ``crc_extra``);
   damage is skipped by scanning forward for the next entry whose CRC is good and whose time
   stamp is within three days of the last good one (pymavlink's own window);
2. per message id, the payloads are gathered into one zero-padded ``(n, wire_size)`` byte
   matrix (MAVLink 2 truncates trailing zero bytes), viewed as a structured dtype built from
   the wire-order fields, and reordered to pymavlink's ``fieldnames`` order.

Values are as pymavlink gives them: integers and floats in their wire types, numeric arrays
as one 1-D numpy array per row, char arrays cut at the first NUL and decoded as ASCII with
``errors="replace"``. Message definitions come from ``pymavlink.dialects.v20.ardupilotmega``.
"""

from __future__ import annotations

import logging
import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from flightlog.formats import ALWAYS_READ, TLOG_MAX_US, TLOG_MIN_US
from flightlog.formats.frame_blocks import frame_of
from flightlog.formats.opening import read_parsed
from flightlog.formats.timecheck import check_times, time_issues
from flightlog.formats.tlog_kernels import _rows, entry_fields, frame, group_payloads, ids_present
from flightlog.table import Messages, Table
from flightlog.log import (
    ISSUE_BAD_PACKET,
    ISSUE_CORRUPT,
    ISSUE_NOTE,
    ISSUE_TIME,
    ISSUE_TRUNCATED,
    MessageFormat,
    ParsedLog,
    ParseIssue,
)

logger = logging.getLogger(__name__)

#: resynchronisation accepts a time stamp only within this distance of the last good one
RESYNC_WINDOW_US = 3 * 24 * 3600 * 1_000_000
#: ``time_boot_ms`` falling back by more than this (ms) between messages means a reboot
REBOOT_DROP_MS = 2000.0
#: a boot needs at least this many messages to count (fewer: stale or corrupt time stamps)
MIN_BOOT_SAMPLES = 3
#: at most this many individual damage issues; the rest are summarised in one note
MAX_SPAN_ISSUES = 200

_MARKER_V1 = 0xFE
_MARKER_V2 = 0xFD
_IFLAG_SIGNED = 0x01
_SIGNATURE_LEN = 13

# entry status codes produced by the framing walk
_OK = 0
_UNKNOWN_ID = 1

# damage span kinds produced by the framing walk
_SPAN_CORRUPT = 0
_SPAN_BAD_PACKET = 1
_SPAN_TRUNCATED = 2

_STRUCT_TO_NUMPY = {
    "B": "u1", "b": "i1", "H": "<u2", "h": "<i2", "I": "<u4", "i": "<i4",
    "Q": "<u8", "q": "<i8", "f": "<f4", "d": "<f8",
}


# --------------------------------------------------------------------------- definitions
@dataclass(frozen=True)
class _Field:
    """One wire field of a MAVLink message."""

    name: str
    kind: str  # "scalar" | "array" | "chars"
    dtype: str  # numpy dtype of one element ("S<n>" for chars)
    count: int  # array length (1 for scalars)


@dataclass(frozen=True)
class _Layout:
    """Everything needed to decode one message id in bulk."""

    msgid: int
    name: str
    wire_size: int
    wire_dtype: np.dtype
    fields: dict  # name -> _Field
    fieldnames: tuple[str, ...]
    units: tuple[str, ...]
    instance_field: str | None


def _layout_of(cls) -> _Layout:
    tokens = re.findall(r"(\d*)([a-zA-Z?])", cls.unpacker.format.lstrip("<"))
    if len(tokens) != len(cls.ordered_fieldnames):
        raise ValueError(f"cannot map struct format of {cls.msgname}")
    names, formats, fields = [], [], {}
    for (count_txt, char), name in zip(tokens, cls.ordered_fieldnames):
        count = int(count_txt) if count_txt else 1
        if char == "s":
            field = _Field(name, "chars", f"S{count}", count)
            fmt = np.dtype(f"S{count}")
        elif count > 1:
            field = _Field(name, "array", _STRUCT_TO_NUMPY[char], count)
            fmt = np.dtype((_STRUCT_TO_NUMPY[char], (count,)))
        else:
            field = _Field(name, "scalar", _STRUCT_TO_NUMPY[char], 1)
            fmt = np.dtype(_STRUCT_TO_NUMPY[char])
        names.append(name)
        formats.append(fmt)
        fields[name] = field
    wire_dtype = np.dtype({"names": names, "formats": formats})
    if wire_dtype.itemsize != cls.unpacker.size:
        raise ValueError(f"wire size mismatch for {cls.msgname}")
    units = tuple(str(cls.fieldunits_by_name.get(f, "")) for f in cls.fieldnames)
    return _Layout(
        msgid=int(cls.id), name=str(cls.msgname), wire_size=int(cls.unpacker.size),
        wire_dtype=wire_dtype, fields=fields, fieldnames=tuple(cls.fieldnames), units=units,
        instance_field=getattr(cls, "instance_field", None),
    )


@lru_cache(maxsize=1)
def _definitions() -> tuple[dict[int, _Layout], np.ndarray]:
    """Layouts per message id and the crc_extra table (-1 = unknown id)."""
    from pymavlink.dialects.v20 import ardupilotmega as dialect

    layouts: dict[int, _Layout] = {}
    top = max(dialect.mavlink_map)
    crc_extra = np.full(top + 1, -1, dtype=np.int16)
    for msgid, cls in dialect.mavlink_map.items():
        try:
            layouts[int(msgid)] = _layout_of(cls)
        except (ValueError, KeyError) as exc:  # an id we cannot decode is treated as unknown
            logger.warning("MAVLink message %s not decodable in bulk: %s", cls.msgname, exc)
            continue
        crc_extra[msgid] = int(cls.crc_extra)
    return layouts, crc_extra


# --------------------------------------------------------------------------- decoding
def _decode_chars(values: np.ndarray) -> np.ndarray:
    """pymavlink's char-array rule: cut at the first NUL, ASCII with ``errors="replace"``."""
    cache: dict[bytes, str] = {}
    out = np.empty(values.size, dtype=object)
    for k, raw in enumerate(values.tolist()):
        text = cache.get(raw)
        if text is None:
            text = raw.split(b"\x00", 1)[0].decode("ascii", errors="replace")
            cache[raw] = text
        out[k] = text
    return out


def _message_frame(layout: _Layout, rows: np.ndarray) -> dict[str, object]:
    """Columns (fieldnames order) from the structured wire rows."""
    columns: dict[str, object] = {}
    for name in layout.fieldnames:
        field = layout.fields[name]
        values = rows[name]
        if field.kind == "scalar":
            columns[name] = values.astype(np.dtype(field.dtype).newbyteorder("="), copy=True)
        elif field.kind == "chars":
            columns[name] = _decode_chars(values)
        else:
            matrix = np.ascontiguousarray(values).astype(np.dtype(field.dtype).newbyteorder("="))
            cells = np.empty(matrix.shape[0], dtype=object)
            for k in range(matrix.shape[0]):
                cells[k] = matrix[k]
            columns[name] = cells
    return columns


@dataclass(frozen=True)
class _BootClock:
    """Receive-time to boot-time mapping of one system: one offset per boot (reboots split it)."""

    start_s: np.ndarray  # receive time (s since the epoch) at which each boot's segment starts
    offset_s: np.ndarray  # median ``timestamp - time_boot_ms / 1e3`` of each boot

    def boot_time(self, timestamp: np.ndarray) -> np.ndarray:
        seg = np.maximum(np.searchsorted(self.start_s, timestamp, side="right") - 1, 0)
        return timestamp - self.offset_s[seg]


@dataclass(frozen=True)
class _ClockSamples:
    """Every packet from an autopilot (compid 1) that carries ``time_boot_ms``, whatever a read
    asks for (so a filtered read maps receive times exactly as a full one)."""

    timestamp: np.ndarray  # receive time, s since the epoch
    sysid: np.ndarray
    boot_ms: np.ndarray  # float64


def _clock_samples(buf, layouts, fields, known, timestamp, stamp_ok) -> _ClockSamples:
    pick = known & (fields.compid == 1) & stamp_ok
    parts: list[tuple[np.ndarray, np.ndarray]] = []
    for mid in np.unique(fields.msgid[pick]).tolist():
        layout = layouts[mid]
        if "time_boot_ms" not in layout.fields:
            continue
        at = layout.wire_dtype.fields["time_boot_ms"][1]
        sel = np.flatnonzero(pick & (fields.msgid == mid))
        raw = _rows(buf, fields.payload[sel] + at, np.clip(fields.length[sel] - at, 0, 4), 4)
        parts.append((sel, raw.view("<u4").ravel().astype(np.float64)))
    if not parts:
        empty = np.zeros(0)
        return _ClockSamples(empty, np.zeros(0, dtype=np.uint8), empty)
    sel = np.concatenate([p[0] for p in parts])
    return _ClockSamples(timestamp[sel], fields.sysid[sel], np.concatenate([p[1] for p in parts]))


def _boot_clocks(samples: _ClockSamples, issues: list[ParseIssue]) -> dict[int, _BootClock]:
    """Per sysid, the boot clock estimated from its autopilot's (compid 1) ``time_boot_ms``.

    A reboot shows as ``time_boot_ms`` falling back by more than :data:`REBOOT_DROP_MS` between
    consecutive messages (receive order); each boot gets the median offset of its messages.
    Boots with fewer than :data:`MIN_BOOT_SAMPLES` messages are treated as outliers.
    """
    clocks: dict[int, _BootClock] = {}
    for s in np.unique(samples.sysid).tolist():
        mine = samples.sysid == s
        ts, boot_ms = samples.timestamp[mine], samples.boot_ms[mine]
        order = np.argsort(ts, kind="stable")
        ts, boot_ms = ts[order], boot_ms[order]
        delta = ts - boot_ms / 1e3
        cuts = np.flatnonzero(boot_ms[1:] < boot_ms[:-1] - REBOOT_DROP_MS) + 1
        bounds = np.concatenate(([0], cuts, [ts.size]))
        start, offset = [], []
        for lo, hi in zip(bounds[:-1].tolist(), bounds[1:].tolist()):
            if hi - lo >= MIN_BOOT_SAMPLES:
                start.append(ts[lo])
                offset.append(float(np.median(delta[lo:hi])))
        if not start:
            start, offset = [ts[0]], [float(np.median(delta))]
        if len(start) > 1:
            issues.append(ParseIssue(ISSUE_TIME, None, 0,
                                     f"system {s} rebooted {len(start) - 1} time(s) during the log (time_boot_ms "
                                     "restarts); time_s restarts with each boot"))
        clocks[int(s)] = _BootClock(np.asarray(start, dtype=np.float64), np.asarray(offset, dtype=np.float64))
    return clocks


def _add_time(columns: dict[str, dict[str, object]], stamp_ok: dict[str, np.ndarray],
              clocks: dict[int, _BootClock], issues: list[ParseIssue]) -> None:
    """Add ``time_s`` (seconds since boot) to every message's columns; a message without
    ``time_boot_ms`` whose receive stamp is not believable gets NaN."""
    # a system without its own boot clock (a GCS) is mapped onto the vehicle's when there is one
    fallback = next(iter(clocks.values())) if len(clocks) == 1 else None
    if not clocks and columns:
        issues.append(ParseIssue(ISSUE_TIME, None, 0, "no autopilot (compid 1) message carries time_boot_ms; "
                                 "time_s is NaN where a message has no time_boot_ms"))
    for name, cols in columns.items():
        if "time_boot_ms" in cols:
            cols["time_s"] = cols["time_boot_ms"].astype(np.float64) / 1e3
            continue
        sysid = cols["sysid"]
        time_s = np.full(sysid.size, np.nan)
        for s in np.unique(sysid).tolist():
            clock = clocks.get(int(s), fallback)
            if clock is not None:
                pick = (sysid == s) & stamp_ok[name]
                time_s[pick] = clock.boot_time(cols["timestamp"][pick])
        cols["time_s"] = time_s


def _believable_stamps(timestamp: np.ndarray, starts: np.ndarray, issues: list[ParseIssue]) -> np.ndarray:
    """Per entry (file order), whether its receive stamp can be believed: inside 2000-2100 and
    in line with the entries around it (:mod:`flightlog.formats.timecheck`)."""
    ok = (timestamp >= TLOG_MIN_US * 1e-6) & (timestamp <= TLOG_MAX_US * 1e-6)
    if not ok.any():
        return ok
    relative = np.where(ok, timestamp - timestamp[ok].min(), np.nan)
    check = check_times(relative)
    if check.outliers.any() or check.restarts.size or not ok.all():
        shown = np.where(ok, relative, np.nan)
        issues.extend(time_issues(shown, check, starts, "tlog entry"))
        if not ok.all():
            first = int(np.flatnonzero(~ok)[0])
            issues.append(ParseIssue(ISSUE_TIME, int(starts[first]), 0,
                                     f"{int((~ok).sum())} tlog entr(y/ies) from offset {int(starts[first])} carry a "
                                     f"receive time outside 2000-2100; messages without time_boot_ms get no time_s "
                                     f"from them"))
    return ok & ~check.outliers


def parse_tlog(data: bytes, *, messages: set[str] | None = None, name: str = "<buffer>") -> ParsedLog:
    """Parse the bytes of a MAVLink telemetry log.

    Parameters
    ----------
    data : bytes
        The whole file.
    messages : set of str, optional
        Message names to decode (plus ``flightlog.formats.ALWAYS_READ["tlog"]``); ``None``
        decodes every message.

    Returns
    -------
    ParsedLog
        ``messages[NAME]`` has the MAVLink fields in pymavlink's ``fieldnames`` order plus
        ``timestamp`` (s since the epoch, the receive stamp as pymavlink's ``_timestamp``),
        ``sysid``, ``compid`` and float64 ``time_s`` (s since boot: ``time_boot_ms / 1e3``,
        else the receive stamp minus the median stamp-to-boot offset of the autopilot's
        messages of that system, per boot when the vehicle rebooted). Damage never raises; it
        is listed in ``issues``.
    """
    layouts, crc_extra = _definitions()
    buf = np.frombuffer(data, dtype=np.uint8)
    issues: list[ParseIssue] = []
    starts, status, span_start, span_len, span_kind = frame(buf, crc_extra, TLOG_MIN_US, TLOG_MAX_US,
                                                            RESYNC_WINDOW_US)
    _span_issues(span_start, span_len, span_kind, issues)
    fields = entry_fields(buf, starts)
    timestamp = fields.stamp_us.astype(np.float64) * 1.0e-6
    stamp_ok = _believable_stamps(timestamp, starts, issues)

    unknown = status == _UNKNOWN_ID
    if unknown.any():
        ids, first, counts = np.unique(fields.msgid[unknown], return_index=True, return_counts=True)
        unknown_starts = starts[unknown]
        for mid, idx, cnt in zip(ids.tolist(), first.tolist(), counts.tolist()):
            issues.append(ParseIssue(ISSUE_BAD_PACKET, int(unknown_starts[idx]), 0,
                                     f"{cnt} packet(s) with unknown MAVLink message id {mid} skipped"))

    known = ~unknown
    clocks = _boot_clocks(_clock_samples(buf, layouts, fields, known, timestamp, stamp_ok), issues)
    wanted = None if messages is None else set(messages) | ALWAYS_READ["tlog"]
    order, present, counts = ids_present(fields.msgid, known, crc_extra.size)
    firsts = np.concatenate(([0], np.cumsum(counts)[:-1])).tolist()
    groups = [(layouts[mid], a, n) for mid, a, n in zip(present.tolist(), firsts, counts.tolist())
              if wanted is None or layouts[mid].name in wanted]
    payloads = group_payloads(buf, fields, order, [(layout.msgid, a, n, layout.wire_size) for layout, a, n in groups],
                              crc_extra.size)
    ok_of: dict[str, np.ndarray] = {}
    per_name: dict[str, dict[str, object]] = {}
    formats: dict[str, MessageFormat] = {}
    for (layout, a, n), raw in zip(groups, payloads):
        sel = order[a:a + n]
        rows = raw.view(layout.wire_dtype).ravel() if layout.wire_size else np.zeros(n, layout.wire_dtype)
        columns = _message_frame(layout, rows)
        columns["timestamp"] = timestamp[sel]
        columns["sysid"] = fields.sysid[sel]
        columns["compid"] = fields.compid[sel]
        per_name[layout.name] = columns
        ok_of[layout.name] = stamp_ok[sel]
        formats[layout.name] = MessageFormat(
            name=layout.name, type_id=layout.msgid, format="", columns=layout.fieldnames,
            length=0, units=layout.units, multipliers=(), instance_column=layout.instance_field,
        )
    _add_time(per_name, ok_of, clocks, issues)
    frames = Messages({name: Table.like_frame(cols, len(cols["timestamp"])) for name, cols in per_name.items()},
                      {name: (lambda c: lambda: frame_of(c, len(c["timestamp"])))(cols)
                       for name, cols in per_name.items()})
    if not starts.size and buf.size:
        issues.append(ParseIssue(ISSUE_NOTE, None, 0, "no MAVLink packet found"))
    return ParsedLog(messages=frames, formats=formats, issues=issues, format="tlog")


def _span_issues(start: np.ndarray, length: np.ndarray, kind: np.ndarray, issues: list[ParseIssue]) -> None:
    names = {_SPAN_CORRUPT: ISSUE_CORRUPT, _SPAN_BAD_PACKET: ISSUE_BAD_PACKET, _SPAN_TRUNCATED: ISSUE_TRUNCATED}
    text = {
        _SPAN_CORRUPT: "bytes that are no tlog entry skipped",
        _SPAN_BAD_PACKET: "packet with a bad CRC (and any bytes up to the next good entry) skipped",
        _SPAN_TRUNCATED: "last entry is cut short",
    }
    for k in range(min(start.size, MAX_SPAN_ISSUES)):
        code = int(kind[k])
        issues.append(ParseIssue(names[code], int(start[k]), int(length[k]),
                                 f"{int(length[k])} byte(s) at offset {int(start[k])}: {text[code]}"))
    if start.size > MAX_SPAN_ISSUES:
        rest = start.size - MAX_SPAN_ISSUES
        issues.append(ParseIssue(ISSUE_CORRUPT, int(start[MAX_SPAN_ISSUES]), int(length[MAX_SPAN_ISSUES:].sum()),
                                 f"{rest} more damaged span(s) skipped ({int(length[MAX_SPAN_ISSUES:].sum())} bytes)"))


def read_tlog(path, *, messages: set[str] | None = None) -> ParsedLog:
    """Read a ``.tlog`` file; see :func:`parse_tlog`."""
    return read_parsed(path, lambda data, name: parse_tlog(data, messages=messages, name=name), mapped=False)
