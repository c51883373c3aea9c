"""Logging gaps: stretches with no record for far longer than the log's own record interval.

ArduPilot stops logging while disarmed (``LOG_DISARMED = 0``), a telemetry link drops out, a
card stalls: the log then holds no record for seconds or minutes. Such a gap is reported as a
:class:`~flightlog.log.ParseIssue` of kind ``logging_gap`` and nothing downstream may bridge it
(no interpolation of signals, height tracks or replay inputs across it).

Rules (:class:`GapParameters`):

* the log's record interval is the 99th percentile of the steps between the distinct time
  stamps of all timed records (records whose format has its own ``TimeUS`` / ``TimeMS`` / GPS
  ``T`` column; in a tlog every packet of the vehicle's system, not the ground station's own);
* a gap is a step longer than ``max(min_gap_s, factor * interval)``; gaps separated by fewer
  than ``min_records`` records (a parameter written every 30 s while disarmed) are one gap, and
  a "gap" with fewer than ``min_records`` records after it is not one (a corrupted stamp far
  in the future is not a resumption of logging);
* records without a time column (EV, MODE and ERR before 3.3) inherit the time of the record
  before them in the file, so the ``EV ARMED`` that restarts logging at arming would take the
  time of the last record *before* the gap. :func:`resume_untimed` gives the untimed EV records
  from that ARMED on, and the MODE records that arming writes, the time logging resumed.

Stamps that jump far out and straight back (one corrupted ``TimeUS``) are isolated outliers:
:func:`isolated_stamps` finds them so nothing resamples a grid up to them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Mapping

import numpy as np

from flightlog.table import Messages, Table, tables_of
from flightlog.vehicle_rows import vehicle_table

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from flightlog.log import FlightLog, MessageFormat

#: EV id written when the vehicle arms (restarts logging with LOG_DISARMED = 0)
_EV_ARMED = 10
_OWN_TIME_COLUMNS = ("TimeUS", "TimeMS")


@dataclass(frozen=True)
class GapParameters:
    """Thresholds of gap detection.

    Attributes
    ----------
    min_gap_s : float
        No step shorter than this is a gap (1.0 s).
    factor : float
        A gap is longer than ``factor`` times the log's record interval (10).
    min_records : int
        Records needed between two gaps to keep them apart, and after a gap for it to be a
        resumption of logging (10).
    outlier_jump_s : float
        A stamp this far from both neighbours (which are close to each other) is an isolated
        outlier (600 s).
    """

    min_gap_s: float = 1.0
    factor: float = 10.0
    min_records: int = 10
    outlier_jump_s: float = 600.0


DEFAULT_GAP_PARAMETERS = GapParameters()


@dataclass(frozen=True)
class TimeGap:
    """No record between ``start_s`` (the last record before) and ``end_s`` (the first after).

    ``records_inside`` counts the sparse records inside a merged gap.
    """

    start_s: float
    end_s: float
    records_inside: int = 0

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def message(self, interval_s: float) -> str:
        inside = f", apart from {self.records_inside} sparse record(s)" if self.records_inside else ""
        return (f"no record for {self.duration_s:.1f} s ({self.start_s:.2f}-{self.end_s:.2f} s since boot{inside}), "
                f"far longer than the log's record interval ({interval_s:.3g} s): nothing is interpolated across it")


def has_own_time(fmt: "MessageFormat | None", name: str = "") -> bool:
    """True when records of this format carry their own time column."""
    if fmt is None:
        return True
    columns = set(fmt.columns)
    if any(c in columns for c in _OWN_TIME_COLUMNS):
        return True
    return name.startswith("GPS") and "T" in columns


def isolated_stamps(time_s: np.ndarray, jump_s: float = DEFAULT_GAP_PARAMETERS.outlier_jump_s) -> np.ndarray:
    """Mask of stamps (in file order) that jump more than ``jump_s`` away from both neighbours
    while the neighbours agree with each other (a single corrupted stamp), and non-finite ones."""
    t = np.asarray(time_s, dtype=np.float64)
    bad = ~np.isfinite(t)
    if t.size < 3:
        return bad
    with np.errstate(invalid="ignore"):
        before = np.abs(t[1:-1] - t[:-2]) > jump_s
        after = np.abs(t[2:] - t[1:-1]) > jump_s
        close = np.abs(t[2:] - t[:-2]) <= jump_s
    bad[1:-1] |= before & after & close
    with np.errstate(invalid="ignore"):
        bad[0] |= (abs(t[0] - t[1]) > jump_s) & (abs(t[2] - t[1]) <= jump_s)
        bad[-1] |= (abs(t[-1] - t[-2]) > jump_s) & (abs(t[-2] - t[-3]) <= jump_s)
    return bad


def _timed_stamps(tables: Mapping[str, Table], formats: Mapping[str, "MessageFormat"],
                  params: GapParameters, every_record_timed: bool) -> np.ndarray:
    parts = []
    for name, table in tables.items():
        if every_record_timed:  # telemetry: only the vehicle's packets (the GCS logs its own)
            table = vehicle_table(tables, name, component=None)
        if table is None or len(table) == 0 or "time_s" not in table:
            continue
        if not every_record_timed and not has_own_time(formats.get(name), name):
            continue
        t = table.numbers("time_s")
        parts.append(t[~isolated_stamps(t, params.outlier_jump_s)])
    if not parts:
        return np.empty(0)
    return np.sort(np.concatenate(parts))


def record_interval_s(stamps: np.ndarray) -> float:
    """99th percentile of the positive steps between sorted stamps (NaN with fewer than two)."""
    t = np.asarray(stamps, dtype=np.float64)
    if np.isfinite(t).all() and (t[1:] >= t[:-1]).all():
        # sorted and finite (what find_gaps passes): the steps between distinct stamps are the
        # positive steps, without np.unique sorting the stamps once more
        steps = np.diff(t)
        steps = steps[steps > 0]
    else:
        steps = np.diff(np.unique(t))
    return float(np.percentile(steps, 99)) if steps.size else float("nan")


def find_gaps(frames: Mapping, formats: Mapping[str, "MessageFormat"],
              params: GapParameters = DEFAULT_GAP_PARAMETERS, *,
              every_record_timed: bool = False) -> tuple[tuple[TimeGap, ...], float]:
    """The logging gaps of a log's messages (tables, frames or a
    :class:`~flightlog.table.Messages`) and the log's record interval (s).

    ``every_record_timed`` (tlog: every packet has a receive time) counts every frame's stamps;
    otherwise only records whose format has its own time column.
    """
    t = _timed_stamps(tables_of(frames), formats, params, every_record_timed)
    interval = record_interval_s(t)
    if not np.isfinite(interval):
        return (), interval
    limit = max(params.min_gap_s, params.factor * interval)
    steps = np.diff(t)
    big = np.flatnonzero(steps > limit)
    if big.size == 0:
        return (), interval
    merged: list[list[int]] = []  # [index of the record before, index of the record after, inside]
    for i in big.tolist():
        if merged and i - merged[-1][1] + 1 < params.min_records:
            merged[-1][2] += i - merged[-1][1] + 1
            merged[-1][1] = i + 1
        else:
            merged.append([i, i + 1, 0])
    gaps = []
    for before, after, inside in merged:
        if before + 1 < params.min_records or t.size - after < params.min_records:
            continue
        gaps.append(TimeGap(float(t[before]), float(t[after]), inside))
    return tuple(gaps), interval


def resume_untimed(frames: Mapping, formats: Mapping[str, "MessageFormat"],
                   gaps: tuple[TimeGap, ...]) -> tuple[Messages, dict[TimeGap, int]]:
    """Give the untimed records that restart logging after each gap the time it resumed.

    At a gap starting at ``T0``, the untimed EV records stamped ``T0`` from the first EV ARMED
    on (file order), and the untimed MODE records stamped ``T0`` of a gap where such an arming
    was found, move to the gap's end. Returns the messages (a :class:`~flightlog.table.Messages`;
    changed ones get new tables, and frames that are copies with the new ``time_s``) and the
    number of records moved per gap.
    """
    messages = Messages.of(frames)
    tables = messages.tables
    moved: dict[TimeGap, int] = {}
    if not gaps:
        return messages, moved
    changes: dict[str, tuple[Table, object]] = {}
    starts = np.array([g.start_s for g in gaps])
    ends = np.array([g.end_s for g in gaps])
    armed_at: set[int] = set()
    ev = tables.get("EV")
    if ev is not None and len(ev) and "Id" in ev and not has_own_time(formats.get("EV"), "EV"):
        t = ev.numbers("time_s").copy()
        ids = ev["Id"]
        for k, t0 in enumerate(starts):
            rows = np.flatnonzero(t == t0)
            armed = rows[ids[rows] == _EV_ARMED]
            if armed.size:
                take = rows[rows >= armed[0]]
                t[take] = ends[k]
                moved[gaps[k]] = moved.get(gaps[k], 0) + int(take.size)
                armed_at.add(k)
        if armed_at:
            changes["EV"] = _new_times(ev, t)
    mode = tables.get("MODE")
    if armed_at and mode is not None and len(mode) and not has_own_time(formats.get("MODE"), "MODE"):
        t = mode.numbers("time_s").copy()
        changed = False
        for k in armed_at:
            rows = np.flatnonzero(t == starts[k])
            if rows.size:
                t[rows] = ends[k]
                moved[gaps[k]] = moved.get(gaps[k], 0) + int(rows.size)
                changed = True
        if changed:
            changes["MODE"] = _new_times(mode, t)
    return (messages.replaced(changes) if changes else messages), moved


def _new_times(table: Table, time_s: np.ndarray):
    """(the table with ``time_s`` replaced, the same change to its frame)."""
    return table.with_column("time_s", time_s), lambda frame: frame.assign(time_s=time_s)


def logging_gaps(log: "FlightLog", params: GapParameters = DEFAULT_GAP_PARAMETERS) -> tuple[TimeGap, ...]:
    """The logging gaps of a read log (the same ones its ``logging_gap`` issues describe); with the
    default parameters computed once per log (every segmentation step asks)."""
    if params == DEFAULT_GAP_PARAMETERS:
        cached = log.__dict__.get("_logging_gaps")
        if cached is None:
            cached = find_gaps(log.tables, log.formats, params, every_record_timed=log.source.format == "tlog")[0]
            object.__setattr__(log, "_logging_gaps", cached)  # the log is immutable: a memo, as cached_property
        return cached
    return find_gaps(log.tables, log.formats, params, every_record_timed=log.source.format == "tlog")[0]


def split_at_gaps(time_s: np.ndarray, gaps: tuple[TimeGap, ...]) -> np.ndarray:
    """Mask of sorted samples that are the first after a gap (where a series must not be bridged)."""
    t = np.asarray(time_s, dtype=np.float64)
    first = np.zeros(t.shape, dtype=bool)
    for gap in gaps:
        i = int(np.searchsorted(t, gap.end_s, side="left"))
        if 0 < i < t.size and t[i - 1] <= gap.start_s:
            first[i] = True
    return first
