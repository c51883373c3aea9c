"""Statistics on groups of flights: distributions, medians with bootstrap confidence intervals,
Mann-Whitney U tests against a baseline group, and parameter differences. Pure functions.

The unit of observation is one flight: for each (phase, axis, quantity) a flight contributes one
value of the chosen statistic (by default ``mean_abs_error``, the paper's mean tracking error).
Two groups differ on a cell when the two-sided Mann-Whitney U p-value, Holm-adjusted over the
cells tested for that group against the baseline (one family per group: "does this group differ
from the baseline anywhere?"), is below ``alpha``. Cells where every flight of both groups has the
same value are not tested.

Example
-------
>>> import pandas as pd
>>> samples = pd.DataFrame({"group": ["a"] * 3 + ["b"] * 3, "log": list("123456"),
...     "flight": [0] * 6, "phase": ["flight"] * 6, "axis": ["roll"] * 6,
...     "quantity": ["angle"] * 6, "unit": ["deg"] * 6,
...     "mean_abs_error": [1.0, 1.1, 0.9, 2.0, 2.2, 2.1]})
>>> result = compare_groups(samples, baseline="a")
>>> [g.key for g in result.groups]
['a', 'b']
"""

from __future__ import annotations

import math
import warnings
import zlib
from dataclasses import asdict, dataclass
from typing import Mapping, Sequence

import numpy as np
import pandas as pd
from scipy import stats

#: phases and axes in reading order; others follow alphabetically
PHASE_ORDER = ("takeoff", "flight", "land")
AXIS_ORDER = ("x", "y", "horizontal", "z", "height", "roll", "pitch", "yaw")
REQUIRED_COLUMNS = ("group", "log", "flight", "phase", "axis", "quantity")
#: smallest group size for which a test is run
MIN_TEST_SIZE = 2


@dataclass(frozen=True)
class CellSummary:
    """The distribution of one statistic over the flights of one group, for one
    (phase, axis, quantity). Box-plot numbers use 1.5 IQR whiskers; ``ci_low``/``ci_high`` is the
    percentile-bootstrap confidence interval of the median (NaN with fewer than 2 flights)."""

    phase: str
    axis: str
    quantity: str
    unit: str
    statistic: str
    n: int
    median: float
    ci_low: float
    ci_high: float
    mean: float
    q1: float
    q3: float
    whisker_low: float
    whisker_high: float
    minimum: float
    maximum: float
    outliers: tuple[float, ...]
    values: tuple[float, ...]

    @property
    def cell(self) -> tuple[str, str, str]:
        return (self.phase, self.axis, self.quantity)


@dataclass(frozen=True)
class GroupSummary:
    """One group: its key, how many logs and flights it holds, and one summary per cell."""

    key: str
    n_logs: int
    n_flights: int
    cells: tuple[CellSummary, ...]


@dataclass(frozen=True)
class GroupTest:
    """Mann-Whitney U (two-sided) of one group against the baseline on one cell.

    ``effect`` is the probability that a flight of ``group`` has a larger value than one of the
    baseline (U / (n * n_baseline); 0.5 = no difference). ``p_adjusted`` is Holm-adjusted over
    the tests of this group against the baseline; ``significant`` compares it with ``alpha``. ``note`` says why
    a test was not run (p-values are then NaN).
    """

    phase: str
    axis: str
    quantity: str
    statistic: str
    group: str
    baseline: str
    n: int
    n_baseline: int
    median: float
    median_baseline: float
    median_difference: float
    u_statistic: float
    effect: float
    p_value: float
    p_adjusted: float
    significant: bool
    note: str = ""


@dataclass(frozen=True)
class ParamDifference:
    """A parameter whose values differ between groups: per group key, its distinct values
    (``None`` in the tuple when some logs of the group lack the parameter)."""

    name: str
    values: tuple[tuple[str, tuple[float | None, ...]], ...]


@dataclass(frozen=True)
class Comparison:
    """Everything :func:`compare_groups` found; ``to_dict()`` gives plain JSON types."""

    statistic: str
    baseline: str
    alpha: float
    confidence: float
    n_resamples: int
    seed: int
    correction: str
    groups: tuple[GroupSummary, ...]
    tests: tuple[GroupTest, ...]
    param_differences: tuple[ParamDifference, ...] = ()

    @property
    def differences(self) -> tuple[GroupTest, ...]:
        """The tests that found a significant difference."""
        return tuple(t for t in self.tests if t.significant)

    @property
    def cells(self) -> tuple[tuple[str, str, str], ...]:
        """Every (phase, axis, quantity) present in any group, in reading order."""
        seen = {c.cell for g in self.groups for c in g.cells}
        return tuple(sorted(seen, key=cell_order))

    def group(self, key: str) -> GroupSummary:
        for group in self.groups:
            if group.key == key:
                return group
        raise KeyError(f"no group {key!r}; groups are {', '.join(g.key for g in self.groups)}")

    def to_dict(self) -> dict:
        return asdict(self)

    def tests_frame(self) -> pd.DataFrame:
        """One row per test."""
        return pd.DataFrame([asdict(t) for t in self.tests])


def _rank(value: str, order: Sequence[str]) -> tuple[int, str]:
    return (order.index(value), "") if value in order else (len(order), value)


def cell_order(cell: tuple[str, str, str]) -> tuple:
    phase, axis, quantity = cell
    return (_rank(phase, PHASE_ORDER), _rank(axis, AXIS_ORDER), quantity)


def _cell_rng(seed: int, *keys: str) -> np.random.Generator:
    """A generator that depends only on the seed and the names (not on iteration order)."""
    return np.random.default_rng([seed, *(zlib.crc32(k.encode()) for k in keys)])


def median_ci(values: np.ndarray, *, confidence: float, n_resamples: int,
              rng: np.random.Generator) -> tuple[float, float]:
    """Percentile-bootstrap confidence interval of the median (NaN for fewer than 2 values)."""
    if values.size < 2:
        return (math.nan, math.nan)
    if np.all(values == values[0]):
        return (float(values[0]), float(values[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", category=stats.DegenerateDataWarning)
        result = stats.bootstrap((values,), np.median, n_resamples=n_resamples, confidence_level=confidence,
                                 method="percentile", vectorized=True, rng=rng)
    return (float(result.confidence_interval.low), float(result.confidence_interval.high))


def summarize_cell(values: np.ndarray, *, cell: tuple[str, str, str], unit: str, statistic: str,
                   confidence: float, n_resamples: int, rng: np.random.Generator) -> CellSummary:
    """Box-plot numbers, mean, and the median's bootstrap CI of one group's values on one cell."""
    v = np.sort(values[np.isfinite(values)])
    if v.size == 0:
        nan = math.nan
        return CellSummary(*cell, unit, statistic, 0, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, (), ())
    q1, med, q3 = (float(x) for x in np.percentile(v, [25, 50, 75]))
    iqr = q3 - q1
    inside = v[(v >= q1 - 1.5 * iqr) & (v <= q3 + 1.5 * iqr)]
    lo, hi = median_ci(v, confidence=confidence, n_resamples=n_resamples, rng=rng)
    outliers = tuple(float(x) for x in v if x < inside[0] or x > inside[-1])
    return CellSummary(
        phase=cell[0], axis=cell[1], quantity=cell[2], unit=unit, statistic=statistic, n=int(v.size),
        median=med, ci_low=lo, ci_high=hi, mean=float(v.mean()), q1=q1, q3=q3,
        whisker_low=float(inside[0]), whisker_high=float(inside[-1]), minimum=float(v[0]),
        maximum=float(v[-1]), outliers=outliers, values=tuple(float(x) for x in v),
    )


def mann_whitney(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(U of x, effect U/(nx*ny), two-sided p) or NaNs when a group is too small."""
    if x.size < MIN_TEST_SIZE or y.size < MIN_TEST_SIZE:
        return (math.nan, math.nan, math.nan)
    if np.all(x == x[0]) and np.all(y == y[0]) and x[0] == y[0]:
        return (x.size * y.size / 2.0, 0.5, math.nan)  # no variation at all: nothing to test
    result = stats.mannwhitneyu(x, y, alternative="two-sided", method="auto")
    u = float(result.statistic)
    return (u, u / (x.size * y.size), float(result.pvalue))


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm step-down adjusted p-values (NaN stays NaN and is not counted as a test)."""
    p = np.asarray(p_values, dtype=float)
    out = np.full(p.shape, np.nan)
    valid = np.flatnonzero(np.isfinite(p))
    m = valid.size
    running = 0.0
    for rank, idx in enumerate(valid[np.argsort(p[valid], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[idx]))
        out[idx] = running
    return out.tolist()


def compare_groups(
    samples: pd.DataFrame,
    *,
    statistic: str = "mean_abs_error",
    baseline: str | None = None,
    group_order: Sequence[str] | None = None,
    confidence: float = 0.95,
    n_resamples: int = 2000,
    seed: int = 0,
    alpha: float = 0.05,
    correction: str = "holm",
    group_params: Mapping[str, Sequence[Mapping[str, float]]] | None = None,
) -> Comparison:
    """Compare groups of flights cell by cell.

    Parameters
    ----------
    samples : DataFrame
        One row per (flight, phase, axis, quantity): columns ``group``, ``log``, ``flight``,
        ``phase``, ``axis``, ``quantity``, optionally ``unit``, and the ``statistic`` column.
    statistic : str
        The column compared (e.g. ``mean_abs_error``, ``rmse``, ``percent_of_mean_actual``).
    baseline : str, optional
        Key of the group every other group is tested against (default: the first group).
    group_order : sequence of str, optional
        Order of the groups in the result (default: sorted keys).
    confidence, n_resamples, seed
        Bootstrap of the median: confidence level, resamples and the seed (each cell gets its own
        stream derived from the seed and the names, so results do not depend on order).
    alpha : float
        Significance level applied to the adjusted p-values.
    correction : {"holm", "none"}
        Multiple-test adjustment over the cells of each group-vs-baseline comparison.
    group_params : mapping, optional
        group key -> parameter sets of its logs, for :func:`param_differences`.

    Raises
    ------
    ValueError
        A required column is missing, there are no samples, or ``baseline`` names no group.
    """
    missing = [c for c in (*REQUIRED_COLUMNS, statistic) if c not in samples.columns]
    if missing:
        raise ValueError(f"samples lack column(s) {', '.join(missing)}; they have {', '.join(samples.columns)}")
    if correction not in ("holm", "none"):
        raise ValueError(f"correction must be 'holm' or 'none', not {correction!r}")
    data = samples.copy()
    data["group"] = data["group"].astype(str)
    data[statistic] = pd.to_numeric(data[statistic], errors="coerce")
    if "unit" not in data.columns:
        data["unit"] = ""
    keys = list(group_order) if group_order is not None else sorted(data["group"].unique())
    keys = [k for k in keys if k in set(data["group"])]
    if not keys:
        raise ValueError("no samples to compare")
    base = keys[0] if baseline is None else str(baseline)
    if base not in keys:
        raise ValueError(f"baseline {base!r} is not a group; groups are {', '.join(keys)}")

    values: dict[tuple[str, tuple[str, str, str]], np.ndarray] = {}
    units: dict[tuple[str, str, str], str] = {}
    groups: list[GroupSummary] = []
    for key in keys:
        rows = data[data["group"] == key]
        cells = []
        for cell, part in rows.groupby(["phase", "axis", "quantity"], sort=False):
            cell = tuple(str(c) for c in cell)
            v = part[statistic].to_numpy(dtype=float)
            v = v[np.isfinite(v)]
            unit = str(part["unit"].dropna().iloc[0]) if part["unit"].notna().any() else ""
            units.setdefault(cell, unit)
            values[(key, cell)] = v
            cells.append(summarize_cell(v, cell=cell, unit=unit, statistic=statistic, confidence=confidence,
                                        n_resamples=n_resamples, rng=_cell_rng(seed, key, *cell)))
        cells.sort(key=lambda c: cell_order(c.cell))
        n_flights = rows[["log", "flight"]].drop_duplicates().shape[0]
        groups.append(GroupSummary(key, int(rows["log"].nunique()), int(n_flights), tuple(cells)))

    raw: list[dict] = []
    all_cells = sorted({cell for (_, cell) in values}, key=cell_order)
    for key in keys:
        if key == base:
            continue
        for cell in all_cells:
            x = values.get((key, cell), np.empty(0))
            y = values.get((base, cell), np.empty(0))
            u, effect, p = mann_whitney(x, y)
            if math.isfinite(p):
                note = ""
            elif x.size < MIN_TEST_SIZE or y.size < MIN_TEST_SIZE:
                note = f"needs at least {MIN_TEST_SIZE} flights in each group"
            else:
                note = "every flight of both groups has the same value"
            mx = float(np.median(x)) if x.size else math.nan
            my = float(np.median(y)) if y.size else math.nan
            raw.append(dict(phase=cell[0], axis=cell[1], quantity=cell[2], statistic=statistic, group=key,
                            baseline=base, n=int(x.size), n_baseline=int(y.size), median=mx,
                            median_baseline=my, median_difference=mx - my, u_statistic=u, effect=effect,
                            p_value=p, note=note))
    adjusted = [r["p_value"] for r in raw]
    if correction == "holm":  # one family per group: "does this group differ from the baseline?"
        for key in keys:
            members = [i for i, r in enumerate(raw) if r["group"] == key]
            for i, a in zip(members, holm([raw[i]["p_value"] for i in members])):
                adjusted[i] = a
    tests = tuple(
        GroupTest(**r, p_adjusted=float(a), significant=bool(math.isfinite(a) and a < alpha))
        for r, a in zip(raw, adjusted)
    )
    diffs = param_differences(group_params, keys) if group_params else ()
    return Comparison(statistic, base, alpha, confidence, n_resamples, seed, correction, tuple(groups), tests, diffs)


def param_differences(group_params: Mapping[str, Sequence[Mapping[str, float]]],
                      order: Sequence[str] | None = None) -> tuple[ParamDifference, ...]:
    """Parameters whose value sets differ between groups, sorted by name.

    ``group_params`` maps a group key to the parameter sets of its logs. A parameter that some
    logs of a group lack contributes ``None`` to that group's values.
    """
    keys = list(order) if order is not None else sorted(group_params)
    keys = [k for k in keys if k in group_params]
    names = sorted({name for key in keys for params in group_params[key] for name in params})
    out = []
    for name in names:
        per_group = []
        for key in keys:
            found = {params.get(name) for params in group_params[key]}
            numbers = sorted(float(v) for v in found if v is not None)
            per_group.append((key, (*numbers, None) if None in found else tuple(numbers)))
        if len({vals for _, vals in per_group}) > 1:
            out.append(ParamDifference(name, tuple(per_group)))
    return tuple(out)
