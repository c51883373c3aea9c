"""How closely a simulated run reproduces the recorded flight, and how it tracked the setpoints.

Per axis, over the recorded samples that are valid and inside the replayed windows (each window
compared with its own simulation, so nothing is interpolated across a gap):

* ``rmse``: simulated actual vs recorded actual (the fidelity);
* ``baseline_rmse``: recorded setpoint vs recorded actual -- what an ideal follower of the
  setpoints would score against the recording;
* ``ratio = rmse / baseline_rmse``: 0 reproduces the flight, 1 is no better than the setpoint;
* ``tracking_rmse``: recorded setpoint vs simulated actual -- how the simulated controller
  tracked the same setpoints (the counterfactual's metric);
* ``n`` and the unit.

:func:`output_fidelity` compares the simulated controller outputs (normalised roll/pitch/yaw,
throttle) with the recorded ones the same way (``ratio = rmse / std(recorded)``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from flightlog.evaluation.signals import SignalPair, wrap_deg
from flightlog.replay.recorded import RecordedSignals

FIDELITY_AXES = ("roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate", "x", "y", "z", "alt")
OUTPUT_AXES = ("roll", "pitch", "yaw", "throttle")


def simulated_at(sim: SignalPair, time_s: np.ndarray, window_s: tuple[float, float]) -> np.ndarray | None:
    """The simulated actual of one window interpolated at ``time_s`` (all inside the window);
    None with fewer than two simulated samples there."""
    lo, hi = window_s
    ok = np.isfinite(sim.time_s) & np.isfinite(sim.actual) & (sim.time_s >= lo) & (sim.time_s <= hi)
    if ok.sum() < 2:
        return None
    t_sim, idx = np.unique(sim.time_s[ok], return_index=True)
    a_sim = sim.actual[ok][idx]
    if sim.spec.angle:
        a_sim = np.degrees(np.unwrap(np.radians(a_sim)))
    return np.interp(time_s, t_sim, a_sim)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values * values)))


def _entry(sim_err: np.ndarray, base_err: np.ndarray, track_err: np.ndarray, unit: str) -> dict:
    if not sim_err.size:
        return {"rmse": None, "baseline_rmse": None, "ratio": None, "tracking_rmse": None, "n": 0, "unit": unit}
    rmse, base = _rms(sim_err), _rms(base_err)
    return {"rmse": rmse, "baseline_rmse": base, "ratio": rmse / base if base > 0 else None,
            "tracking_rmse": _rms(track_err), "n": int(sim_err.size), "unit": unit}


def compare(recorded: dict[str, SignalPair], simulated: dict[str, SignalPair],
            windows_s: Sequence[tuple[float, float]], axes: Sequence[str] = FIDELITY_AXES) -> dict:
    """Per axis ``{rmse, baseline_rmse, ratio, tracking_rmse, n, unit}`` over ``windows_s``
    (module docstring); axes missing from either side are left out."""
    out = {}
    for axis in axes:
        rec, sim = recorded.get(axis), simulated.get(axis)
        if rec is None or sim is None:
            continue
        use = rec.valid & np.isfinite(rec.actual) & np.isfinite(rec.desired)
        parts = ([], [], [])
        for lo, hi in windows_s:
            here = use & (rec.time_s >= lo) & (rec.time_s <= hi)
            values = simulated_at(sim, rec.time_s[here], (lo, hi)) if here.any() else None
            if values is None:
                continue
            actual, desired = rec.actual[here], rec.desired[here]
            parts[0].append(values - actual)
            parts[1].append(desired - actual)
            parts[2].append(desired - values)
        errors = [np.concatenate(p) if p else np.zeros(0) for p in parts]
        if rec.spec.angle:
            errors = [wrap_deg(e) for e in errors]
        out[axis] = _entry(*errors, rec.spec.unit)
    return out


def aggregate(per_flight: Sequence[dict]) -> dict:
    """Flights' :func:`compare` results as one (root of the sample-weighted mean squares)."""
    axes = list(dict.fromkeys(a for fid in per_flight for a in fid))
    out = {}
    for axis in axes:
        rows = [fid[axis] for fid in per_flight if axis in fid and fid[axis]["n"]]
        unit = next((fid[axis]["unit"] for fid in per_flight if axis in fid), "")
        if not rows:
            out[axis] = {"rmse": None, "baseline_rmse": None, "ratio": None, "tracking_rmse": None, "n": 0,
                         "unit": unit}
            continue
        n = sum(r["n"] for r in rows)

        def pooled(key):
            return math.sqrt(sum(r[key] ** 2 * r["n"] for r in rows) / n)

        rmse, base = pooled("rmse"), pooled("baseline_rmse")
        out[axis] = {"rmse": rmse, "baseline_rmse": base, "ratio": rmse / base if base > 0 else None,
                     "tracking_rmse": pooled("tracking_rmse"), "n": n, "unit": unit}
    return out


def output_fidelity(rec: RecordedSignals, time_s: np.ndarray, outputs: np.ndarray, throttle: np.ndarray,
                    windows_s: Sequence[tuple[float, float]]) -> dict:
    """Simulated vs recorded controller outputs per axis ``{rmse, recorded_std, ratio, n}``.

    Parameters
    ----------
    rec : RecordedSignals
    time_s, outputs, throttle : arrays
        The simulation's record times, normalised outputs (n, 3) and throttle (n,).
    windows_s : windows to compare in
    """
    out = {}
    channels = [(axis, rec.rate_outputs, i, outputs[:, i]) for i, axis in enumerate(OUTPUT_AXES[:3])]
    channels.append(("throttle", rec.throttle, 0, throttle))
    for axis, channel, column, simulated in channels:
        if channel is None:
            continue
        diffs, recorded = [], []
        for lo, hi in windows_s:
            here = (channel.time_s >= lo) & (channel.time_s <= hi)
            inside = (time_s >= lo) & (time_s <= hi)
            if here.sum() < 2 or inside.sum() < 2:
                continue
            sim = np.interp(channel.time_s[here], time_s[inside], simulated[inside])
            diffs.append(sim - channel.values[here, column])
            recorded.append(channel.values[here, column])
        if not diffs:
            continue
        diff, values = np.concatenate(diffs), np.concatenate(recorded)
        std = float(np.std(values))
        rmse = _rms(diff)
        out[axis] = {"rmse": rmse, "recorded_std": std, "ratio": rmse / std if std > 0 else None,
                     "n": int(diff.size), "unit": "1"}
    return out
