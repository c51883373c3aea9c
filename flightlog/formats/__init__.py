"""One reader module per log format; :func:`detect_format` chooses by content, not by name.

Also the facts every reader shares: which messages a read always decodes (:data:`ALWAYS_READ`)
and which names are MAVLink's rather than DataFlash's (:func:`is_mavlink`).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Mapping

from flightlog.errors import UnknownFormatError
from flightlog.fileio import LogFile
from flightlog.formats.dfformat import HEAD1, HEAD2, NAME_CHARS

_DATAFLASH_ALWAYS = frozenset({"FMT", "FMTU", "UNIT", "MULT", "PARM", "MODE", "EV", "ARM", "MSG", "VER"})

#: per format, the message types a reader decodes whatever ``read(messages=...)`` asks for,
#: because the FlightLog model is built from them: formats and units (FMT, FMTU, UNIT, MULT),
#: params, modes, events, arming, texts, vehicle and firmware. ``log.messages`` still holds only
#: the names asked for. DataFlash ``.bin`` and text ``.log`` share one set. (Times never depend on
#: what is asked for: the readers take every record's own time stamp, decoded or not.)
ALWAYS_READ: Mapping[str, frozenset[str]] = {
    "dataflash": _DATAFLASH_ALWAYS,
    "text": _DATAFLASH_ALWAYS,
    "tlog": frozenset({"HEARTBEAT", "PARAM_VALUE", "STATUSTEXT"}),
}


def is_mavlink(message: str) -> bool:
    """True for names that only MAVLink (tlog) messages can have, such as ``ATTITUDE`` or
    ``NAV_CONTROLLER_OUTPUT``: longer than the 4 characters of a DataFlash name (FMT ``Name`` is
    ``char[4]``). Names of up to 4 characters are taken as DataFlash ones."""
    return len(message) > NAME_CHARS


SNIFF_BYTES = 65536
#: tlog timestamps (µs since the Unix epoch) must fall in this range to be believed
TLOG_MIN_US = 946_684_800 * 1_000_000  # 2000-01-01
TLOG_MAX_US = 4_102_444_800 * 1_000_000  # 2100-01-01


#: a text log names its formats in FMT lines: ``FMT, <type>, <length>, ...`` (or with bare commas)
_TEXT_FMT = re.compile(rb"FMT, ?\d+, ?\d+,")
#: how far into a text log the first FMT line must be (pymavlink looks at the first 8000 bytes)
TEXT_SNIFF_BYTES = 8192
#: where a tlog's first entry may start (damage before it is skipped by the reader)
TLOG_SNIFF_START_BYTES = 4096
#: entries a tlog's framing must chain for the file to count as a tlog (fewer: the file's end)
TLOG_CHAIN = 4


def _tlog_entry_length(head: bytes, pos: int) -> int:
    """Length of the tlog entry (8-byte stamp + MAVLink packet) at ``pos``; 0 if none starts there."""
    if pos + 10 > len(head):
        return 0
    marker, length = head[pos + 8], head[pos + 9]
    if marker == 0xFE:
        return 8 + 6 + length + 2
    if marker == 0xFD and pos + 10 < len(head) and not head[pos + 10] & 0xFE:
        return 8 + 10 + length + 2 + (13 if head[pos + 10] & 1 else 0)
    return 0


def _plausible_stamp(head: bytes, pos: int) -> bool:
    stamp = int.from_bytes(head[pos:pos + 8], "big") & 0x7FFF_FFFF_FFFF_FFFF
    return TLOG_MIN_US <= stamp <= TLOG_MAX_US


def _tlog_chain(head: bytes, start: int) -> bool:
    """Whether tlog entries chain from ``start``: :data:`TLOG_CHAIN` of them (or all up to the end
    of ``head``), at least half with a believable time stamp."""
    pos, entries, believable = start, 0, 0
    while entries < TLOG_CHAIN:
        length = _tlog_entry_length(head, pos)
        if not length or pos + length > len(head):
            break
        believable += _plausible_stamp(head, pos)
        entries += 1
        pos += length
    complete = entries >= TLOG_CHAIN or (entries > 0 and pos == len(head))
    return complete and believable * 2 >= entries


def _looks_like_tlog(head: bytes) -> bool:
    """A believable first entry, or tlog framing that chains from somewhere near the start
    (a zeroed first time stamp, a few damaged bytes before the first entry)."""
    if len(head) >= 9 and head[8] in (0xFE, 0xFD) and _plausible_stamp(head, 0):
        return True
    for start in range(min(TLOG_SNIFF_START_BYTES, len(head))):
        if head[start + 8:start + 9] in (b"\xfe", b"\xfd") and _tlog_chain(head, start):
            return True
    return False


def sniff_format(head: bytes) -> str | None:
    """Name the format of a file from its first bytes: "dataflash", "tlog", "text" or None.

    DataFlash: the file starts with a record header, or holds at least 8 of them. tlog: see
    :func:`_looks_like_tlog`. Text: an FMT line in the first :data:`TEXT_SNIFF_BYTES` (damaged
    bytes, NULs included, elsewhere in them do not matter).
    """
    if not head:
        return None
    header = bytes((HEAD1, HEAD2))
    if head.startswith(header):
        return "dataflash"
    if _looks_like_tlog(head):
        return "tlog"
    if head.count(header) >= 8:
        return "dataflash"
    if _TEXT_FMT.search(head[:TEXT_SNIFF_BYTES]):
        return "text"
    return None


def detect_format(path: str | Path) -> str:
    """Return the format of the file at ``path`` or raise an :class:`UnreadableLogError`
    (:class:`UnknownFormatError` when it is a readable file of no supported format)."""
    with LogFile(path) as f:
        head = f.head(SNIFF_BYTES)
        fmt = sniff_format(head)
        if fmt is None:
            raise UnknownFormatError(
                f.path, "is not an ArduPilot log (no DataFlash header, tlog packet or text FMT line found)")
    return fmt
