"""The height signal the segmentation works on: chosen, sanity-checked, resampled, smoothed.

:func:`height_track` takes the first usable source of :data:`HEIGHT_SOURCES` (CTUN inertial
altitude first), but not an estimate that departs from the barometer it was built from: when
CTUN.Alt and the baro altitude of the same records disagree by more than
:attr:`HeightParameters.max_estimate_disagreement_m` (an altitude-estimate fault: EKF check
errors, an inertial solution that lost the ground after an impact), the barometer is used and
the track says why.

Time stamps are sanity-checked before anything is resampled: isolated stamps that jump far
out and back (one corrupted ``TimeUS``) are dropped, and the uniform grid is built per stretch
of data, so neither a logging gap nor an absurd stamp can make a grid of billions of points;
nothing is interpolated across a gap (the track is NaN there). Heights are m up, climb rates
m/s up, times s since boot.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.log import FlightLog
from flightlog.timegaps import isolated_stamps, logging_gaps
from flightlog.vehicle_rows import vehicle_table

#: Height sources in order of preference: (message, field, scale to m up).
HEIGHT_SOURCES: tuple[tuple[str, str, float], ...] = (
    ("CTUN", "Alt", 1.0),
    ("CTUN", "BarAlt", 1.0),
    ("CTUN", "BAlt", 1.0),
    ("BARO", "Alt", 1.0),
    ("POS", "RelHomeAlt", 1.0),
    ("POS", "RelAlt", 1.0),
    ("GLOBAL_POSITION_INT", "relative_alt", 1e-3),
    ("LOCAL_POSITION_NED", "z", -1.0),
    ("VFR_HUD", "alt", 1.0),
    ("PSCD", "PD", -1.0),
    ("GPS", "RelAlt", 1.0),
    ("GPS", "Alt", 1.0),
)

#: The barometer altitude logged beside CTUN.Alt, by generation.
_BARO_COLUMNS = ("BarAlt", "BAlt")


@dataclass(frozen=True)
class HeightParameters:
    """Resampling and source choice (heights m, times s).

    Attributes
    ----------
    grid_dt_s : float
        Grid step (0.1 s).
    smooth_s : float
        Centred moving-average width before climb rates are taken (2.0 s).
    gap_s, gap_intervals : float
        A step between samples longer than ``max(gap_s, gap_intervals * median step)`` is a
        gap: NaN on the grid (2.0 s, 5).
    max_estimate_disagreement_m : float
        CTUN.Alt is not used when its 95th percentile distance from the baro altitude (after
        removing the median offset) exceeds this (3.0 m).
    min_samples : int
        Fewer samples make no track (10).
    """

    grid_dt_s: float = 0.1
    smooth_s: float = 2.0
    gap_s: float = 2.0
    gap_intervals: float = 5.0
    max_estimate_disagreement_m: float = 3.0
    min_samples: int = 10


DEFAULT_HEIGHT_PARAMETERS = HeightParameters()


@dataclass(frozen=True, eq=False)
class HeightTrack:
    """Height (m, up) on a grid uniform within each stretch of data, smoothed, with its climb
    rate (m/s). NaN in gaps (one NaN sample separates stretches). ``note`` says why this
    source was chosen when it was not the first available."""

    time_s: np.ndarray
    height_m: np.ndarray
    climb_mps: np.ndarray
    source: str
    note: str = ""

    def at(self, start_s: float, end_s: float) -> np.ndarray:
        """Mask of grid samples with ``start_s <= time_s < end_s``."""
        return (self.time_s >= start_s) & (self.time_s < end_s)

    def value_at(self, time_s: float) -> float:
        """Height at the grid sample at or after ``time_s`` (NaN outside the track)."""
        return float(self.values_at(np.array([time_s]))[0])

    def values_at(self, times_s: np.ndarray) -> np.ndarray:
        """Heights at the grid samples at or after each time (NaN beyond the track's span)."""
        t = np.asarray(times_s, dtype=np.float64)
        if self.time_s.size == 0:
            return np.full(t.shape, np.nan)
        i = np.clip(np.searchsorted(self.time_s, t), 0, self.time_s.size - 1)
        inside = (t >= self.time_s[0] - 1.0) & (t <= self.time_s[-1] + 1.0)
        return np.where(inside, self.height_m[i], np.nan)


def nan_smooth(values: np.ndarray, width: int) -> np.ndarray:
    """Centred moving average over ``width`` samples ignoring NaN (NaN stays NaN).

    Works for any length (a series shorter than the window is averaged over what it has).
    """
    values = np.asarray(values, dtype=np.float64)
    if width <= 1 or values.size == 0:
        return values.copy()
    ok = np.isfinite(values)
    cs = np.concatenate(([0.0], np.cumsum(np.where(ok, values, 0.0))))
    cn = np.concatenate(([0], np.cumsum(ok.astype(np.int64))))
    idx = np.arange(values.size)
    lo = np.clip(idx - width // 2, 0, values.size)
    hi = np.clip(idx - width // 2 + width, 0, values.size)
    count = cn[hi] - cn[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        out = np.where(count > 0, (cs[hi] - cs[lo]) / np.maximum(count, 1), np.nan)
    out[~ok] = np.nan
    return out


def _samples(log: FlightLog, name: str, col: str, scale: float) -> tuple[np.ndarray, np.ndarray] | None:
    frame = vehicle_table(log, name)
    if frame is None or col not in frame.columns or "time_s" not in frame.columns or len(frame) == 0:
        return None
    t = frame.numbers("time_s")
    h = frame.numbers(col) * scale
    ok = ~isolated_stamps(t) & np.isfinite(h)
    t, h = t[ok], h[ok]
    order = np.argsort(t, kind="stable")
    return t[order], h[order]


#: the words of the height track's note (and ekf flag) when CTUN.Alt is not the vehicle's height
ESTIMATE_FAULT = "altitude-estimate fault"


def _estimate_departs(log: FlightLog, p: HeightParameters) -> tuple[str, float] | None:
    """(baro column, disagreement m) when CTUN.Alt departs from the baro altitude of the same rows."""
    ctun = log.table("CTUN")
    if ctun is None or "Alt" not in ctun.columns:
        return None
    for col in _BARO_COLUMNS:
        if col in ctun.columns:
            diff = ctun.numbers("Alt") - ctun.numbers(col)
            diff = diff[np.isfinite(diff)]
            if diff.size < p.min_samples:
                return None
            spread = float(np.percentile(np.abs(diff - np.median(diff)), 95))
            return (col, spread) if spread > p.max_estimate_disagreement_m else None
    return None


def _grid(t: np.ndarray, h: np.ndarray, breaks: np.ndarray, p: HeightParameters
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per stretch of samples: uniform grid, interpolated height, smoothed, climb; NaN separators."""
    dt = p.grid_dt_s
    width = max(1, int(round(p.smooth_s / dt)))
    times, heights, climbs = [], [], []
    for seg in np.split(np.arange(t.size), breaks):
        if seg.size < 2:
            continue
        ts, hs = t[seg], h[seg]
        grid = ts[0] + np.arange(int((ts[-1] - ts[0]) / dt) + 1) * dt
        hg = nan_smooth(np.interp(grid, ts, hs), width)
        climb = np.gradient(hg, dt) if hg.size > 1 else np.zeros_like(hg)
        if times:  # one NaN sample just before the stretch: no run crosses the gap
            times.append(np.array([grid[0] - dt / 2]))
            heights.append(np.array([np.nan]))
            climbs.append(np.array([np.nan]))
        times.append(grid)
        heights.append(hg)
        climbs.append(climb)
    if not times:
        return np.empty(0), np.empty(0), np.empty(0)
    return np.concatenate(times), np.concatenate(heights), np.concatenate(climbs)


def height_track(log: FlightLog, params: HeightParameters = DEFAULT_HEIGHT_PARAMETERS) -> HeightTrack | None:
    """The height track of ``log`` (see the module docstring); ``None`` without a usable source."""
    p = params
    skip: set[tuple[str, str]] = set()
    note = ""
    departs = _estimate_departs(log, p)
    if departs is not None:
        skip.add(("CTUN", "Alt"))
        note = (f"CTUN.Alt departs from the barometer CTUN.{departs[0]} by up to {departs[1]:.1f} m "
                f"({ESTIMATE_FAULT}): heights from the barometer")
    gaps = logging_gaps(log)
    for name, col, scale in HEIGHT_SOURCES:
        if (name, col) in skip:
            continue
        got = _samples(log, name, col, scale)
        if got is None:
            continue
        t, h = got
        if t.size < p.min_samples or np.ptp(h) <= 0:
            continue
        steps = np.diff(t)
        limit = max(p.gap_s, p.gap_intervals * float(np.median(steps[steps > 0]))) if (steps > 0).any() else p.gap_s
        cut = steps > limit
        for gap in gaps:  # a logging gap splits even when this source's own rate would bridge it
            cut |= (t[:-1] <= gap.start_s) & (t[1:] >= gap.end_s)
        breaks = np.flatnonzero(cut) + 1
        grid, hg, climb = _grid(t, h, breaks, p)
        if grid.size == 0:
            continue
        return HeightTrack(grid, hg, climb, f"{name}.{col}", note)
    return None
