"""The replay section: first whether the model explains the flight, then the counterfactuals.

Numbers come from the typed :class:`~flightlog.replay.log_replay.ReplayResult`, the same values
its ``flightlog.replay/2`` document holds (issue 11, point 6):

1. **Does the model explain this flight?** Per flight and axis the self-replay's (``as_flown``)
   ``rmse`` (simulated vs recorded), ``baseline_rmse`` (setpoint vs recorded) and their
   ``ratio`` against the goal :data:`RATIO_GOAL`; the output fidelity; the identified vehicle
   with provenance and ranges; the reconstructed disturbance.
2. **Counterfactuals.** Per flight and axis each run's tracking RMSE (setpoint vs simulated)
   with its spread over the plant's uncertainty ranges, ``value [low..high]``, and the effort
   warnings. Where the self-replay does not meet the goal on a flight and axis, the other
   controllers' numbers there are not supported by the log: the page says so and shows no
   number (the JSON document keeps them for diagnosis).

Overlays use the aligned signal pairs of each simulated run (``ReportInputs.replay_pairs``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from flightlog.app.choices import RATIO_GOAL
from flightlog.app.numfmt import finite, number
from flightlog.app.replay_support import NUMERICAL_FLOOR, Support, self_replay_run, support_of, usable_ratio
from flightlog.app.report import flightfigures as ff
from flightlog.app.report import plots, svg
from flightlog.app.report import timechart as tc
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.metrics import AxisMetrics
from flightlog.evaluation.signals import AXIS_LABELS
from flightlog.jsonout import json_safe
from flightlog.replay.describe import format_disturbances, format_windows

#: axes in this order (paper axes first, then the rates); others after these
AXIS_ORDER = ("x", "y", "z", "alt", "roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate")
COMPARE_AXES = ("x", "y", "z", "alt", "roll", "pitch", "yaw")
OVERLAY_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
#: replay figures (ratio and counterfactual bars) for at most this many flights, the longest
MAX_FIGURE_FLIGHTS = 3

RATIO_WORDS = (f"ratio = rmse / baseline: 0 reproduces the recorded flight, 1 is no better than assuming the vehicle "
               f"followed its setpoint exactly; the goal is {RATIO_GOAL:g} or less.")


def _empty(requested: bool, notes: list[str]) -> dict:
    return {"requested": requested, "lead": "", "notes": notes, "remarks": [],
            "explain": {"available": False, "note": "", "words": RATIO_WORDS, "goal": RATIO_GOAL, "flights": []},
            "vehicle": {"rows": [], "lines": [], "title": "", "note": ""},
            "disturbance": {"available": False, "reason": "", "method": "", "rows": [], "extra": "", "models": []},
            "counterfactual": {"flights": [], "warnings": [], "runs": []},
            "comparisons": [], "figures": []}


def _axis_key(axis: str) -> tuple[int, str]:
    return (AXIS_ORDER.index(axis) if axis in AXIS_ORDER else len(AXIS_ORDER), axis)


def _label(axis: str) -> str:
    return AXIS_LABELS.get(axis, axis.replace("_", " "))


# ----------------------------------------------------------------------------- support


# ----------------------------------------------------------------------------- section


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
    out = _empty(True, notes)
    names = [run.name for run in result.runs]
    out["lead"] = (f"Replay mode: {result.mode}"
                   + (f" (asked for {result.requested_mode})" if result.mode != result.requested_mode else "")
                   + f". The logged setpoints were flown again through {', '.join(names) or 'no controller'} on "
                   "the simulated vehicle; 'recorded' is the real flight. First: does the model (as_flown, "
                   "ArduPilot's controllers with the log's gains, on the identified plant, through the "
                   "disturbance reconstructed from the log) reproduce the recorded flight? Only where it does "
                   "do the other controllers' numbers say what they would have done on this flight."
                   + _windows_sentence(json_safe(result.windows_s)))
    warnings = [w for run in result.runs for w in run.warnings]
    out["remarks"] = [str(note) for note in result.notes if note not in warnings]
    support = support_of(result)
    out["explain"] = explain_block(result, support)
    out["vehicle"] = vehicle_block(result)
    out["disturbance"] = disturbance_block(result)
    out["counterfactual"] = counterfactual_block(result, support)
    out["comparisons"] = comparison_tables(result, support)
    if figures:
        out["figures"] = _figures(inputs, flights, result, support, out["explain"], out["counterfactual"])
    if not result.runs:
        out["notes"].append("no simulated run: nothing was replayed (see the remarks).")
    return out


def _windows_sentence(windows_s: list) -> str:
    """A sentence naming the simulated windows (s since boot), "" when there are none."""
    if not windows_s:
        return ""
    return (" Each flight was simulated on its own from the recorded state, with fresh controller state "
            f"({format_windows(windows_s)} s since boot); ground time between flights is not simulated.")


def explain_block(result, support: Support) -> dict:
    """Per flight and axis: self-replay rmse, baseline, ratio, n and PASS/FAIL; output fidelity."""
    block = {"available": False, "note": "", "words": RATIO_WORDS, "goal": RATIO_GOAL, "flights": []}
    run = self_replay_run(result)
    if run is None:
        block["note"] = support.reason
        return block
    block["available"] = True
    outputs = run.flight_output_fidelity or [{}] * len(run.flight_fidelity)
    for fe, fid, out in zip(run.evaluation.flights, run.flight_fidelity, outputs):
        rows = []
        for axis in sorted(fid, key=_axis_key):
            v = fid[axis]
            ratio = usable_ratio(v)
            status = "NA" if ratio is None else "PASS" if ratio <= RATIO_GOAL else "FAIL"
            rows.append({"axis": axis, "label": _label(axis), "unit": v.get("unit", ""),
                         "rmse": finite(v.get("rmse")), "baseline_rmse": finite(v.get("baseline_rmse")),
                         "ratio": ratio, "n": int(v.get("n") or 0), "status": status,
                         "words": _ratio_words(ratio, v)})
        failing = [r["label"] for r in rows if r["status"] != "PASS"]
        block["flights"].append({
            "index": fe.index, "rows": rows, "explained": bool(rows) and not failing, "failing": failing,
            "outputs": [{"axis": axis, "label": axis, "rmse": finite(o.get("rmse")),
                         "recorded_std": finite(o.get("recorded_std")), "ratio": usable_ratio(o, "recorded_std"),
                         "n": int(o.get("n") or 0)} for axis, o in out.items()],
        })
    if not block["flights"]:
        block["note"] = "the self-replay holds no flight to compare."
    return block


def _ratio_words(ratio: float | None, values: dict) -> str:
    if ratio is None:
        if values.get("n") and finite(values.get("baseline_rmse")) is not None:
            return ("the recording follows its setpoint to numerical precision here (baseline below "
                    f"{NUMERICAL_FLOOR:g} {values.get('unit', '')}): nothing for the model to explain, no ratio")
        return "not measurable (no recorded samples inside the simulated windows)"
    if ratio <= RATIO_GOAL:
        return "the model reproduces the recorded flight"
    if ratio < 0.8:
        return "the model reproduces part of the recorded flight"
    if ratio <= 1.2:
        return "the model explains the recording no better than the setpoint does"
    return "the model departs from the recording further than the setpoint does"


def vehicle_block(result) -> dict:
    """The simulated vehicle: identified estimates with provenance and range, or where it came from."""
    ident = result.identified
    if ident is None:
        v = result.vehicle
        return {"title": f"Vehicle: {v.name}", "rows": [],
                "lines": [f"from {result.vehicle_source}; frame {v.frame}, mass {number(v.mass_kg, 3)} kg, hover "
                          f"throttle {number(v.hover_throttle, 3)}"],
                "note": "a known vehicle (not identified from the log): no uncertainty ranges, so no spreads."}
    rows = [{"name": name, "value": finite(est.value), "low": finite(est.low), "high": finite(est.high),
             "unit": est.unit, "provenance": est.provenance, "source": est.source, "note": est.note}
            for name, est in ident.estimates().items()]
    return {"title": f"Vehicle identified from the log: {ident.frame} ({ident.frame_source})", "rows": rows,
            "lines": [], "note": ""}


def disturbance_block(result) -> dict:
    """The reconstructed disturbance per axis (rms, mean, 95th percentile of |d|) and the extra ones."""
    summary = result.reconstruction_summary()
    extra = format_disturbances(json_safe(result.disturbances), result.seed) or ""
    rows = [{"axis": axis, "label": _label(axis), "rms": finite(s.get("rms")), "mean": finite(s.get("mean")),
             "p95_abs": finite(s.get("p95_abs")), "unit": s.get("unit", "")}
            for axis, s in (summary.get("summary") or {}).items()]
    models = []
    if result.corrections:
        estimates = result.estimator_summary()
        models.append(f"Attitude: {estimates['model']}.")
        if "position" in estimates:
            models.append(f"Position: {estimates['position']['model']}.")
    return {"available": bool(summary.get("available")), "reason": str(summary.get("reason") or ""),
            "method": str(summary.get("method") or ""), "rows": rows, "extra": extra,
            "windows": len(summary.get("windows") or ()), "models": models}


def counterfactual_block(result, support: Support) -> dict:
    """Per flight and axis: the recorded tracking RMSE and each run's ``value [low..high]``,
    masked where the self-replay does not explain that flight and axis."""
    runs = [run for run in result.runs if run.role in ("self_replay", "counterfactual", "still_air")]
    block = {"runs": [run.name for run in runs], "flights": [],
             "warnings": [w for run in runs for w in run.warnings]}
    if not runs:
        return block
    for i, fe in enumerate(runs[0].evaluation.flights):
        axes = sorted({a for run in runs if i < len(run.flight_fidelity) for a, v in run.flight_fidelity[i].items()
                       if v.get("n")}, key=_axis_key)
        rows, unsupported = [], []
        for axis in axes:
            ok = support.supported(fe.index, axis)
            if not ok:
                unsupported.append(f"{_label(axis)} ({support.why_not(fe.index, axis)})")
            recorded, unit, cells = None, "", []
            for run in runs:
                fid = run.flight_fidelity[i].get(axis, {}) if i < len(run.flight_fidelity) else {}
                spread = (run.spread[i].get(axis) if i < len(run.spread) else None) or {}
                unit = unit or fid.get("unit", "")
                recorded = recorded if recorded is not None else finite(fid.get("baseline_rmse"))
                shown = ok or run.role == "self_replay"
                variants = int(spread.get("variants") or 0)
                cells.append({"run": run.name, "role": run.role, "supported": shown,
                              "value": finite(fid.get("tracking_rmse")) if shown else None,
                              "low": finite(spread.get("low")) if shown and variants else None,
                              "high": finite(spread.get("high")) if shown and variants else None,
                              "variants": variants})
                cells[-1]["text"] = (spread_text(cells[-1]["value"], cells[-1]["low"], cells[-1]["high"]) if shown
                                     else "not supported")
            rows.append({"axis": axis, "label": _label(axis), "unit": unit, "recorded": recorded,
                         "supported": ok, "cells": cells})
        caveat = ""
        if unsupported and any(r.role != "self_replay" for r in runs):
            caveat = (f"Flight {fe.index}: the model does not explain the recorded flight on "
                      + "; ".join(unsupported) + ". What the other controllers would have done there is not "
                      "supported by this log, so no number is shown (the JSON document keeps the simulated "
                      "values for diagnosis, not as findings).")
        block["flights"].append({"index": fe.index, "rows": rows, "caveat": caveat})
    return block


def comparison_tables(result, support: Support) -> list[dict]:
    """Per flight: mean |e| and RMSE per phase and axis of the recorded flight and of each run
    (counterfactual cells masked as in :func:`counterfactual_block`)."""
    runs = [("recorded", "recorded", tuple(result.recorded.flights))] + [
        (run.name, run.role, tuple(run.evaluation.flights)) for run in result.runs]
    names = [name for name, _, _ in runs]
    tables = []
    for flight_index in sorted({f.index for _, _, fl in runs for f in fl}):
        per_run = {name: _index(next((f for f in fl if f.index == flight_index), None)) for name, _, fl in runs}
        keys: list[tuple[str, str]] = []
        for idx in per_run.values():
            keys += [k for k in idx if k not in keys and k[1] in COMPARE_AXES]
        phase_order = {"takeoff": 0, "flight": 1, "land": 2}
        keys.sort(key=lambda k: (phase_order.get(k[0], 9), COMPARE_AXES.index(k[1])))
        rows, masked = [], False
        for phase, axis in keys:
            values, unit = [], ""
            ok = support.supported(flight_index, axis)
            for name, role, _ in runs:
                m = per_run[name].get((phase, axis))
                if m is None:
                    values += [{"value": None, "masked": False}] * 2
                    continue
                unit = unit or m.unit
                hide = role in ("counterfactual", "still_air") and not ok
                masked |= hide
                values += [{"value": None if hide else json_safe(v), "masked": hide}
                           for v in (m.stats.mean_abs_error, m.stats.rmse)]
            rows.append({"phase": phase, "axis": _label(axis), "unit": unit, "cells": values})
        if rows:
            tables.append({"title": f"Flight {flight_index}: mean |e| and RMSE per phase, recorded vs simulated",
                           "runs": [f"{n} {q}" for n in names for q in ("mean |e|", "RMSE")], "rows": rows,
                           "note": ("'not supported': the self-replay does not explain this axis of the flight "
                                    "(see the caveat above)" if masked else "")})
    return tables


def _index(flight: FlightEvaluation | None) -> dict[tuple[str, str], AxisMetrics]:
    if flight is None:
        return {}
    return {(pe.phase.name, m.axis): m for pe in flight.phases for m in pe.metrics}


# ----------------------------------------------------------------------------- figures


def _continuous_heading(y: np.ndarray, near: float | None) -> np.ndarray:
    """Unwrap a heading (deg) over its finite samples, shifted by whole turns to start near ``near``."""
    out = y.astype(np.float64, copy=True)
    ok = np.isfinite(out)
    if ok.any():
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
        if near is not None and np.isfinite(near):
            out[ok] -= 360.0 * np.round((out[ok][0] - near) / 360.0)
    return out


def _overlay(inputs, flight: FlightEvaluation, result, support: Support) -> tc.Figure | None:
    """Desired, recorded and simulated actual of the longest flight; a counterfactual trace only
    on axes the self-replay explains."""
    lo, hi = flight.flight.start_s, flight.flight.end_s
    roles = {run.name: run.role for run in result.runs}
    panels, left_out = [], []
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
            if roles.get(name) != "self_replay" and not support.supported(flight.index, axis):
                left_out.append(f"{name} {axis}")
                continue
            sm = sp.window(lo, hi)
            if sm.any():
                y_sim = _continuous_heading(sp.actual[sm], start) if heading else sp.actual[sm]
                series.append(tc.Series(f"{name} (simulated)", *ff.gapped(sp.time_s[sm], y_sim, sp.nominal_dt_s),
                                        svg.SIM_COLOURS[k % len(svg.SIM_COLOURS)], width=1.0))
        panels.append(tc.Panel(f"{_label(axis)} ({rec.spec.unit})", tuple(series)))
    if not panels:
        return None
    title = f"Flight {flight.index}: recorded vs simulated"
    chart = tc.TimeChart(f"f{flight.index}-replay", ff.group_of(flight.index), (lo, hi), tuple(panels),
                         ff.phase_spans(flight), alt=title)
    caption = "Desired (dashed), recorded actual (blue) and each simulated actual."
    if left_out:
        caption += (" Counterfactual traces are left out where the self-replay does not explain the axis ("
                    + ", ".join(left_out) + ").")
    return tc.draw(chart, caption=caption)


def _figures(inputs, flights: Sequence[FlightEvaluation], result, support: Support, explain: dict,
             counter: dict) -> list[tc.Figure]:
    """The overlay of the longest flight, then per flight (the longest few) the self-replay ratios
    (:func:`explain_block`) and the counterfactual bars with bands (:func:`counterfactual_block`)."""
    images: list[tc.Figure] = []
    if flights and inputs.replay_pairs:
        overlay = _overlay(inputs, max(flights, key=lambda f: f.flight.end_s - f.flight.start_s), result, support)
        if overlay is not None:
            images.append(overlay)
    durations = {f.index: f.flight.end_s - f.flight.start_s for f in flights}
    shown = set(sorted(durations, key=durations.get, reverse=True)[:MAX_FIGURE_FLIGHTS]) if durations else None
    for fl in explain["flights"]:
        if shown is not None and fl["index"] not in shown or not fl["rows"]:
            continue
        rows = fl["rows"]
        images.append(plots.bars(
            [r["label"] for r in rows], {"self-replay ratio": [r["ratio"] for r in rows]}, y_label="ratio",
            alt=f"Flight {fl['index']}: does the model explain the flight?", colours=(svg.SIM_COLOURS[0],),
            reference=RATIO_GOAL, height=200,
            caption=f"Flight {fl['index']}: self-replay ratio (rmse simulated vs recorded over rmse setpoint vs "
                    f"recorded) per axis; dashed: the goal {RATIO_GOAL:g}. 0 reproduces the flight, 1 is no "
                    "better than the setpoint."))
    for fl in counter["flights"]:
        if shown is not None and fl["index"] not in shown:
            continue
        by_unit: dict[str, list[dict]] = {}
        for row in fl["rows"]:
            by_unit.setdefault(row["unit"], []).append(row)
        for unit, rows in by_unit.items():
            series = {"recorded": [r["recorded"] for r in rows]}
            ranges = {"recorded": [None] * len(rows)}
            missing = {"recorded": ["n/a"] * len(rows)}
            for k, name in enumerate(counter["runs"]):
                series[name] = [r["cells"][k]["value"] for r in rows]
                ranges[name] = [(r["cells"][k]["low"], r["cells"][k]["high"]) for r in rows]
                missing[name] = ["n/a" if r["cells"][k]["supported"] else "not supported" for r in rows]
            images.append(plots.bars(
                [r["label"] for r in rows], series, y_label=f"tracking RMSE ({unit})",
                alt=f"Flight {fl['index']}: counterfactual tracking ({unit or 'no unit'})",
                colours=(svg.ACTUAL_COLOUR,) + svg.SIM_COLOURS, ranges=ranges, missing=missing, height=220,
                caption=f"Flight {fl['index']}: tracking RMSE (setpoint vs actual) of the recorded flight and of "
                        f"each simulated run, axes in {unit or 'no unit'}; the band on a bar is its spread over "
                        "the plant's uncertainty ranges."
                        + (" 'not supported': the self-replay does not explain that axis, so no number is drawn."
                           if any(not r["supported"] for r in rows) else "")))
    return images


def spread_text(value: float | None, low: float | None, high: float | None, digits: int = 3) -> str:
    """``"1.23 [1.1..1.4]"``; without a spread only the value; a dash when missing."""
    if finite(value) is None:
        return "\u2014"
    text = number(value, digits)
    if finite(low) is not None and finite(high) is not None and not (math.isclose(low, high) and
                                                                       math.isclose(low, value)):
        text += f" [{number(low, digits)}..{number(high, digits)}]"
    return text
