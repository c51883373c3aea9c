"""Control effectiveness and rate damping identified by output error: the values whose self-replay
reproduces the recorded controller outputs best.

Least squares of the angular acceleration on the output is biased in closed loop (the
disturbance and the output are correlated through the feedback; with 10 Hz data a true
12 000 deg/s^2 per unit came out near 1 500). Output error uses the whole model instead: for a
candidate ``B`` the disturbance is reconstructed with that ``B`` and the ``as_flown`` controller
flies the recorded windows through it; only with the right ``B`` do the simulated outputs match
the recorded ones (a wrong ``B`` leaves ``(B_true - B) u_rec`` in the reconstructed disturbance,
which the simulated controller must cancel with outputs the recording does not have). The
recorded attitude is reproduced almost equally well for any stable ``B``, so it cannot serve.

Search: :data:`GRID_POINTS` log-spaced candidates from a quarter of the prior's low end to twice
its high end (the same fraction of each axis's range in one simulation) at each of
:data:`DAMPING_LEVELS_PER_S` (aerodynamic damping of the body rates, which the reconstruction
otherwise leaves as an exogenous disturbance that does not react to the simulated rates), then
a parabola in log ``B`` through the best point and its neighbours. Claimed (``identified``) only when the
output ratio rises by :data:`MIN_CONTRAST` on *both* sides of the minimum among the candidates
whose replay flew (:data:`DIVERGED_RATIO`); the range is where the output ratio stays within
:data:`RANGE_TOLERANCE` of the minimum. On known truth the curve is often flat (50 Hz logs: the
reconstruction makes every stable ``B`` replay the recorded motion, so the outputs match the
controller stepped on the recorded state) or keeps falling until the loop diverges (10 Hz):
neither identifies ``B``, and the prior stands. The fit is
in-sample: the self-replay fidelity is measured on the flight the effectiveness came from.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, Sequence

import numpy as np

from flightlog.replay.identify import AXES, Estimate, IdentifiedVehicle
from flightlog.replay.sysid import from_chirp

GRID_POINTS = 9
#: rate damping levels tried, per axis (roll, pitch, yaw), 1/s
DAMPING_LEVELS_PER_S = ((0.0, 0.0, 0.0), (0.75, 0.75, 3.0), (2.5, 2.5, 10.0))
#: a claimed minimum: the output ratio rises to at least this many times it on both sides
MIN_CONTRAST = 1.3
#: an output ratio above this is a replay that left the flight (the loop diverged): not a candidate's fit
DIVERGED_RATIO = 3.0
#: the range: output ratio within this factor of the minimum
RANGE_TOLERANCE = 1.1


def _parabola_min(x: np.ndarray, y: np.ndarray, i: int) -> float:
    """Vertex of the parabola through points i-1, i, i+1 (x in log space); x[i] when degenerate."""
    x0, x1, x2 = x[i - 1], x[i], x[i + 1]
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    denom = (x0 - x1) * (x0 - x2) * (x1 - x2)
    a = (x2 * (y1 - y0) + x1 * (y0 - y2) + x0 * (y2 - y1)) / denom if denom else 0.0
    b = (x2 * x2 * (y0 - y1) + x1 * x1 * (y2 - y0) + x0 * x0 * (y1 - y2)) / denom if denom else 0.0
    if a <= 0:
        return float(x1)
    return float(min(max(-b / (2 * a), x0), x2))


def _flown_run(y: np.ndarray, best: int) -> tuple[int, int]:
    """First and last index of the contiguous candidates around ``best`` whose replay flew
    (output ratio at most :data:`DIVERGED_RATIO`): the values the recording does not rule out."""
    flew = np.isfinite(y) & (y <= DIVERGED_RATIO)
    lo = best
    while lo > 0 and flew[lo - 1]:
        lo -= 1
    hi = best
    while hi < len(y) - 1 and flew[hi + 1]:
        hi += 1
    return lo, hi


def _rise_either_side(y: np.ndarray, best: int) -> tuple[float, float]:
    """The highest output ratio below and above the candidate ``best`` among the contiguous
    candidates around it whose replay flew (:func:`_flown_run`); 0 on a side with none. A minimum
    is claimed only where the ratio rises on both sides: a curve that keeps falling until the
    loop diverges (or stays flat) says nothing about ``B``."""
    lo, hi = _flown_run(y, best)
    return (float(np.max(y[lo:best])) if best > lo else 0.0,
            float(np.max(y[best + 1:hi + 1])) if hi > best else 0.0)


def refine_effectiveness(ident: IdentifiedVehicle,
                         output_ratios: Callable[[tuple[float, float, float], tuple[float, float, float]],
                                                 Sequence[float | None]]
                         ) -> tuple[IdentifiedVehicle, dict]:
    """Identify each axis's effectiveness and rate damping by output error.

    Parameters
    ----------
    ident : IdentifiedVehicle
        Its effectiveness estimates (priors) set the search ranges.
    output_ratios : callable
        ``(B, damping) -> output fidelity ratio per axis`` of an as_flown self-replay, ``B``
        and ``damping`` per axis (roll, pitch, yaw); None where not computable (a diverging
        replay gives a large ratio).

    Returns
    -------
    (IdentifiedVehicle, dict)
        The updated estimates and, per axis, the search: candidates and ratios.
    """
    lo = np.array([ident.effectiveness[a].low / 4.0 for a in AXES])
    hi = np.array([ident.effectiveness[a].high * 2.0 for a in AXES])
    fractions = np.linspace(0.0, 1.0, GRID_POINTS)
    grid = np.exp(np.log(lo)[None, :] + fractions[:, None] * (np.log(hi) - np.log(lo))[None, :])
    # an axis identified before (a SYSTEMID chirp, flightlog.replay.sysid) keeps its value: only its
    # rate-damping level is chosen here
    fixed = [from_chirp(ident.effectiveness[a]) for a in AXES]
    for i, axis in enumerate(AXES):
        if fixed[i]:
            grid[:, i] = ident.effectiveness[axis].value
    damping_levels = np.array(DAMPING_LEVELS_PER_S)
    ratios = np.full((len(damping_levels), GRID_POINTS, 3), np.inf)
    for j, level in enumerate(damping_levels):
        for k, b in enumerate(grid):
            values = output_ratios(tuple(float(v) for v in b), tuple(float(v) for v in level))
            for i, value in enumerate(values):
                if value is not None and math.isfinite(value):
                    ratios[j, k, i] = value
    search: dict = {}
    eff = dict(ident.effectiveness)
    damping = dict(ident.rate_damping)
    for i, axis in enumerate(AXES):
        y_all = ratios[:, :, i]
        search[axis] = {"candidates_rad_s2": grid[:, i].tolist(), "damping_per_s": damping_levels[:, i].tolist(),
                        "output_ratio": [[float(v) if math.isfinite(v) else None for v in row] for row in y_all]}
        if not np.isfinite(y_all).any():
            continue
        j = int(np.argmin(np.nanmin(np.where(np.isfinite(y_all), y_all, np.nan), axis=1)))
        y = y_all[j]
        if fixed[i]:
            levels = damping_levels[:, i]
            damping[axis] = Estimate(float(levels[j]), float(levels.min()), float(levels.max()), "1/s", "prior",
                                     f"the level of the output-error best with the identified effectiveness (levels "
                                     f"{', '.join(f'{v:g}' for v in levels)})", "not identified")
            continue
        best = int(np.nanargmin(np.where(np.isfinite(y), y, np.nan)))
        prior = ident.effectiveness[axis]
        logx = np.log(grid[:, i])
        value = math.exp(_parabola_min(logx, np.where(np.isfinite(y), y, 1e6), best)) \
            if 0 < best < GRID_POINTS - 1 else float(grid[best, i])
        levels = damping_levels[:, i]
        left, right = _rise_either_side(y, best)
        if not (left >= MIN_CONTRAST * y[best] and right >= MIN_CONTRAST * y[best]):
            # the data do not pin B down: the prior's range stands; its nominal value (and damping
            # level) for the replay is the candidate nearest the prior's own among those that
            # reproduce the outputs within the tolerance of the best (a flat curve keeps the prior's)
            near = np.nonzero(np.isfinite(y) & (y <= RANGE_TOLERANCE * y[best]))[0]
            pick = int(near[np.argmin(np.abs(logx[near] - math.log(prior.value)))])
            if pick != best:
                value = float(grid[pick, i])
            # its range: the prior's, less the values with which the flown controller would not
            # have flown this flight (its self-replay diverges there)
            first, last = _flown_run(y, best)
            low, high = max(prior.low, float(grid[first, i])), min(prior.high, float(grid[last, i]))
            eff[axis] = Estimate(value, min(low, value), max(high, value), "rad/s^2", "prior",
                                 prior.source + f"; used: {value:.3g}, the candidate nearest the prior's value among "
                                 f"those reproducing the outputs within {RANGE_TOLERANCE:g}x of the output-error best "
                                 f"(output ratio {y[pick]:.2f})", prior.note + f"; output error found no clear minimum (highest "
                                 f"ratio on either side among the replays that flew {left:.2f} / {right:.2f}): "
                                 "not a measurement; range: the prior's, without the values whose self-replay "
                                 f"diverges (output ratio above {DIVERGED_RATIO:g})")
            damping[axis] = Estimate(float(levels[j]), float(levels.min()), float(levels.max()), "1/s", "prior",
                                     f"the level of the output-error best (levels {', '.join(f'{v:g}' for v in levels)})",
                                     "not identified: the effectiveness was not")
            continue
        within = np.nonzero(y <= RANGE_TOLERANCE * y[best])[0]
        low = float(grid[max(within.min() - 1, 0), i])
        high = float(grid[min(within.max() + 1, GRID_POINTS - 1), i])
        eff[axis] = Estimate(value, min(low, value), max(high, value), "rad/s^2", "identified",
                             "output error: the effectiveness whose as_flown self-replay best reproduces the "
                             f"recorded rate-controller outputs (output ratio {y[best]:.2f}; {GRID_POINTS} candidates x "
                             f"{len(damping_levels)} damping levels)",
                             f"range: output ratio within {RANGE_TOLERANCE:g}x of the minimum; in-sample "
                             "(measured on the flight it was identified on)")
        by_level = np.nanmin(np.where(np.isfinite(y_all), y_all, np.nan), axis=1)
        near = levels[by_level <= RANGE_TOLERANCE * by_level[j]]
        damping[axis] = Estimate(float(levels[j]), float(near.min()), float(near.max()), "1/s", "identified",
                                 f"output error (levels {', '.join(f'{v:g}' for v in levels)} tried with the effectiveness)",
                                 "range: the levels within the ratio tolerance")
    return dataclasses.replace(ident, effectiveness=eff, rate_damping=damping), search
