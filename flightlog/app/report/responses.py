"""Step-response and bandwidth summary of one flight (from its typed :class:`AxisResponse` list).

The numbers are the ones the JSON document's ``response`` holds (so the page equals the JSON);
the figure overlays the normalised actual around each detected step, cut from the aligned pair
(plotting only).
"""

from __future__ import annotations

import numpy as np

from flightlog.app.report import plots, svg
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.response import StepResponse
from flightlog.jsonout import json_safe

#: axes shown in the response table / figure, in this order
RESPONSE_AXES = ("roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate", "x", "y", "z", "alt",
                 "vx", "vy", "vz", "climb")
#: seconds plotted before / after each step
PRE_S, POST_S = 0.5, 3.0
#: at most this many steps drawn per axis (the table counts all)
MAX_STEPS_DRAWN = 25


def _median(values) -> float | None:
    vals = [float(v) for v in values if v is not None and np.isfinite(v)]
    return float(np.median(vals)) if vals else None


def section(flight: FlightEvaluation, pairs: dict, draw: bool, labels: dict | None = None) -> dict:
    """``{rows, figure, note}`` for the template; a note says why when there is nothing."""
    labels = labels or {}
    responses = {r.axis: r for r in flight.responses}
    if not responses:
        return {"rows": [], "figure": None,
                "note": "no step response or bandwidth could be computed: the log has no desired/actual pair "
                        "with samples in this flight."}
    rows = []
    panels = []
    for axis in [a for a in RESPONSE_AXES if a in responses] + [a for a in responses if a not in RESPONSE_AXES]:
        r = responses[axis]
        steps = r.steps
        rows.append({"axis": labels.get(axis, axis), "steps": len(steps),
                     "rise_s": _median(s.rise_time_s for s in steps),
                     "overshoot_pct": _median(s.overshoot_pct for s in steps),
                     "settling_s": _median(s.settling_time_s for s in steps),
                     "bandwidth_hz": json_safe(r.bandwidth_hz), "note": r.note})
        if draw and steps and axis in pairs:
            traces = _traces(pairs[axis], steps[:MAX_STEPS_DRAWN])
            if traces:
                panels.append({"label": labels.get(axis, axis), "steps": traces})
    figure = None
    if panels:
        figure = plots.small_multiples(
            [plots.XYPanel(f"{p['label']} ({len(p['steps'])} steps)", "time after step (s)", "normalised",
                           lines=tuple(plots.Line(s["t"], s["y"], svg.ACTUAL_COLOUR, width=1.0, opacity=0.55)
                                       for s in p["steps"]), hlines=(0.0, 1.0)) for p in panels[:6]],
            alt=f"Flight {flight.index}: setpoint step responses",
            caption="Actual response to each detected setpoint step, normalised (0 before, 1 = the new "
                    "setpoint); medians in the table. Bandwidth: -3 dB of the desired-to-actual gain.")
    note = None
    if not any(r["steps"] for r in rows):
        note = "no setpoint step large enough to measure a step response was found in this flight."
    return {"rows": rows, "figure": figure, "note": note}


def _traces(pair, steps: tuple[StepResponse, ...]) -> list[dict]:
    out = []
    err = pair.error
    for s in steps:
        t0, a0, a1 = json_safe(s.time_s), json_safe(s.initial), json_safe(s.final)
        if t0 is None or a0 is None or a1 is None or a1 == a0:
            continue
        sel = (pair.time_s >= t0 - PRE_S) & (pair.time_s <= t0 + POST_S) & pair.valid
        if sel.sum() < 3:
            continue
        actual = pair.actual[sel]
        if pair.spec.angle:  # follow the unwrapped setpoint so steps across +-180 stay whole
            actual = np.degrees(np.unwrap(np.radians(pair.desired[sel]))) - err[sel]
            shift = np.round((actual[0] - a0) / 360.0) * 360.0
            actual = actual - shift
        out.append({"t": pair.time_s[sel] - t0, "y": (actual - a0) / (a1 - a0)})
    return out
