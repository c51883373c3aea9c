"""Vibration levels and accelerometer clipping (VIBE; MAVLink VIBRATION) over a time window.

ArduPilot logs, at about 10 Hz, a vibration level per accelerometer axis: the standard deviation
of the accelerometer signal about its low-passed value (m/s/s), and a running count of samples in
which the accelerometer reached its measurement limit ("clipping"). Two layouts:

* 4.x: ``VIBE: TimeUS, IMU, VibeX, VibeY, VibeZ, Clip`` — one row per accelerometer instance;
* 3.3 .. 4.0 (and MAVLink ``VIBRATION``): ``VibeX, VibeY, VibeZ, Clip0, Clip1, Clip2`` — levels of
  the primary accelerometer and one clip counter per accelerometer instance 0..2.

Per window (usually a flight's airborne time up to any crash) this gives, per accelerometer and
axis, the mean, a percentile (95th by default) and the maximum level, and per accelerometer the
increase of its clip counter (sum of its positive steps, so a counter reset loses nothing).

How to read them (ArduPilot, "Measuring Vibration"): levels below 30 m/s/s are normally fine,
above 30 may cause problems, above 60 nearly always do (position and altitude hold); clipping
should not increase in flight. The thresholds the verdict applies are in
:class:`flightlog.evaluation.verdict.VerdictThresholds`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from flightlog.evaluation.logseries import (clean_dict, first_column, frame_of, instance_numbers, logged_rate_hz,
                                            percentile_or_nan, rows_between, values)
from flightlog.log import FlightLog

AXES = ("x", "y", "z")


@dataclass(frozen=True)
class AxisLevel:
    """Vibration level statistics of one axis over the window (m/s/s)."""

    axis: str
    mean_mps2: float
    percentile_mps2: float
    max_mps2: float

    def to_dict(self) -> dict:
        return clean_dict({"axis": self.axis, "mean_mps2": self.mean_mps2, "percentile_mps2": self.percentile_mps2,
                           "max_mps2": self.max_mps2})


@dataclass(frozen=True)
class ImuVibration:
    """Levels of one accelerometer. ``imu`` is None for the primary accelerometer of the layouts
    before 4.x (which do not say which instance that is)."""

    imu: int | None
    n: int
    axes: tuple[AxisLevel, ...]

    @property
    def label(self) -> str:
        return "primary IMU" if self.imu is None else f"IMU {self.imu}"

    @property
    def worst(self) -> AxisLevel:
        """The axis with the highest percentile level."""
        return max(self.axes, key=lambda a: -np.inf if not np.isfinite(a.percentile_mps2) else a.percentile_mps2)

    def to_dict(self) -> dict:
        return {"imu": self.imu, "label": self.label, "n": self.n, "axes": [a.to_dict() for a in self.axes]}


@dataclass(frozen=True)
class ClipCount:
    """Clip counter of one accelerometer: value at the first and last sample of the window and
    its increase inside it (sum of positive steps)."""

    imu: int
    first: int
    last: int
    increase: int

    def to_dict(self) -> dict:
        return {"imu": self.imu, "first": self.first, "last": self.last, "increase": self.increase}


@dataclass(frozen=True, eq=False)
class VibeSeries:
    """Logged levels of one accelerometer (for figures): times (s), levels (m/s/s), and its
    cumulative clip count (None where the layout gives none for this series)."""

    label: str
    time_s: np.ndarray
    x_mps2: np.ndarray
    y_mps2: np.ndarray
    z_mps2: np.ndarray
    clip: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class Vibration:
    """Vibration over ``[start_s, end_s]``.

    ``available`` is False when the log has no vibration data in the window; ``note`` says why.
    ``percentile`` is the percentile used for :attr:`AxisLevel.percentile_mps2`.
    """

    start_s: float
    end_s: float
    source: str
    layout: str
    rate_hz: float
    percentile: float
    levels: tuple[ImuVibration, ...] = ()
    clipping: tuple[ClipCount, ...] = ()
    note: str = ""
    series: tuple[VibeSeries, ...] = field(default=(), repr=False)

    @property
    def available(self) -> bool:
        return bool(self.levels)

    @property
    def worst(self) -> tuple[ImuVibration, AxisLevel] | None:
        """The accelerometer and axis with the highest percentile level."""
        best = None
        for imu in self.levels:
            axis = imu.worst
            if np.isfinite(axis.percentile_mps2) and (best is None or axis.percentile_mps2 > best[1].percentile_mps2):
                best = (imu, axis)
        return best

    @property
    def clip_increase(self) -> int | None:
        """Total clip-count increase over every accelerometer (None without clip counters)."""
        return sum(c.increase for c in self.clipping) if self.clipping else None

    def to_dict(self) -> dict:
        worst = self.worst
        return clean_dict({
            "start_s": self.start_s, "end_s": self.end_s, "source": self.source, "layout": self.layout,
            "rate_hz": self.rate_hz, "percentile": self.percentile, "available": self.available, "note": self.note,
            "levels": [imu.to_dict() for imu in self.levels], "clipping": [c.to_dict() for c in self.clipping],
            "worst": None if worst is None else {"imu": worst[0].imu, "label": worst[0].label, "axis": worst[1].axis,
                                                 "percentile_mps2": worst[1].percentile_mps2},
            "clip_increase": self.clip_increase})

    def to_frame(self) -> pd.DataFrame:
        """Long format: one row per sample and series, columns ``time_s, series, x_mps2, y_mps2,
        z_mps2, clip``."""
        parts = []
        for s in self.series:
            parts.append(pd.DataFrame({"time_s": s.time_s, "series": s.label, "x_mps2": s.x_mps2, "y_mps2": s.y_mps2,
                                       "z_mps2": s.z_mps2,
                                       "clip": s.clip if s.clip is not None else np.full(s.time_s.size, np.nan)}))
        if not parts:
            return pd.DataFrame(columns=["time_s", "series", "x_mps2", "y_mps2", "z_mps2", "clip"])
        return pd.concat(parts, ignore_index=True)


def _levels(x: np.ndarray, y: np.ndarray, z: np.ndarray, imu: int | None, q: float) -> ImuVibration:
    axes = []
    for name, v in zip(AXES, (x, y, z)):
        f = v[np.isfinite(v)]
        axes.append(AxisLevel(name, float(np.mean(f)) if f.size else float("nan"), percentile_or_nan(f, q),
                              float(np.max(f)) if f.size else float("nan")))
    return ImuVibration(imu, int(np.isfinite(x).sum()), tuple(axes))


def clip_increase(counts: np.ndarray) -> tuple[int, int, int]:
    """(first, last, increase) of a cumulative counter; the increase is the sum of its positive
    steps (a counter that restarts at 0 adds nothing negative)."""
    c = np.asarray(counts, dtype=np.float64)
    c = c[np.isfinite(c)]
    if c.size == 0:
        return 0, 0, 0
    steps = np.diff(c)
    return int(c[0]), int(c[-1]), int(steps[steps > 0].sum())


_LAYOUTS = (
    # (message, x, y, z, instance column or None, clip columns)
    ("VIBE", "VibeX", "VibeY", "VibeZ", "IMU", ("Clip",)),
    ("VIBE", "VibeX", "VibeY", "VibeZ", None, ("Clip0", "Clip1", "Clip2")),
    ("VIBRATION", "vibration_x", "vibration_y", "vibration_z", None, ("clipping_0", "clipping_1", "clipping_2")),
)


def vibration(log: FlightLog, start_s: float, end_s: float, *, percentile: float = 95.0) -> Vibration:
    """Vibration levels and clipping of ``log`` over ``[start_s, end_s]`` (s since boot).

    Parameters
    ----------
    log : FlightLog
    start_s, end_s : float
        The window, usually :attr:`FlightWindow.measured` of a flight.
    percentile : float
        Percentile of the levels reported beside mean and maximum (95).

    Returns
    -------
    Vibration
        ``available`` False (with the reason in ``note``) when the log has no vibration data in
        the window.
    """
    for name, cx, cy, cz, inst_col, clip_cols in _LAYOUTS:
        frame = frame_of(log, name)
        if frame is None or not {cx, cy, cz} <= set(frame.columns):
            continue
        if inst_col is not None and inst_col not in frame.columns:
            continue
        if inst_col is None and name == "VIBE" and "IMU" in frame.columns:
            continue
        layout = "per-IMU rows (4.x)" if inst_col else "primary IMU levels, Clip0..2 counters"
        rows = rows_between(frame, start_s, end_s)
        rate = logged_rate_hz(frame["time_s"].to_numpy(dtype=np.float64))
        if rows is None:
            return Vibration(start_s, end_s, name, layout, rate, percentile,
                             note=f"no {name} record between {start_s:.1f} and {end_s:.1f} s")
        levels, clips, series = [], [], []
        if inst_col:
            inst = instance_numbers(rows, inst_col)
            for imu in np.unique(inst).tolist():
                part = rows.loc[inst == imu]
                x, y, z = values(part, cx), values(part, cy), values(part, cz)
                levels.append(_levels(x, y, z, int(imu), percentile))
                clip_col = first_column(part, *clip_cols)
                clip = values(part, clip_col) if clip_col else None
                if clip is not None:
                    clips.append(ClipCount(int(imu), *clip_increase(clip)))
                series.append(VibeSeries(f"IMU {int(imu)}", part["time_s"].to_numpy(dtype=np.float64), x, y, z, clip))
        else:
            x, y, z = values(rows, cx), values(rows, cy), values(rows, cz)
            levels.append(_levels(x, y, z, None, percentile))
            t = rows["time_s"].to_numpy(dtype=np.float64)
            series.append(VibeSeries("primary IMU", t, x, y, z))
            for k, col in enumerate(clip_cols):
                if col in rows.columns:
                    counts = values(rows, col)
                    clips.append(ClipCount(k, *clip_increase(counts)))
                    series.append(VibeSeries(f"clip IMU {k}", t, np.full(t.size, np.nan), np.full(t.size, np.nan),
                                             np.full(t.size, np.nan), counts))
        return Vibration(start_s, end_s, name, layout, rate, percentile, tuple(levels), tuple(clips), "",
                         tuple(series))
    return Vibration(start_s, end_s, "", "", float("nan"), percentile,
                     note="no vibration data: the log has no VIBE (ArduCopter 3.3+ with the IMU log bit) "
                          "or VIBRATION messages")
