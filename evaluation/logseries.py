"""Time series out of a log for the report analyses (vibration, spectra, motors, power, step
response): a message's rows inside a time window, its logged rate, its sensor instances, and the
windows of a flight the analyses measure over.

Windows of a flight (:class:`FlightWindow`, seconds since boot):

* ``armed``: arm to disarm (the flight's ``start_s`` .. ``end_s``);
* ``airborne``: liftoff to touchdown where both are known, else the armed interval;
* ``measured``: the airborne window cut at the start of the crash window (the crash itself is
  judged by the verdict's first check; its impact spikes would swamp every level).

Everything here is pure: frames in, arrays and frames out.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Iterable

import numpy as np
import pandas as pd

from flightlog.log import FlightLog
from flightlog.timegaps import isolated_stamps
from flightlog.vehicle_rows import vehicle_rows


@dataclass(frozen=True)
class FlightWindow:
    """The windows of one flight that analyses measure over (s since boot).

    Attributes
    ----------
    index : int
        The flight's 1-based index (0 for a whole log without flights).
    armed_start_s, armed_end_s : float
        Arm to disarm (or the log's span).
    airborne_start_s, airborne_end_s : float
        Liftoff to touchdown where known, else the armed interval.
    crash_start_s : float or None
        Start of the crash window (loss of control) where the flight crashed.
    """

    index: int
    armed_start_s: float
    armed_end_s: float
    airborne_start_s: float
    airborne_end_s: float
    crash_start_s: float | None = None

    @property
    def measured(self) -> tuple[float, float]:
        """The airborne window up to the crash window's start."""
        end = self.airborne_end_s if self.crash_start_s is None else min(self.airborne_end_s, self.crash_start_s)
        return self.airborne_start_s, max(self.airborne_start_s, end)

    @property
    def armed(self) -> tuple[float, float]:
        return self.armed_start_s, self.armed_end_s

    @property
    def airborne_s(self) -> float:
        lo, hi = self.measured
        return hi - lo

    def to_dict(self) -> dict:
        lo, hi = self.measured
        return {"flight": self.index, "armed_start_s": self.armed_start_s, "armed_end_s": self.armed_end_s,
                "airborne_start_s": self.airborne_start_s, "airborne_end_s": self.airborne_end_s,
                "crash_start_s": self.crash_start_s, "measured_start_s": lo, "measured_end_s": hi}


def flight_window(flight) -> FlightWindow:
    """The :class:`FlightWindow` of a :class:`~flightlog.evaluation.phases.Flight`."""
    lo = flight.liftoff_s if math.isfinite(flight.liftoff_s) else flight.start_s
    hi = flight.touchdown_s if math.isfinite(flight.touchdown_s) else flight.end_s
    if hi < lo:
        lo, hi = flight.start_s, flight.end_s
    crash = flight.crash_window.start_s if getattr(flight, "crash_window", None) is not None else None
    return FlightWindow(flight.index, float(flight.start_s), float(flight.end_s), float(lo), float(hi),
                        None if crash is None else float(crash))


def log_window(log: FlightLog) -> FlightWindow:
    """The whole log as one window (index 0), for logs without flights."""
    lo, hi = log.time_range_s
    return FlightWindow(0, lo, hi, lo, hi)


def frame_of(log: FlightLog, name: str) -> pd.DataFrame | None:
    """The vehicle's rows of message ``name`` (tlogs: the autopilot's own), or None."""
    frame = vehicle_rows(log, name)
    return frame if frame is not None and len(frame) else None


def sorted_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Rows with a finite, non-outlying ``time_s``, in time order (stable)."""
    t = frame["time_s"].to_numpy(dtype=np.float64)
    ok = np.isfinite(t)
    if ok.any():
        ok[ok] &= ~isolated_stamps(t[ok])
    rows = frame.loc[ok]
    t = t[ok]
    if t.size > 1 and np.any(np.diff(t) < 0):
        rows = rows.iloc[np.argsort(t, kind="stable")]
    return rows


def rows_between(frame: pd.DataFrame | None, start_s: float, end_s: float) -> pd.DataFrame | None:
    """Rows of ``frame`` with ``start_s <= time_s <= end_s``, time-ordered; None when none."""
    if frame is None or len(frame) == 0:
        return None
    rows = sorted_rows(frame)
    t = rows["time_s"].to_numpy(dtype=np.float64)
    inside = (t >= start_s) & (t <= end_s)
    return rows.loc[inside] if inside.any() else None


def logged_rate_hz(time_s: np.ndarray) -> float:
    """The rate a series was logged at: 1 / median positive step (Hz); NaN with fewer than two
    distinct times. The median ignores the pauses of a log that stops while disarmed."""
    t = np.asarray(time_s, dtype=np.float64)
    steps = np.diff(t[np.isfinite(t)])
    steps = steps[steps > 0]
    return float(1.0 / np.median(steps)) if steps.size else float("nan")


def stretches(time_s: np.ndarray, max_step_s: float) -> list[tuple[int, int]]:
    """``(first, stop)`` index ranges of sorted samples with no step longer than ``max_step_s``."""
    t = np.asarray(time_s, dtype=np.float64)
    if t.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(t) > max_step_s) + 1
    edges = np.concatenate(([0], breaks, [t.size]))
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:]) if b > a]


def first_column(frame: pd.DataFrame, *names: str) -> str | None:
    """The first of ``names`` that ``frame`` has."""
    return next((n for n in names if n in frame.columns), None)


_NUMBERED = re.compile(r"^(?P<base>[A-Z]+?)(?P<n>[2-9])$")


def instance_numbers(frame: pd.DataFrame, column: str) -> np.ndarray:
    """The sensor instance of each row (float; rows without one -- a log that joins the
    per-instance layout with the single-instance one, NaN there -- are instance 0)."""
    inst = pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float)
    return np.where(np.isfinite(inst), inst, 0.0)


def instance_frames(log: FlightLog, name: str, instance_column: str | None) -> dict[int, pd.DataFrame]:
    """Sensor instance -> rows, for a message logged per instance.

    4.1+ logs put every instance in one message with an instance column (``IMU.I``, ``VIBE.IMU``,
    ``BAT.Inst``); older logs use numbered names (``IMU``, ``IMU2``, ``IMU3``; ``BAT``, ``BAT2``).
    Both layouts give ``{0: ..., 1: ...}`` (numbered name ``NAME2`` is instance 1). Rows whose
    instance is missing (a log that joins both layouts: the column is NaN where the message was
    written without it) are the single-instance layout's rows: instance 0.
    """
    out: dict[int, pd.DataFrame] = {}
    frame = frame_of(log, name)
    if frame is not None:
        if instance_column and instance_column in frame.columns:
            inst = instance_numbers(frame, instance_column)
            for value in np.unique(inst):
                out[int(value)] = frame.loc[inst == value]
        else:
            out[0] = frame
    for k in range(2, 10):
        other = frame_of(log, f"{name}{k}")
        if other is not None and (k - 1) not in out:
            out[k - 1] = other
    return out


def values(frame: pd.DataFrame, column: str) -> np.ndarray:
    """``frame[column]`` as float64."""
    return frame[column].to_numpy(dtype=np.float64)


def mean_or_nan(x: np.ndarray) -> float:
    """Mean of the finite values of ``x`` (NaN, without numpy's empty-slice warning, when none)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else float("nan")


def percentile_or_nan(x: np.ndarray, q: float) -> float:
    """``q``-th percentile of the finite values of ``x`` (NaN when none)."""
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if x.size else float("nan")


def finite_or_none(value: float | None) -> float | None:
    """``value`` as a float, or None when it is None or not finite (for ``to_dict``)."""
    if value is None:
        return None
    v = float(value)
    return v if math.isfinite(v) else None


def clean_dict(d: dict) -> dict:
    """A copy of ``d`` with every non-finite float replaced by None, recursively (lists too)."""
    def fix(v):
        if isinstance(v, dict):
            return {k: fix(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [fix(x) for x in v]
        if isinstance(v, (float, np.floating)):
            return finite_or_none(v)
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v
    return fix(d)


def union_length_s(intervals: Iterable[tuple[float, float]]) -> float:
    """Total length (s) of possibly overlapping ``(start, end)`` intervals."""
    total, reach = 0.0, -np.inf
    for a, b in sorted(intervals):
        a = max(a, reach)
        if b > a:
            total += b - a
        reach = max(reach, b)
    return float(total)

