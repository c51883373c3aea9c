"""The replay section: fidelity, the metrics of recorded and simulated runs side by side, overlays.

Numbers come from the typed :class:`~flightlog.replay.log_replay.ReplayResult` (the recorded
evaluation and each run's evaluation over the same flights, and each run's fidelity: the RMSE of
simulated vs recorded actual per axis), the same values its ``flightlog.replay/1`` document holds.
Overlays use the aligned signal pairs of each simulated run (``ReportInputs.replay_pairs``,
found in the simulated FlightLog by the same lookup as the recorded log's).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flightlog.app.report import flightfigures as ff
from flightlog.app.report import plots, svg
from flightlog.app.report import timechart as tc
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.metrics import AxisMetrics
from flightlog.evaluation.signals import AXIS_LABELS
from flightlog.jsonout import json_safe
from flightlog.replay.describe import format_disturbances, format_windows

#: axes compared (paper axes first); others in the document are listed after these
COMPARE_AXES = ("x", "y", "z", "alt", "roll", "pitch", "yaw")
OVERLAY_AXES = ("x", "y", "z", "roll", "pitch", "yaw")


def _empty(requested: bool, notes: list[str]) -> dict:
    return {"requested": requested, "lead": "", "notes": notes, "remarks": [], "fidelity": [], "fidelity_axes": [],
            "comparisons": [], "figures": []}


@dataclass(frozen=True)
class _Run:
    """One column group of the section: the recorded flight or one simulated run."""

    name: str
    flights: tuple[FlightEvaluation, ...]
    fidelity: dict


def _runs(result) -> list[_Run]:
    """``recorded`` first, then each simulated run of the ReplayResult ``result``."""
    return [_Run("recorded", tuple(result.recorded.flights), {})] + [
        _Run(run.name, tuple(run.evaluation.flights), dict(run.fidelity or {})) for run in result.runs]


def section(inputs, flights: Sequence[FlightEvaluation], figures: bool) -> dict:
    """Template data of the replay section (``requested`` False when no replay was asked)."""
    if not inputs.replay_requested:
        return _empty(False, [])
    result = inputs.replay
    notes = list(inputs.notes)
    if result is None:
        if not notes:
            notes.append("the replay produced no runs for this log.")
        return _empty(True, notes)
    labels = AXIS_LABELS
    runs = _runs(result)
    names = [r.name for r in runs]
    out = _empty(True, notes)
    out["lead"] = (f"Replay mode: {result.mode}. The logged setpoints were flown again through "
                   f"{', '.join(n for n in names if n != 'recorded') or 'no controller'} on the simulated vehicle; "
                   "'recorded' is the real flight. Disturbances of the simulated runs: "
                   + (format_disturbances(json_safe(result.disturbances), result.seed)
                      or "none (still air: pass --disturbance to add chimney flow, wind, random torques)")
                   + "." + _windows_sentence(json_safe(result.windows_s)))
    out["remarks"] = [str(note) for note in result.notes]
    # fidelity: RMSE of simulated vs recorded actual, per run and axis
    fid_axes: list[str] = []
    for r in runs:
        for axis in r.fidelity:
            if axis not in fid_axes:
                fid_axes.append(axis)
    fid_axes.sort(key=lambda a: COMPARE_AXES.index(a) if a in COMPARE_AXES else len(COMPARE_AXES))
    for r in runs:
        if not r.fidelity:
            continue
        out["fidelity"].append({"name": r.name, "cells": [{"value": _rmse(r.fidelity, a),
                                                           "unit": (r.fidelity.get(a) or {}).get("unit", "")}
                                                          for a in fid_axes]})
    out["fidelity_axes"] = [labels.get(a, a) for a in fid_axes]
    # metrics side by side, per flight of the recorded run
    for flight_index in sorted({f.index for r in runs for f in r.flights}):
        per_run = {r.name: _index(next((f for f in r.flights if f.index == flight_index), None)) for r in runs}
        keys: list[tuple[str, str]] = []
        for idx in per_run.values():
            for key in idx:
                if key not in keys:
                    keys.append(key)
        axes_order = {a: i for i, a in enumerate(COMPARE_AXES)}
        keys = [k for k in keys if k[1] in axes_order]
        phase_order = {"takeoff": 0, "flight": 1, "land": 2}
        keys.sort(key=lambda k: (phase_order.get(k[0], 9), axes_order[k[1]]))
        rows = []
        for phase, axis in keys:
            values, unit = [], ""
            for name in names:
                m = per_run[name].get((phase, axis))
                if m is None:
                    values += [None, None]
                    continue
                unit = unit or m.unit
                values += [json_safe(m.stats.mean_abs_error), json_safe(m.stats.rmse)]
            rows.append({"phase": phase, "axis": labels.get(axis, axis), "unit": unit, "cells": values})
        if rows:
            out["comparisons"].append({"title": f"Flight {flight_index}: mean |e| and RMSE, recorded vs simulated",
                                       "runs": [f"{n} {q}" for n in names for q in ("mean |e|", "RMSE")],
                                       "rows": rows})
    if figures:
        out["figures"] = _figures(inputs, flights, fid_axes, runs, labels)
    if not out["fidelity"] and not out["comparisons"]:
        out["notes"].append("the replay document holds no metrics to compare.")
    return out


def _windows_sentence(windows_s: list) -> str:
    """A sentence naming the simulated windows (s since boot), "" when there are none."""
    if not windows_s:
        return ""
    return (" Each flight was simulated on its own from the recorded state, with fresh controller state "
            f"({format_windows(windows_s)} s since boot); ground time between flights is not simulated.")


def _index(flight: FlightEvaluation | None) -> dict[tuple[str, str], AxisMetrics]:
    if flight is None:
        return {}
    return {(pe.phase.name, m.axis): m for pe in flight.phases for m in pe.metrics}


def _rmse(fidelity: dict, axis: str) -> float | None:
    return json_safe((fidelity.get(axis) or {}).get("rmse"))


def _continuous_heading(y: np.ndarray, near: float | None) -> np.ndarray:
    """Unwrap a heading (deg) over its finite samples, shifted by whole turns to start near ``near``."""
    out = y.astype(np.float64, copy=True)
    ok = np.isfinite(out)
    if ok.any():
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
        if near is not None and np.isfinite(near):
            out[ok] -= 360.0 * np.round((out[ok][0] - near) / 360.0)
    return out


def _figures(inputs, flights: Sequence[FlightEvaluation], fid_axes: list[str], runs: list[_Run],
             labels: dict) -> list[tc.Figure]:
    images: list[tc.Figure] = []
    if flights and inputs.replay_pairs:
        flight = max(flights, key=lambda f: f.flight.end_s - f.flight.start_s)
        lo, hi = flight.flight.start_s, flight.flight.end_s
        panels = []
        for axis in OVERLAY_AXES:
            rec = inputs.pairs.get(axis)
            if rec is None:
                continue
            m = rec.window(lo, hi)
            if not m.any():
                continue
            desired, actual = rec.desired[m], rec.actual[m]
            heading = rec.spec.heading
            if heading:  # continuous headings: no jumps at 0/360
                desired = _continuous_heading(desired, None)
                actual = desired - rec.error[m]
            start = desired[np.isfinite(desired)][0] if np.isfinite(desired).any() else None
            series = [tc.Series("desired", *ff.gapped(rec.time_s[m], desired, rec.nominal_dt_s), svg.DESIRED_COLOUR,
                                dash=True, width=1.1),
                      tc.Series("recorded actual", *ff.gapped(rec.time_s[m], actual, rec.nominal_dt_s),
                                svg.ACTUAL_COLOUR)]
            for k, (name, pairs) in enumerate(inputs.replay_pairs.items()):
                sp = pairs.get(axis)
                if sp is None:
                    continue
                sm = sp.window(lo, hi)
                if sm.any():
                    y_sim = _continuous_heading(sp.actual[sm], start) if heading else sp.actual[sm]
                    series.append(tc.Series(f"{name} (simulated)", *ff.gapped(sp.time_s[sm], y_sim, sp.nominal_dt_s),
                                            svg.SIM_COLOURS[k % len(svg.SIM_COLOURS)], width=1.0))
            panels.append(tc.Panel(f"{labels.get(axis, axis)} ({rec.spec.unit})", tuple(series)))
        if panels:
            title = f"Flight {flight.index}: recorded vs simulated"
            chart = tc.TimeChart(f"f{flight.index}-replay", ff.group_of(flight.index), (lo, hi), tuple(panels),
                                 ff.phase_spans(flight), alt=title)
            images.append(tc.draw(chart, caption="Desired (dashed), recorded actual (blue) and each simulated actual."))
    with_fid = [r for r in runs if r.fidelity]
    by_unit: dict[str, list[str]] = {}
    for axis in fid_axes:
        unit = next(((r.fidelity.get(axis) or {}).get("unit", "") for r in with_fid if r.fidelity.get(axis)), "")
        by_unit.setdefault(unit, []).append(axis)
    for unit, axes in by_unit.items():
        series = {r.name: [_rmse(r.fidelity, a) for a in axes] for r in with_fid}
        title = f"Fidelity: simulated vs recorded actual ({unit or 'no unit'})"
        images.append(plots.bars([labels.get(a, a) for a in axes], series, y_label=f"RMSE ({unit})", alt=title,
                                 colours=svg.SIM_COLOURS, height=200,
                                 caption=f"RMSE between each simulated and the recorded actual, axes in {unit or 'no unit'} "
                                         "(one chart per unit: degrees and metres are never on one axis)."))
    return images
