"""Per-flight tracking figures (after the paper's Fig. 5-7) and the log's timeline, as time charts.

Each figure of one flight is a :class:`~flightlog.app.report.timechart.TimeChart` in the
flight's group, so zooming one zooms them all. The first figure of a flight carries the mode
band (with its legend) and every one the phases and events. Plotting only: the metrics use
every sample; series here break at gaps and are decimated by the chart.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from flightlog.app.report import plots, svg
from flightlog.app.report import timechart as tc
from flightlog.app.report.decimate import break_gaps
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.metrics import DEFAULT_METRIC_PARAMETERS
from flightlog.evaluation.signals import AXIS_LABELS
from flightlog.jsonout import json_safe

ATTITUDE_AXES = ("roll", "pitch", "yaw")
#: a plotted line breaks where no sample came for this many nominal sample intervals
GAP_FACTOR = 5.0
#: colours of the axes when several share one panel
AXIS_COLOURS = {"x": "#1f6fb4", "y": "#2e7d32", "z": "#b35c00", "alt": "#b35c00",
                "roll": "#1f6fb4", "pitch": "#2e7d32", "yaw": "#b35c00"}


def group_of(flight_index: int) -> str:
    """The link group of one flight's charts."""
    return f"f{flight_index}"


def gapped(t: np.ndarray, y: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` with a NaN wherever no sample came for :data:`GAP_FACTOR` intervals ``dt``."""
    if np.isfinite(dt) and dt > 0:
        return break_gaps(t, y, GAP_FACTOR * dt)
    return np.asarray(t, dtype=np.float64), np.asarray(y, dtype=np.float64)


def unwrap_deg(values: np.ndarray) -> np.ndarray:
    """Unwrap a heading in degrees over its finite samples (NaN stay NaN)."""
    out = np.asarray(values, dtype=np.float64).copy()
    ok = np.isfinite(out)
    if ok.any():
        out[ok] = np.degrees(np.unwrap(np.radians(out[ok])))
    return out


CRASH_COLOUR = "#e8a0a0"


def phase_spans(flight: FlightEvaluation) -> tuple[tc.Span, ...]:
    """The flight's phases, and its crash window (which belongs to no phase), as shaded spans."""
    spans = [tc.Span(pe.phase.start_s, pe.phase.end_s, svg.PHASE_COLOURS.get(pe.phase.name, "#dddddd"), pe.phase.name)
             for pe in flight.phases]
    crash = flight.flight.crash_window
    if crash is not None:
        spans.append(tc.Span(crash.start_s, max(crash.end_s, crash.start_s + 0.05), CRASH_COLOUR, "crash (not scored)"))
    return tuple(spans)


def mode_segments(spans: Sequence[dict], lo: float = -np.inf, hi: float = np.inf) -> tuple[tc.Segment, ...]:
    """Mode spans (``{name, start_s, end_s}``) as band segments, one colour per mode name (in
    order of first appearance over the whole log, so a mode keeps its colour in every chart)."""
    colours: dict[str, str] = {}
    for s in spans:
        colours.setdefault(s["name"], svg.colour_of(len(colours)))
    return tuple(tc.Segment(s["start_s"], s["end_s"], s["name"], colours[s["name"]]) for s in spans
                 if s["end_s"] > lo and s["start_s"] < hi)


def markers(events: Sequence[dict], lo: float = -np.inf, hi: float = np.inf) -> tuple[tc.Marker, ...]:
    return tuple(tc.Marker(e["time_s"], e["name"]) for e in events if lo <= e["time_s"] <= hi)


def _pair_series(pair, lo: float, hi: float) -> dict | None:
    """Desired, actual, error and |error| % of the phase's mean |actual| of one pair inside the flight."""
    mask = pair.window(lo, hi)
    if not mask.any():
        return None
    t = pair.time_s[mask]
    desired, actual, valid = pair.desired[mask], pair.actual[mask], pair.valid[mask]
    error = np.where(valid, pair.error[mask], np.nan)
    if pair.spec.heading:  # continuous headings: no jumps at 0/360
        desired = unwrap_deg(desired)
        actual = desired - pair.error[mask]
    return {"t": t, "desired": desired, "actual": actual, "error": error, "valid": valid,
            "dt": pair.nominal_dt_s, "unit": pair.spec.unit}


def _percent(flight: FlightEvaluation, axis: str, s: dict) -> np.ndarray | None:
    """|e| / mean |actual| * 100 with each phase's own denominator (the metric's), None if undefined."""
    out = np.full(s["t"].shape, np.nan)
    index = {(pe.phase.name, m.axis): m for pe in flight.phases for m in pe.metrics}
    floor = DEFAULT_METRIC_PARAMETERS.floor(s["unit"])
    any_value = False
    for pe in flight.phases:
        sel = (s["t"] >= pe.phase.start_s) & (s["t"] < pe.phase.end_s) & s["valid"]
        if not sel.any():
            continue
        m = index.get((pe.phase.name, axis))
        denominator = None if m is None else json_safe(m.stats.mean_abs_actual)
        if denominator is None:
            denominator = float(np.mean(np.abs(s["actual"][sel])))
        if denominator > floor:
            out[sel] = np.abs(s["error"][sel]) / denominator * 100.0
            any_value = True
    return out if any_value else None


def _tracking_panel(axis: str, s: dict) -> tc.Panel:
    t1, d = gapped(s["t"], s["desired"], s["dt"])
    t2, a = gapped(s["t"], s["actual"], s["dt"])
    return tc.Panel(f"{AXIS_LABELS.get(axis, axis)} ({s['unit']})",  # the dashed setpoint on top stays visible
                    (tc.Series("actual", t2, a, svg.ACTUAL_COLOUR),
                     tc.Series("desired", t1, d, svg.DESIRED_COLOUR, dash=True, width=1.1)))


def _error(s: dict, name: str, colour: str) -> tc.Series:
    """The tracking error of one pair's series (NaN where excluded, broken at gaps)."""
    t, e = gapped(s["t"], s["error"], s["dt"])
    return tc.Series(name, t, e, colour, width=1.0)


def flight_figures(flight: FlightEvaluation, pairs: dict, *, modes: Sequence[dict] = (),
                   events: Sequence[dict] = ()) -> tuple[list[tc.Figure], list[str]]:
    """The tracking figures of one flight and notes for what is missing."""
    lo, hi = flight.flight.start_s, flight.flight.end_s
    n = flight.index
    group = group_of(n)
    spans = phase_spans(flight)
    marks = markers(events, lo, hi)
    band = mode_segments(modes, lo, hi)
    pos_axes = [a for a in ("x", "y") if a in pairs] + (["z"] if "z" in pairs else (["alt"] if "alt" in pairs else []))
    pos = {a: s for a in pos_axes if (s := _pair_series(pairs[a], lo, hi)) is not None}
    att = {a: s for a in ATTITUDE_AXES if a in pairs and (s := _pair_series(pairs[a], lo, hi)) is not None}
    notes: list[str] = []
    charts: list[tuple[tc.TimeChart, str]] = []

    def chart(key: str, title: str, panels: list[tc.Panel], caption: str) -> None:
        first = not charts
        charts.append((tc.TimeChart(f"f{n}-{key}", group, (lo, hi), tuple(panels), spans, marks,
                                    band if first else (), alt=title), caption))

    if pos:
        chart("pos", f"Flight {n}: desired vs actual position", [_tracking_panel(a, s) for a, s in pos.items()],
              "Desired (dashed) and actual position per axis, phases shaded (after the paper's Fig. 5).")
        err_panels = [tc.Panel(f"{AXIS_LABELS.get(a, a)} error ({s['unit']})", (_error(s, "error", svg.ERROR_COLOUR),),
                               height=90, zero_line=True) for a, s in pos.items()]
        pct = []
        for a, s in pos.items():
            p = _percent(flight, a, s)
            if p is not None:
                t, pp = gapped(s["t"], p, s["dt"])
                pct.append(tc.Series(f"{a} |e| %", t, pp, AXIS_COLOURS.get(a, svg.PERCENT_COLOUR), width=1.0))
        if pct:
            err_panels.append(tc.Panel("|error| / mean |actual| of the phase (%)", tuple(pct), height=90,
                                       zero_line=True))
        chart("poserr", f"Flight {n}: position tracking error", err_panels,
              "Tracking error per axis and |error| as % of the phase's mean |actual| (after the paper's Fig. 6); "
              "excluded samples are gaps. The % is undefined (not drawn) where the mean |actual| is near zero.")
    else:
        notes.append("position figures: the log has no position or altitude desired/actual pair in this flight.")
    if att:
        chart("att", f"Flight {n}: desired vs actual attitude", [_tracking_panel(a, s) for a, s in att.items()],
              "Desired (dashed) and actual attitude, phases shaded.")
        err = [_error(s, f"{a} error", AXIS_COLOURS[a]) for a, s in att.items()]
        chart("atterr", f"Flight {n}: attitude tracking error",
              [tc.Panel("attitude error (deg)", tuple(err), height=130, zero_line=True)],
              "Attitude tracking error of every axis on one axis in degrees (after the paper's Fig. 7).")
    else:
        notes.append("attitude figures: the log has no attitude desired/actual pair in this flight.")
    figures = [tc.draw(c, caption=cap) for c, cap in charts]
    dist = [(a, s) for a, s in list(pos.items()) + list(att.items())]
    if dist:
        figures.append(distributions(flight, dist))
    return figures, notes


def distributions(flight: FlightEvaluation, series: list[tuple[str, dict]]) -> tc.Figure:
    """Histograms of the tracking error per axis, one outline per phase (every valid sample)."""
    panels = []
    for axis, s in series:
        by_phase = {pe.phase.name: s["error"][(s["t"] >= pe.phase.start_s) & (s["t"] < pe.phase.end_s) & s["valid"]]
                    for pe in flight.phases}
        all_e = np.concatenate([v for v in by_phase.values() if v.size] or [np.zeros(0)])
        all_e = all_e[np.isfinite(all_e)]
        lines = []
        if all_e.size:
            lo, hi = np.percentile(all_e, [0.5, 99.5])
            if hi <= lo:
                lo, hi = lo - 1e-6, hi + 1e-6
            bins = np.linspace(lo, hi, 41)
            for name, e in by_phase.items():
                e = e[np.isfinite(e)]
                if e.size:
                    counts, _ = np.histogram(np.clip(e, lo, hi), bins=bins)
                    lines.append(plots.Line(bins, counts / e.size, svg.PHASE_COLOURS.get(name, "#555555"), name,
                                            steps=True, width=1.6))
        panels.append(plots.XYPanel(f"{AXIS_LABELS.get(axis, axis)} error ({s['unit']})", f"error ({s['unit']})",
                                    "fraction", lines=tuple(lines), note="no valid samples"))
    title = f"Flight {flight.index}: error distributions"
    return plots.small_multiples(panels, alt=title, ncols=3, panel_height=170,
                                 caption="Distribution of the tracking error per phase (every valid sample; "
                                         "the outer 0.5 % on each side are counted in the end bins).")


def timeline_chart(*, t_range: tuple[float, float], modes: Sequence[dict], events: Sequence[dict],
                   phases: Sequence[dict], armed: Sequence[tuple[float, float]], height: dict | None,
                   flags: Sequence[tc.Marker] = ()) -> tc.Figure:
    """The whole log: mode band with its legend, armed intervals, phases, events over the height."""
    spans = tuple(tc.Span(p["start_s"], p["end_s"], svg.PHASE_COLOURS.get(p["name"], CRASH_COLOUR),
                          p.get("label", p["name"])) for p in phases)
    if height is not None and len(height["t"]):
        panel = tc.Panel(height["label"], (tc.Series("height", height["t"], height["y"], svg.ACTUAL_COLOUR),),
                         height=150)
    else:
        panel = tc.Panel("height (m)", (), height=90, note="no height signal in this log")
    chart = tc.TimeChart("timeline", "log", t_range, (panel,), spans, markers(events) + tuple(flags),
                         mode_segments(modes), tuple(armed), alt="Timeline: flight modes, arming, events and phases")
    return tc.draw(chart, caption="Flight modes (band, legend below it), armed intervals (red strip), events "
                                  "(dotted) and the phases takeoff / flight / land (shaded) over the height.")
