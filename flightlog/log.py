"""The FlightLog model: one finished, immutable result of reading a log.

Readers (``flightlog.formats.*``) produce a :class:`ParsedLog` (frames, formats, issues);
:func:`flightlog.assemble.assemble` adds ArduPilot meaning (params, modes, events, texts,
vehicle, firmware) and returns a :class:`FlightLog`.

Time base: every frame has a float64 ``time_s`` column, seconds since the vehicle booted
(DataFlash ``TimeUS / 1e6`` or ``TimeMS / 1e3``; tlog ``time_boot_ms / 1e3`` or the receive
time mapped onto boot time). Records without a time column inherit the time of the record
before them in the file, as pymavlink does.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Mapping

import numpy as np

from flightlog.ardupilot import Firmware, generation_unit  # noqa: F401  (Firmware: part of the model)
from flightlog.arming import armed_intervals
from flightlog.errors import MissingMessageError, UnitsWarning
from flightlog.fileio import file_sha256
from flightlog.formats.dfformat import builtin_scale
from flightlog.table import Messages, Table, tables_of

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

# Parse-issue kinds (ParseIssue.kind). Kept as plain strings so JSON stays readable.
ISSUE_CORRUPT = "corrupt_bytes"  # bytes that are no record, skipped while resynchronising
ISSUE_ZERO_BLOCK = "zero_block"  # a run of zero bytes (DataFlash-over-MAVLink gaps)
ISSUE_UNKNOWN_TYPE = "unknown_type"  # a record header whose type has no FMT
ISSUE_TRUNCATED = "truncated_tail"  # the last record is cut short
ISSUE_BAD_FORMAT = "bad_format"  # an FMT record that cannot be used
ISSUE_BAD_LINE = "bad_line"  # text log line that cannot be parsed
ISSUE_BAD_PACKET = "bad_packet"  # tlog packet with a bad CRC / unknown id
ISSUE_TIME = "time"  # time base problems (jumps backwards, stamps out of line, no time column)
ISSUE_LOGGING_GAP = "logging_gap"  # no record for far longer than the log's own record interval
ISSUE_SUSPECT = "suspect_record"  # a record read next to damage whose values may be damaged
ISSUE_BLANK_TAIL = "blank_tail"  # the file ends in a long run of 0x00 / 0xFF, left unread
ISSUE_NOTE = "note"  # anything else worth telling the user


#: kinds whose ``(offset, length)`` is a run of bytes not read as records (a ``note`` with a
#: length is one too: padding after the last record, text before the first FMT line). The other
#: kinds point at records (``bad_format``, ``suspect_record``) or at no bytes (``time``).
SKIPPED_KINDS = frozenset({ISSUE_CORRUPT, ISSUE_ZERO_BLOCK, ISSUE_UNKNOWN_TYPE, ISSUE_TRUNCATED, ISSUE_BLANK_TAIL,
                           ISSUE_NOTE})


def skipped_bytes(issues) -> int:
    """Bytes the reader skipped, from ``issues``: with the records' bytes, the file's size."""
    return sum(i.length for i in issues if i.kind in SKIPPED_KINDS and i.offset is not None)


@dataclass(frozen=True)
class ParseIssue:
    """Something the reader could not read as it should, and what it did about it.

    Attributes
    ----------
    kind : str
        One of the ``ISSUE_*`` constants of this module.
    offset : int or None
        Byte offset in the file where the damage starts (``None`` when not byte-located).
    length : int
        Number of bytes affected (0 when not applicable).
    message : str
        One human-readable sentence.
    """

    kind: str
    offset: int | None
    length: int
    message: str

    def to_dict(self) -> dict:
        return {"kind": self.kind, "offset": self.offset, "length": self.length, "message": self.message}


@dataclass(frozen=True)
class MessageFormat:
    """The format of one message type, from FMT (and FMTU/UNIT/MULT) or MAVLink definitions.

    Attributes
    ----------
    name : str
        Message name (``"ATT"``, ``"ATTITUDE"``).
    type_id : int
        DataFlash type number or MAVLink message id.
    format : str
        DataFlash format characters (one per column); ``""`` for MAVLink messages.
    columns : tuple of str
        Column labels in record order.
    length : int
        DataFlash record length in bytes including the 3-byte header (0 for MAVLink).
    units : tuple of str
        Per-column unit label from FMTU/UNIT (``""`` where unknown).
    multipliers : tuple of float or None
        Per-column FMTU multiplier applied to the *raw stored* value gives SI
        (``None`` where the log gives none).
    instance_column : str or None
        Column marked as instance (``#``) in FMTU.
    """

    name: str
    type_id: int
    format: str
    columns: tuple[str, ...]
    length: int = 0
    units: tuple[str, ...] = ()
    multipliers: tuple[float | None, ...] = ()
    instance_column: str | None = None


@dataclass(frozen=True)
class ParsedLog:
    """What a format reader returns: frames in file order plus formats and issues.

    ``preamble`` holds text lines before the first record that are no records (a text log's
    banner, e.g. ``ArduCopter V3.0.1``, written before its first FMT line). ``messages`` is a
    :class:`~flightlog.table.Messages` (frames built on first access; ``messages.tables`` the
    numpy columns) or a plain dict of DataFrames.
    """

    messages: Mapping[str, "pd.DataFrame"]
    formats: dict[str, MessageFormat]
    issues: list[ParseIssue]
    format: str  # "dataflash" | "text" | "tlog"
    preamble: tuple[str, ...] = ()

    def __repr__(self) -> str:
        rows = sum(len(t) for t in tables_of(self.messages).values())
        return (f"ParsedLog({self.format}: {len(self.messages)} message types, {rows:,} rows, "
                f"{len(self.issues)} issue(s))")


@dataclass(frozen=True)
class ModeChange:
    """A flight-mode record. ``time_s`` seconds since boot; ``reason`` the ModeReason number."""

    time_s: float
    number: int | None
    name: str
    reason: int | None = None
    reason_name: str | None = None


@dataclass(frozen=True)
class Event:
    """An EV record (or an event derived from ARM / HEARTBEAT): id and its ArduPilot name."""

    time_s: float
    id: int
    name: str


@dataclass(frozen=True)
class ArmingChange:
    """The vehicle armed (``armed=True``) or disarmed at ``time_s``; ``source`` names the record."""

    time_s: float
    armed: bool
    source: str
    method: int | None = None


@dataclass(frozen=True)
class ParamChange:
    """A parameter set during the log (``old`` is None for the first value)."""

    time_s: float
    name: str
    old: float | None
    new: float


@dataclass(frozen=True)
class TextMessage:
    """A MSG / STATUSTEXT text; ``severity`` is MAVLink's 0..7 where known."""

    time_s: float
    text: str
    severity: int | None = None


@dataclass(frozen=True)
class SourceInfo:
    """Where the log came from. ``sha256`` is computed on first access and cached."""

    path: str
    format: str
    size_bytes: int

    @cached_property
    def sha256(self) -> str:
        return file_sha256(self.path)

    def to_dict(self) -> dict:
        return {"path": self.path, "name": Path(self.path).name, "format": self.format,
                "size_bytes": self.size_bytes, "sha256": self.sha256}


@dataclass(frozen=True)
class FlightLog:
    """A read log: frames per message type plus ArduPilot meaning. Immutable.

    ``messages[NAME]`` is a DataFrame whose columns are the log's own column names (FMT labels
    or MAVLink fields), rows in file order, plus a float64 ``time_s`` (seconds since boot); it is
    built on first access. The same columns as numpy arrays, without pandas: :meth:`table`,
    :meth:`column` and :attr:`tables` (what the library's own analysis reads).
    """

    messages: Mapping[str, "pd.DataFrame"]
    formats: Mapping[str, MessageFormat]
    source: SourceInfo
    issues: tuple[ParseIssue, ...] = ()
    params: Mapping[str, float] = field(default_factory=dict)
    param_changes: tuple[ParamChange, ...] = ()
    modes: tuple[ModeChange, ...] = ()
    events: tuple[Event, ...] = ()
    arming: tuple[ArmingChange, ...] = ()
    texts: tuple[TextMessage, ...] = ()
    vehicle: str = "unknown"
    firmware: Firmware | None = None

    def __repr__(self) -> str:
        """A few lines, like pandas: file, firmware, time span, messages, model counts, issues."""
        rows = {name: len(table) for name, table in self.tables.items()}
        biggest = sorted((n for n in rows if rows[n]), key=lambda n: (-rows[n], n))
        shown = ", ".join(f"{n} {rows[n]:,}" for n in biggest[:6]) + (", ..." if len(biggest) > 6 else "")
        lo, hi = self.time_range_s
        span = "no timed record" if not np.isfinite(lo) else f"{lo:.1f} .. {hi:.1f} s since boot ({hi - lo:.1f} s)"
        kinds: dict[str, int] = {}
        for issue in self.issues:
            kinds[issue.kind] = kinds.get(issue.kind, 0) + 1
        issue_text = ", ".join(f"{k} {v}" for k, v in sorted(kinds.items(), key=lambda kv: (-kv[1], kv[0])))
        firmware = self.firmware.string if self.firmware is not None else "unknown firmware"
        lines = [
            f"FlightLog({Path(self.source.path).name!r}, {self.source.format}, {self.source.size_bytes:,} bytes)",
            f"  vehicle   {self.vehicle}, {firmware}",
            f"  time      {span}",
            f"  messages  {len(rows)} types, {sum(rows.values()):,} rows" + (f": {shown}" if shown else ""),
            f"  model     {len(self.params)} params, {len(self.modes)} modes, {len(self.events)} events, "
            f"{len(self.arming)} arming changes, {len(self.texts)} texts",
            f"  issues    {len(self.issues)}" + (f" ({issue_text})" if issue_text else ""),
        ]
        return "\n".join(lines)

    # ----------------------------------------------------------------- access
    def __contains__(self, name: str) -> bool:
        return name in self.messages

    @cached_property
    def tables(self) -> Mapping[str, Table]:
        """``name -> Table``: every message's columns as numpy arrays (no pandas needed)."""
        if not isinstance(self.messages, Messages):
            return Messages.of(self.messages).tables
        return self.messages.tables

    @cached_property
    def memo(self) -> dict:
        """Results of pure functions of this log, kept so that one command computes each once
        (the aligned setpoint/actual pairs that the crash detector and the evaluation both read:
        :func:`flightlog.evaluation.signals.extract_once`). Never mutate what it holds."""
        return {}

    def table(self, name: str) -> Table | None:
        """Message ``name``'s columns as numpy arrays (a :class:`~flightlog.table.Table`:
        ``table[column]``, ``len(table)``, ``table.columns``), or None when the log has none."""
        return self.tables.get(name)

    def column(self, name: str, column: str, dtype=None) -> np.ndarray:
        """Values of ``name.column`` as a numpy array (what ``messages[name][column].to_numpy()``
        gives; ``dtype`` converts).

        Raises
        ------
        flightlog.errors.MissingMessageError
            The log has no message ``name`` or it no column ``column``.
        """
        table = self.tables.get(name)
        if table is None:
            raise MissingMessageError(name, self.tables, f"{self.source.path}: {name}.{column}")
        if column not in table:
            raise MissingMessageError(f"{name}.{column}", [f"{name}.{c}" for c in table.columns],
                                      f"{self.source.path}")
        values = table[column]
        return values if dtype is None else np.asarray(values, dtype=dtype)

    def has(self, name: str, *columns: str) -> bool:
        """True when message ``name`` exists with rows and has every column given."""
        table = self.tables.get(name)
        return table is not None and table.has(*columns)

    def _format_of(self, name: str) -> MessageFormat | None:
        """The format of ``name``; :class:`~flightlog.errors.MissingMessageError` when the log
        has no such message at all."""
        fmt = self.formats.get(name)
        if fmt is None and name not in self.messages:
            raise MissingMessageError(name, set(self.formats) | set(self.messages), f"{self.source.path}: {name}")
        return fmt

    def units(self, name: str) -> dict[str, str]:
        """Unit label per column of message ``name``; empty when the log gives it none (no FMTU).

        Raises
        ------
        flightlog.errors.MissingMessageError
            The log has no message ``name``.
        """
        fmt = self._format_of(name)
        if fmt is None or not fmt.units:
            return {}
        return dict(zip(fmt.columns, fmt.units))

    def multipliers(self, name: str) -> dict[str, float | None]:
        """FMTU multiplier per column (applies to the raw stored value); empty without FMTU.

        Raises
        ------
        flightlog.errors.MissingMessageError
            The log has no message ``name``.
        """
        fmt = self._format_of(name)
        if fmt is None or not fmt.multipliers:
            return {}
        return dict(zip(fmt.columns, fmt.multipliers))

    def si(self, name: str, column: str) -> np.ndarray:
        """Values of ``name.column`` in SI units as float64.

        pymavlink-style values already carry the format character's own scale (``c`` ×0.01 …).
        The FMTU multiplier applies to the *raw* stored value, so for a scaled format character
        the SI value is ``value / builtin_scale * multiplier``; for others ``value * multiplier``.
        A log with FMTU that gives a column no multiplier returns it unchanged. A log without
        FMTU (Copter before 3.6) is scaled by ArduPilot's per-generation table
        (:data:`flightlog.ardupilot.GENERATION_UNITS`); where that table does not know the
        column for this firmware, the values are returned as logged with a
        :class:`~flightlog.errors.UnitsWarning`.
        """
        values = self.column(name, column, np.float64)
        fmt = self.formats.get(name)
        if fmt is None or not fmt.multipliers or column not in fmt.columns:
            return self._si_by_generation(name, column, values)
        idx = fmt.columns.index(column)
        mult = fmt.multipliers[idx] if idx < len(fmt.multipliers) else None
        if mult is None:
            return values
        scale = builtin_scale(fmt.format[idx]) if idx < len(fmt.format) else None
        if scale is not None:
            return values / scale * mult
        return values * mult

    def _si_by_generation(self, name: str, column: str, values: np.ndarray) -> np.ndarray:
        fw = self.firmware
        version = fw.major_minor if fw is not None else None
        row = generation_unit(version, name, column)
        if row is None:
            why = "firmware unknown" if version is None else f"not in the table for {version[0]}.{version[1]}"
            warnings.warn(f"{self.source.path}: unit of {name}.{column} unknown (no FMTU/MULT in the log, {why}): "
                          f"values returned as logged", UnitsWarning, stacklevel=3)
            return values
        return values * row.scale

    @cached_property
    def time_range_s(self) -> tuple[float, float]:
        """(first, last) ``time_s`` over all frames with rows; (nan, nan) for an empty log."""
        lo, hi = np.inf, -np.inf
        for table in self.tables.values():
            if len(table) and "time_s" in table:
                t = table["time_s"]
                t = t[np.isfinite(t)]
                if t.size:
                    lo = min(lo, float(t.min()))
                    hi = max(hi, float(t.max()))
        if lo > hi:
            return (float("nan"), float("nan"))
        return (lo, hi)

    @property
    def duration_s(self) -> float:
        lo, hi = self.time_range_s
        return hi - lo

    def armed_intervals(self) -> list[tuple[float, float]]:
        """Arm -> disarm intervals ``(start_s, end_s)`` in seconds since boot.

        The rule lives in :func:`flightlog.arming.armed_intervals` (which also gives the reason
        for each end): a flight still armed at the end of the log ends at the log's last record;
        a disarm with no arm before it (the log began while armed) starts at the first record.
        """
        return [(iv.start_s, iv.end_s) for iv in armed_intervals(self)]
