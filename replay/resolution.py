"""What a log can resolve of a self-replay: the recorded attitude against its own body rates.

ArduPilot logs its estimator's attitude (ATT) and the filtered gyro (RATE) separately, at the
logging rate. Integrated over a short horizon from the logged attitude, the logged rates miss the
logged attitude by an amount set by the log alone (EKF corrections, gyro bias, the logging rate's
point samples, the timing of ATT against RATE): :func:`kinematic_consistency`. Where a flight
follows its attitude setpoint no closer than that (``ratio >= 1`` against the flight's tracking
error, the self-replay ratio's denominator), the flight's ratio on that axis is at the log's
resolution: a value near or above 1 there says nothing about the controller or plant model, and
:func:`resolution_notes` says so in the replay's notes. Nothing here uses a simulated signal.
(``flightlog.replay.diagnosis`` reports the same check as ``kin``.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flightlog.replay.controllers.base import M_SIZE
from flightlog.replay.estimator import departure_from_integral
from flightlog.replay.identify import AXES
from flightlog.replay.plant import S_ROLL, S_ROLL_RATE
from flightlog.replay.recorded import RecordedSignals
from flightlog.replay.reconstruct import euler_rates

#: the horizon over which the logged rates are integrated from the logged attitude, s
HORIZON_S = 1.0
#: a flight's axis is at the log's resolution when the kinematic check's rmse reaches this
#: fraction of the flight's tracking error (setpoint vs recorded rmse)
RESOLUTION_RATIO = 1.0


@dataclass(frozen=True)
class AxisCheck:
    """One axis of a check: ``rmse`` and the scale it is divided by (``scale``), ``ratio``, ``n``."""

    rmse: float
    scale: float
    n: int

    @property
    def ratio(self) -> float | None:
        return self.rmse / self.scale if self.scale > 0 else None

    def to_dict(self) -> dict:
        return {"rmse": self.rmse, "scale": self.scale, "ratio": self.ratio, "n": self.n}


def axis_check(simulated: np.ndarray, recorded: np.ndarray, scale: float) -> AxisCheck:
    """rmse of ``simulated - recorded`` over the samples where both are finite, against ``scale``."""
    ok = np.isfinite(simulated) & np.isfinite(recorded)
    if not ok.any():
        return AxisCheck(math.nan, scale, 0)
    diff = simulated[ok] - recorded[ok]
    return AxisCheck(float(np.sqrt(np.mean(diff * diff))), scale, int(ok.sum()))


def recorded_measurements(rec: RecordedSignals, time_s: np.ndarray) -> np.ndarray:
    """Measurement rows (``M_*``) from the recorded attitude and body rates at ``time_s``
    (linear interpolation; position, velocity and acceleration left at zero: attitude mode)."""
    meas = np.zeros((len(time_s), M_SIZE))
    euler = np.column_stack([rec.attitude.at(time_s, i) for i in range(3)])
    body = np.column_stack([rec.rates.at(time_s, i) for i in range(3)])
    meas[:, S_ROLL:S_ROLL + 3] = euler
    meas[:, S_ROLL_RATE:S_ROLL_RATE + 3] = euler_rates(euler[:, 0], euler[:, 1], body)
    return meas


def kinematic_consistency(rec: RecordedSignals, windows: Sequence[tuple[float, float]], horizon_s: float,
                          baseline: dict[str, float], dt_s: float = 0.0025) -> dict:
    """How far the logged attitude is from the integral of the logged body rates over ``horizon_s``
    (restarted from the logged attitude each time): the floor of the diagnosis's plant check
    that no plant can beat (EKF corrections, gyro bias, sampling and timing of ATT vs RATE).
    ``{axis: AxisCheck}`` in deg on the simulation grid, scaled by ``baseline``."""
    errors = []
    step = max(2, int(round(horizon_s / dt_s)))
    for lo, hi in windows:
        grid = np.arange(lo, hi, dt_s)
        meas = recorded_measurements(rec, grid)
        euler, rates = meas[:, S_ROLL:S_ROLL + 3], meas[:, S_ROLL_RATE:S_ROLL_RATE + 3]
        for start in range(0, len(grid) - 1, step):
            seg = slice(start, min(len(grid), start + step))
            errors.append(-np.degrees(departure_from_integral(euler[seg], rates[seg], grid[seg])))
    err = np.concatenate(errors) if errors else np.zeros((0, 3))
    return {axis: axis_check(err[:, i], np.zeros(len(err)), baseline.get(axis, math.nan))
            for i, axis in enumerate(AXES)}


def resolution_notes(rec: RecordedSignals, flights: Sequence[tuple[int, Sequence[tuple[float, float]]]],
                     baselines: Sequence[dict[str, float]]) -> list[str]:
    """One note per flight whose attitude tracking error (``baselines``: per axis, deg, the
    self-replay ratio's denominator) is within the log's kinematic resolution (module docstring).
    ``flights``: (flight number, its replayed windows) in the order of ``baselines``."""
    if rec.attitude is None or rec.rates is None:
        return []
    hz = rec.rates.rate_hz
    notes = []
    for (number, windows), baseline in zip(flights, baselines):
        base = {a: b for a, b in baseline.items() if b is not None and math.isfinite(b) and b > 0.0}
        if not windows or not base:
            continue
        kin = kinematic_consistency(rec, windows, HORIZON_S, base)
        low = [a for a in AXES if a in base and kin[a].ratio is not None and kin[a].ratio >= RESOLUTION_RATIO]
        if not low:
            continue
        tracked = " / ".join(f"{base[a]:.2g}" for a in low)
        floor = " / ".join(f"{kin[a].rmse:.2g}" for a in low)
        notes.append(
            f"flight {number}: {_listed(low)} at the log's resolution: the setpoint is followed within "
            f"{tracked} deg rms, no closer than the logged attitude follows the integral of the logged body "
            f"rates over {HORIZON_S:g} s ({floor} deg{f'; RATE at {hz:.0f} Hz' if math.isfinite(hz) else ''}): a self-replay "
            "ratio near or above 1 there says nothing about the controller or plant model")
    return notes


def _listed(names: Sequence[str]) -> str:
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " and " + names[-1]
