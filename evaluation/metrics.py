"""Tracking metrics of one signal pair inside one time window (DESIGN.md section 4).

For the valid samples k with ``start_s <= t_k < end_s`` and ``e_k = desired_k - actual_k``
(angles wrapped to (-180, 180]):

* ``mean_abs_error``  = mean |e_k|                          (paper Tables I-III, column 1)
* ``std_error``       = std(e_k), ddof = 0                   (column 2); NaN from a single sample
  (its ddof-0 spread is 0 by construction, not a measured consistency); a window with fewer than
  :attr:`MetricParameters.min_samples` (5) valid samples gives no statistic at all
  (:func:`window_metrics`: one sample is the error at one instant, a few are a moment of the
  window, and their spread says nothing of its consistency)
* ``percent_of_mean_actual`` = mean |e_k| / D * 100   (column 3) with the denominator D the mean
  |actual| — by default (``percent_basis = "flight"``, the paper's Tables I-II) over the valid
  samples of the whole flight, one D for all its phases; with ``"phase"`` over the window's own
  samples. ``None`` when D <= :attr:`MetricParameters.min_mean_abs_actual` for the pair's unit,
  and ``None`` when D is smaller than the mean |error| (the percentage would exceed 100 %):
  the axis did not move beyond its own tracking error (a hover's roll, a rate around 0), so the
  ratio measures noise, not tracking; ``percent_withheld`` says which and why.
  Cells whose D depends on the reference frame (positions relative to the EKF origin or home,
  headings) say so in ``percent_frame_dependent``
* ``bias`` = mean e_k, ``rmse`` = sqrt(mean e_k^2), ``max_abs_error`` = max |e_k|,
  ``p95_abs_error`` = 95th percentile of |e_k| (linear interpolation, numpy's default)
* ``n`` = number of samples used; ``coverage`` = n * nominal sample interval / window length,
  clipped to [0, 1] (the fraction of the window with valid samples)

Every statistic of an empty window is NaN (``None`` in JSON) and ``n = 0``. A pair logged too
slowly to resolve its loop (:func:`flightlog.evaluation.signals.rate_shortfall`) gets no statistic
at all: ``n`` still counts its samples and ``withheld`` says why.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from flightlog.evaluation.signals import Interval, SignalPair, in_intervals, wrap_deg


@dataclass(frozen=True)
class MetricParameters:
    """Parameters of the metrics.

    Attributes
    ----------
    min_mean_abs_actual : dict
        Per unit: the percentage is undefined when mean |actual| is at most this
        (default 0.05 m, 0.05 m/s, 0.1 deg, 0.1 deg/s).
    percentile : float
        The high percentile of |e| reported as ``p95_abs_error`` (default 95).
    min_samples : int
        Fewest valid samples a window's statistics are given from (default 5); with fewer every
        statistic is withheld, with the reason.
    """

    min_mean_abs_actual: dict = field(default_factory=lambda: {"m": 0.05, "m/s": 0.05, "deg": 0.1,
                                                                "deg/s": 0.1})
    percentile: float = 95.0
    min_samples: int = 5

    def floor(self, unit: str) -> float:
        return float(self.min_mean_abs_actual.get(unit, 1e-9))


DEFAULT_METRIC_PARAMETERS = MetricParameters()


@dataclass(frozen=True)
class ErrorStats:
    """Statistics of a tracking error (units of the pair; percentages in %)."""

    n: int
    mean_abs_error: float
    std_error: float
    percent_of_mean_actual: float
    bias: float
    rmse: float
    max_abs_error: float
    p95_abs_error: float
    mean_abs_actual: float

    def to_dict(self) -> dict:
        return {"n": self.n, "mean_abs_error": self.mean_abs_error, "std_error": self.std_error,
                "percent_of_mean_actual": self.percent_of_mean_actual, "bias": self.bias, "rmse": self.rmse,
                "max_abs_error": self.max_abs_error, "p95_abs_error": self.p95_abs_error,
                "mean_abs_actual": self.mean_abs_actual}


_NAN = float("nan")


def error_stats(desired: np.ndarray, actual: np.ndarray, *, angle: bool = False, unit: str = "",
                params: MetricParameters = DEFAULT_METRIC_PARAMETERS) -> ErrorStats:
    """Statistics of ``desired - actual`` over all given samples.

    Parameters
    ----------
    desired, actual : array_like
        Same length, same unit.
    angle : bool
        Wrap the error to (-180, 180] degrees.
    unit : str
        Unit of the values (selects the floor below which the percentage is undefined).
    """
    d = np.asarray(desired, dtype=np.float64)
    a = np.asarray(actual, dtype=np.float64)
    if d.shape != a.shape:
        raise ValueError(f"desired and actual differ in shape: {d.shape} vs {a.shape}")
    e = d - a
    if angle:
        e = wrap_deg(e)
    n = int(e.size)
    if n == 0:
        return ErrorStats(0, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)
    abs_e = np.abs(e)
    mean_abs = float(abs_e.mean())
    mean_abs_actual = float(np.abs(a).mean())
    percent = mean_abs / mean_abs_actual * 100.0 if mean_abs_actual > params.floor(unit) else _NAN
    return ErrorStats(
        n=n,
        mean_abs_error=mean_abs,
        std_error=float(e.std(ddof=0)) if n >= 2 else _NAN,
        percent_of_mean_actual=percent,
        bias=float(e.mean()),
        rmse=float(np.sqrt(np.mean(e * e))),
        max_abs_error=float(abs_e.max()),
        p95_abs_error=float(np.percentile(abs_e, params.percentile)),
        mean_abs_actual=mean_abs_actual,
    )


@dataclass(frozen=True)
class AxisMetrics:
    """The metrics of one pair in one window, with the samples it used.

    Attributes
    ----------
    axis, quantity, unit, desired, actual : str
        From the pair (``desired``/``actual`` as ``MSG.Field``).
    scale : float
        Multiplies the logged actual (and, for same-message pairs, the desired) into ``unit``.
    desired_scale : float
    start_s, end_s : float
        The window ``[start_s, end_s)``.
    stats : ErrorStats
    coverage : float
        Fraction of the window with valid samples (0..1; NaN for an empty window).
    excluded : tuple of Interval
        Excluded intervals clipped to the window.
    gaps : tuple of Interval
        Stretches longer than 3 nominal intervals without any sample (clipped to the window).
    percent_basis : str
        ``"phase"`` (the percentage's denominator is this window's mean |actual|) or ``"flight"``
        (one denominator for the whole flight, the paper's convention).
    percent_denominator : float
        That denominator (the pair's unit).
    percent_frame_dependent : str
        Why the percentage depends on the reference frame ("" when it does not).
    withheld : str
        Why no statistic is given although the window has samples ("" when they are given).
    percent_withheld : str
        Why the percentage is not given although the error is ("" when it is, or when nothing is).
    """

    axis: str
    quantity: str
    unit: str
    desired: str
    actual: str
    scale: float
    desired_scale: float
    start_s: float
    end_s: float
    stats: ErrorStats
    coverage: float
    excluded: tuple[Interval, ...] = ()
    gaps: tuple[Interval, ...] = ()
    percent_basis: str = "phase"
    percent_denominator: float = float("nan")
    percent_frame_dependent: str = ""
    withheld: str = ""
    percent_withheld: str = ""

    @property
    def n(self) -> int:
        return self.stats.n

    def to_dict(self) -> dict:
        out = {"axis": self.axis, "quantity": self.quantity, "unit": self.unit, "desired": self.desired,
               "actual": self.actual, "scale": self.scale, "desired_scale": self.desired_scale,
               "n": self.stats.n, "coverage": self.coverage,
               "excluded": [iv.to_list() for iv in self.excluded],
               "excluded_reasons": [iv.reason for iv in self.excluded],
               "gaps": [iv.to_list() for iv in self.gaps]}
        out.update({k: v for k, v in self.stats.to_dict().items() if k != "n"})
        out.update({"percent_basis": self.percent_basis, "percent_denominator": self.percent_denominator,
                    "percent_frame_dependent": self.percent_frame_dependent or None,
                    "withheld": self.withheld or None, "percent_withheld": self.percent_withheld or None})
        return out


def _clip(intervals, start_s: float, end_s: float) -> tuple[Interval, ...]:
    out = []
    for iv in intervals:
        lo, hi = max(iv.start_s, start_s), min(iv.end_s, end_s)
        if hi > lo:
            out.append(Interval(lo, hi, iv.reason))
    return tuple(out)


def _gaps(time_s: np.ndarray, start_s: float, end_s: float, dt: float) -> tuple[Interval, ...]:
    """Stretches without samples longer than ``3 * dt`` inside the window (edges included)."""
    if not np.isfinite(dt) or dt <= 0:
        return ()
    t = np.concatenate(([start_s], time_s, [end_s]))
    step = np.diff(t)
    big = np.flatnonzero(step > 3 * dt)
    return tuple(Interval(float(t[i]), float(t[i + 1]), "no samples") for i in big)


#: in a ``percent_withheld`` reason: the denominator is near zero (not: the axis moved less than its error)
NEAR_ZERO_REASON = "no ratio to near zero"


def _percent_withheld(stats: ErrorStats, denom: float, unit: str, params: MetricParameters) -> str:
    """Why the percentage of ``stats`` over the denominator ``denom`` is not given ("" when it is)."""
    if not np.isfinite(stats.mean_abs_error):
        return ""
    if not np.isfinite(denom) or denom <= params.floor(unit):
        return f"mean |actual| {denom:.3g} {unit} is at most {params.floor(unit):g} {unit}: {NEAR_ZERO_REASON}"
    if denom < stats.mean_abs_error:
        return (f"mean |actual| {denom:.3g} {unit} is smaller than the mean |error| {stats.mean_abs_error:.3g} "
                f"{unit}: the axis did not move beyond its own tracking error, the ratio would measure noise")
    return ""


def _too_few(n: int, length_s: float, min_samples: int) -> str:
    where = f" in {length_s:.1f} s" if length_s > 0 else ""
    if n == 1:
        return f"one valid sample{where}: the error at one instant, not a statistic of the window"
    return (f"{n} valid samples{where}: too few for a statistic of the window (at least {min_samples}; a few "
            "samples are a moment of it, and their spread says nothing of its consistency)")


def window_metrics(pair: SignalPair, start_s: float, end_s: float,
                   params: MetricParameters = DEFAULT_METRIC_PARAMETERS, *,
                   denominator: float | None = None, withheld: str = "") -> AxisMetrics:
    """Metrics of ``pair`` over its valid samples with ``start_s <= time_s < end_s``.

    ``denominator`` (mean |actual| of the whole flight, :func:`mean_abs_actual`) makes the
    percentage use the paper's one-denominator-per-flight convention; without it the window's
    own mean |actual| is used. ``withheld`` (why the pair cannot support a tracking metric, e.g.
    :func:`flightlog.evaluation.signals.rate_shortfall`) gives every statistic as NaN, keeping
    ``n`` and the coverage.
    """
    inside = pair.window(start_s, end_s)
    use = inside & pair.valid
    spec = pair.spec
    stats = error_stats(pair.desired[use], pair.actual[use], angle=spec.angle, unit=spec.unit, params=params)
    basis, denom = "phase", stats.mean_abs_actual
    if denominator is not None:
        basis, denom = "flight", float(denominator)
        percent = (stats.mean_abs_error / denom * 100.0 if np.isfinite(denom) and denom > params.floor(spec.unit)
                   else _NAN)
        stats = replace(stats, percent_of_mean_actual=percent)
    why_percent = _percent_withheld(stats, denom, spec.unit, params)
    if why_percent:
        stats = replace(stats, percent_of_mean_actual=_NAN)
    length = end_s - start_s
    if not withheld and 0 < stats.n < params.min_samples:
        withheld = _too_few(stats.n, length, params.min_samples)
    if withheld:
        stats = ErrorStats(stats.n, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN, _NAN)
        why_percent = ""
    if length > 0 and np.isfinite(pair.nominal_dt_s):
        coverage = float(min(1.0, stats.n * pair.nominal_dt_s / length))
    elif length > 0:
        coverage = 1.0 if stats.n else 0.0
    else:
        coverage = _NAN
    return AxisMetrics(
        axis=spec.axis, quantity=spec.quantity, unit=spec.unit, desired=spec.desired, actual=spec.actual,
        scale=spec.actual_scale, desired_scale=spec.desired_scale, start_s=float(start_s), end_s=float(end_s),
        stats=stats, coverage=coverage, excluded=_clip(pair.excluded, start_s, end_s),
        gaps=_gaps(pair.time_s[inside], start_s, end_s, pair.nominal_dt_s),
        percent_basis=basis, percent_denominator=float(denom), percent_frame_dependent=spec.frame_dependent,
        withheld=withheld if stats.n else "", percent_withheld=why_percent,
    )


def mean_abs_actual(pair: SignalPair, windows) -> float:
    """Mean |actual| over the valid samples inside any of ``windows`` (objects with ``start_s`` /
    ``end_s``): the one-per-flight denominator of the paper's percentages (NaN without samples)."""
    use = pair.valid & in_intervals(pair.time_s, windows)
    return float(np.mean(np.abs(pair.actual[use]))) if use.any() else _NAN
