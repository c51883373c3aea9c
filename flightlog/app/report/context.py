"""Build the report's template context: a pure function of a log and its analysis.

:func:`build_context` reads nothing and writes nothing: it takes the
:class:`~flightlog.log.FlightLog` and the :class:`~flightlog.app.report.analysis.ReportInputs`
(metrics document, signal pairs, responses, replay) and returns plain dicts, lists and
:class:`~flightlog.app.report.timechart.Figure` objects (inline SVG) for ``templates/report.html``.

Every number in the tables is taken unchanged from the typed evaluation that also gives the JSON
document (the template shows it rounded and keeps the exact value in a ``data-value``
attribute), so the page and the JSON always agree; a value the JSON writes as null (NaN) is
None here. Figures plot decimated series (:mod:`flightlog.app.report.decimate`).
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from flightlog import __version__
from flightlog.app import numfmt
from flightlog.app.report import flightfigures as ff
from flightlog.app.report import (logsections, motorsection, replaysection, responses, stepsection, verdictsection,
                                  vibesection)
from flightlog.app.report.analysis import ReportInputs
from flightlog.evaluation import phases
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.metrics import AxisMetrics
from flightlog.evaluation.signals import AXIS_LABELS, CANDIDATES, is_mavlink
from flightlog.jsonout import json_safe
from flightlog.log import FlightLog

#: Tables I-III of the paper: key, title, axes (first group found wins), unit
PAPER_TABLES: tuple[tuple[str, str, tuple[tuple[str, ...], ...], str], ...] = (
    ("table1", "Table I: horizontal position tracking (x north, y east)", (("x", "y"),), "m"),
    ("table2", "Table II: height tracking", (("z",), ("alt",)), "m"),
    ("table3", "Table III: attitude tracking", (("pitch", "roll", "yaw"),), "deg"),
)


#: report sections and the axes each needs (for the data-sufficiency notes)
SECTION_NEEDS: tuple[tuple[str, tuple[str, ...], str], ...] = (
    ("Table I (horizontal position)", ("x", "y"), "all"),
    ("Table II (height)", ("z", "alt"), "any"),
    ("Table III (attitude)", ("roll", "pitch", "yaw"), "all"),
    ("Rate tracking", ("roll_rate", "pitch_rate", "yaw_rate"), "all"),
    ("Velocity tracking", ("vx", "vy", "vz", "climb"), "any"),
)

#: per-flight figures are drawn for at most this many flights (the longest); tables for all
MAX_FIGURE_FLIGHTS = 4


def _say(progress: Callable[[str], None] | None, stage: str) -> None:
    if progress is not None:
        progress(stage)


# --------------------------------------------------------------------------- sufficiency


def needs_text(axis: str, log_format: str = "dataflash") -> str:
    """``"PSCN.TPN vs PSCN.PN, or PSC.TPX vs PSC.PX, ..."``: the pairs that would give ``axis``."""
    specs = [s for s in CANDIDATES.get(axis, ()) if is_mavlink(s.desired_message) == (log_format == "tlog")]
    specs = specs or list(CANDIDATES.get(axis, ()))
    return ", or ".join(dict.fromkeys(f"{s.desired} vs {s.actual}" for s in specs))


def sufficiency_section(rows: Sequence, log: FlightLog | None = None) -> dict:
    """Rows per axis plus, per report section, what is missing."""
    table = [r.to_dict() if hasattr(r, "to_dict") else dict(r) for r in rows]
    by_axis = {r["axis"]: r for r in table}
    sections = []
    for title, axes, rule in SECTION_NEEDS:
        have = [a for a in axes if by_axis.get(a, {}).get("present")]
        missing_axes = [a for a in axes if a in by_axis and not by_axis[a]["present"]]
        ok = bool(have) if rule == "any" else not missing_axes
        text = None
        if not ok:
            fmt = log.source.format if log is not None else "dataflash"
            wants = "; ".join(f"{AXIS_LABELS.get(a, a)} needs {needs_text(a, fmt)}" for a in missing_axes)
            text = f"the log has no {', '.join(AXIS_LABELS.get(a, a) for a in missing_axes)} pair ({wants})."
        sections.append({"title": title, "missing": text})
    if log is not None:
        if not log.modes and not log.events:
            sections.append({"title": "Timeline", "missing": "the log has no MODE / EV records (or HEARTBEAT "
                                                             "mode changes), so the timeline shows no modes or events."})
        if not log.arming:
            sections.append({"title": "Flights", "missing": "the log has no arming records (ARM, EV 10/11, HEARTBEAT "
                                                            "armed bit): flights are the airborne intervals."})
        if not log.params:
            sections.append({"title": "Controller gains", "missing": "the log has no PARM / PARAM_VALUE records."})
    note = None
    if not table:
        note = "no desired/actual pairs could be looked up for this log."
    elif not any(r["present"] for r in table):
        note = "this log holds no desired/actual pair at all, so no tracking metrics can be computed."
    return {"rows": table, "sections": sections, "note": note}


# --------------------------------------------------------------------------- tables


def _metric_index(flight: FlightEvaluation) -> dict[tuple[str, str], AxisMetrics]:
    return {(pe.phase.name, m.axis): m for pe in flight.phases for m in pe.metrics}


#: tables that do not apply to a vehicle type: key -> reason
NOT_APPLICABLE = {
    "rover": {"table2": "height tracking does not apply to a ground vehicle."},
    "boat": {"table2": "height tracking does not apply to a boat."},
}


def paper_tables(flight: FlightEvaluation, vehicle: str = "copter", log_format: str = "dataflash") -> list[dict]:
    """Tables I-III for one evaluated flight: rows (phase, axis)."""
    index = _metric_index(flight)
    axes_in_doc = {axis for (_, axis) in index}
    out = []
    skip = NOT_APPLICABLE.get(vehicle, {})
    for key, title, groups, unit in PAPER_TABLES:
        if key in skip:
            out.append({"key": key, "title": f"{title}, flight {flight.index}", "unit": unit, "rows": [],
                        "note": skip[key]})
            continue
        axes = next((g for g in groups if any(a in axes_in_doc for a in g)), groups[0])
        rows = []
        for pe in flight.phases:
            for axis in axes:
                m = index.get((pe.phase.name, axis))
                if m is None:
                    continue
                rows.append({"flight": flight.index, "phase": pe.phase.name, "axis": axis,
                             "axis_label": AXIS_LABELS.get(axis, axis), "unit": m.unit,
                             "mean_abs_error": json_safe(m.stats.mean_abs_error), "std_error": json_safe(m.stats.std_error),
                             "percent_of_mean_actual": json_safe(m.stats.percent_of_mean_actual),
                             "n": json_safe(m.n), "coverage": json_safe(m.coverage)})
        note = None
        if not rows:
            wanted = [a for g in groups for a in g]
            needs = "; ".join(f"{AXIS_LABELS.get(a, a)}: {needs_text(a, log_format)}" for a in wanted)
            note = (f"this log has no {' / '.join(AXIS_LABELS.get(a, a) for a in groups[0])} "
                    f"desired/actual pair" + (f" (needs {needs})." if needs else "."))
        elif all(not r["n"] for r in rows):
            note = ("the pair is logged but has no valid samples in this flight "
                    "(see the excluded windows in the extended metrics).")
        elif any(a not in axes_in_doc for a in axes):
            missing = [AXIS_LABELS.get(a, a) for a in axes if a not in axes_in_doc]
            note = f"{', '.join(missing)} not logged."
        if groups[0] != axes and rows:
            note = (note + " " if note else "") + (f"No {' / '.join(groups[0])} pair; using "
                                                   f"{', '.join(AXIS_LABELS.get(a, a) for a in axes)}.")
        held = _withheld_notes(flight, axes, index)
        if held and rows:
            note = (note + " " if note else "") + held
        out.append({"key": key, "title": f"{title}, flight {flight.index}", "unit": rows[0]["unit"] if rows else unit,
                    "rows": rows, "note": note})
    return out


def _withheld_notes(flight: FlightEvaluation, axes, index: dict) -> str:
    """Why cells of these axes are empty although they have samples: the pair cannot support a
    metric (``withheld``), or the % would measure noise (``percent_withheld``)."""
    whys: dict[str, list[str]] = {}
    for pe in flight.phases:
        for axis in axes:
            m = index.get((pe.phase.name, axis))
            if m is None:
                continue
            label = AXIS_LABELS.get(axis, axis)
            if m.withheld:
                whys.setdefault(f"{label}: no number: {m.withheld}", []).append(pe.phase.name)
            elif m.percent_withheld:
                whys.setdefault(f"{label} %: not given: {m.percent_withheld.split(': ', 1)[-1]}", []).append(
                    pe.phase.name)
    return " ".join(f"{why} ({', '.join(phases)})." for why, phases in whys.items())


def key_results(flights: Sequence[FlightEvaluation]) -> dict:
    """Mean |e| in the ``flight`` phase per flight for the paper's axes (the summary's at-a-glance table)."""
    axes: list[str] = []
    for f in flights:
        for (_, axis) in _metric_index(f):
            if axis in ("x", "y", "z", "alt", "roll", "pitch", "yaw") and axis not in axes:
                axes.append(axis)
    if "z" in axes and "alt" in axes:
        axes.remove("alt")
    order = ("x", "y", "z", "alt", "roll", "pitch", "yaw")
    axes.sort(key=order.index)
    units: dict[str, str] = {}
    rows = []
    for f in flights:
        index = _metric_index(f)
        cells = []
        for axis in axes:
            m = index.get(("flight", axis))
            if m is not None:
                units.setdefault(axis, m.unit)
            cells.append(None if m is None else json_safe(m.stats.mean_abs_error))
        rows.append({"index": f.index, "cells": cells})
    header = [{"label": AXIS_LABELS.get(a, a), "unit": units.get(a, "")} for a in axes]
    return {"header": header, "rows": rows}


def extended_rows(flight: FlightEvaluation) -> list[dict]:
    """Every metric of every phase of one flight (the extended table)."""
    rows = []
    for pe in flight.phases:
        for m in pe.metrics:
            excluded_s = float(sum(max(0.0, iv.end_s - iv.start_s) for iv in m.excluded))
            st = m.stats
            rows.append({"phase": pe.phase.name, "axis": AXIS_LABELS.get(m.axis, m.axis), "unit": m.unit,
                         "n": json_safe(m.n), "coverage": json_safe(m.coverage),
                         "mean_abs_error": json_safe(st.mean_abs_error), "std_error": json_safe(st.std_error),
                         "percent_of_mean_actual": json_safe(st.percent_of_mean_actual), "bias": json_safe(st.bias),
                         "rmse": json_safe(st.rmse), "max_abs_error": json_safe(st.max_abs_error),
                         "p95_abs_error": json_safe(st.p95_abs_error), "excluded_s": excluded_s,
                         "pair": f"{m.desired} vs {m.actual}"})
    return rows


# --------------------------------------------------------------------------- responses


def response_section(flight: FlightEvaluation, pairs: dict, draw: bool) -> dict:
    """Step-response and bandwidth rows of one flight (numbers from its typed responses)."""
    return responses.section(flight, pairs, draw, AXIS_LABELS)


# --------------------------------------------------------------------------- timeline


def timeline_section(log: FlightLog, flights: Sequence[FlightEvaluation], pairs: dict, figures: bool) -> dict:
    spans = logsections.mode_spans(log)
    events = [{"time_s": e.time_s, "name": e.name, "id": e.id} for e in log.events]
    phases = [{"name": pe.phase.name, "start_s": pe.phase.start_s, "end_s": pe.phase.end_s}
              for f in flights for pe in f.phases]
    phases += [{"name": "crash", "label": "crash (not scored)", "start_s": f.flight.crash_window.start_s,
                "end_s": max(f.flight.crash_window.end_s, f.flight.crash_window.start_s + 0.05)}
               for f in flights if f.flight.crash_window is not None]
    armed = [(f.flight.start_s, f.flight.end_s) for f in flights]
    rows = sorted(
        [{"time_s": s["start_s"], "kind": "mode", "name": s["name"], "detail": s["reason"]} for s in spans]
        + [{"time_s": e["time_s"], "kind": "event", "name": e["name"], "detail": f"EV {e['id']}"} for e in events]
        + [{"time_s": a.time_s, "kind": "arming", "name": "armed" if a.armed else "disarmed", "detail": a.source}
           for a in log.arming],
        key=lambda r: r["time_s"])
    lo, hi = log.time_range_s
    note = None
    if not spans and not events and not flights:
        note = "the log has no flight modes, events or arming records to place on a timeline."
    image = None
    if figures and math.isfinite(lo):
        image = ff.timeline_chart(t_range=(lo, hi), modes=spans, events=events, phases=phases, armed=armed,
                                  height=_height_series(log, pairs))
    return {"figure": image, "note": note, "modes": spans, "events": events, "rows": rows}


def _height_series(log: FlightLog, pairs: dict) -> dict | None:
    """The height the timeline draws: the z / altitude pair's actual, else the segmentation's track."""
    for axis in ("z", "alt"):
        if axis in pairs and pairs[axis].time_s.size:
            p = pairs[axis]
            t, y = ff.gapped(p.time_s, p.actual, p.nominal_dt_s)
            return {"t": t, "y": y, "label": f"height (m, {p.spec.actual})"}
    track = _height_track(log)
    if track is not None:
        return {"t": np.asarray(track.time_s, dtype=np.float64), "y": np.asarray(track.height_m, dtype=np.float64),
                "label": f"height (m, {track.source})"}
    return None


def _height_track(log: FlightLog):
    return phases.height_track(log)


# --------------------------------------------------------------------------- replay


def replay_section(inputs: ReportInputs, flights: Sequence[FlightEvaluation], figures: bool) -> dict:
    return replaysection.section(inputs, flights, figures)


# --------------------------------------------------------------------------- main


def build_context(log: FlightLog, inputs: ReportInputs, *, figures: bool = True,
                  max_figure_flights: int = MAX_FIGURE_FLIGHTS,
                  progress: Callable[[str], None] | None = None) -> dict:
    """The template context of the report on ``log`` (pure: no I/O).

    Parameters
    ----------
    log : FlightLog
    inputs : ReportInputs
        From :func:`flightlog.app.report.analysis.analyse` (or built by hand in tests).
    figures : bool
        Draw the figures (False gives a tables-only page, e.g. for quick tests).
    max_figure_flights : int
        Per-flight figures for at most this many flights (the longest); every flight gets tables.
    progress : callable, optional
        Called with a stage name as the work proceeds.
    """
    ev = inputs.evaluation
    ev_flights = list(ev.flights)
    suff = sufficiency_section(inputs.sufficiency, log)
    _say(progress, "timeline")
    timeline = timeline_section(log, ev_flights, inputs.pairs, figures)
    ranked = sorted(ev_flights, key=lambda f: f.flight.end_s - f.flight.start_s, reverse=True)
    with_figures = {f.index for f in ranked[:max_figure_flights]} if figures else set()
    flights = []
    for f in ev_flights:
        _say(progress, f"flight {f.index}")
        figs, fig_notes = ([], [])
        if f.index in with_figures:
            figs, fig_notes = ff.flight_figures(f, inputs.pairs, modes=timeline["modes"],
                                                   events=timeline["events"])
        elif figures:
            fig_notes = [f"figures are drawn for the {max_figure_flights} longest flights only; "
                         "this flight has tables only."]
        start_s, end_s = f.flight.start_s, f.flight.end_s
        flights.append({
            "index": f.index, "start_s": start_s, "end_s": end_s,
            "duration": numfmt.duration(end_s - start_s),
            "phases": [{"name": pe.phase.name, "start_s": pe.phase.start_s, "end_s": pe.phase.end_s,
                        "source": pe.phase.source, "reason": pe.phase.reason} for pe in f.phases],
            "paper_tables": paper_tables(f, log.vehicle, log.source.format),
            "extended": extended_rows(f),
            "figures": figs, "figure_notes": fig_notes,
            "response": response_section(f, inputs.pairs, f.index in with_figures),
        })
    analysis = inputs.analysis
    _say(progress, "vibration, motors, step response")
    vibration = vibesection.section(analysis, ev_flights, with_figures)
    motors = motorsection.section(analysis, ev_flights, with_figures, log)
    steps = stepsection.section(analysis.step_response if analysis is not None else None, figures,
                                baseline=inputs.step_baseline)
    _say(progress, "replay")
    replay = replay_section(inputs, ev_flights, figures)
    analysis_issues = [i.to_dict() for i in ev.issues] + [{"kind": "report", "message": n} for n in inputs.notes]
    toc = [{"id": "verdict", "title": "Verdict"}, {"id": "summary", "title": "Summary"},
           {"id": "sufficiency", "title": "Data"}, {"id": "timeline", "title": "Timeline"}]
    toc += [{"id": f"flight-{f['index']}", "title": f"Flight {f['index']}"} for f in flights]
    toc += [{"id": "vibration", "title": "Vibration"}, {"id": "motors", "title": "Motors & power"},
            {"id": "steps", "title": "Rate steps"}]
    if replay["requested"]:
        toc.append({"id": "replay", "title": "Replay"})
    toc += [{"id": "params", "title": "Parameters"}, {"id": "issues", "title": "Issues"},
            {"id": "texts", "title": "Messages"}]
    flights_table = [{"index": f["index"], "start_s": f["start_s"], "end_s": f["end_s"], "duration": f["duration"],
                      "phases": f["phases"]} for f in flights]
    return {
        "generator": f"flightlog {__version__}",
        "verdict": verdictsection.section(analysis.verdict if analysis is not None else None, ev_flights),
        "summary": logsections.summary_section(log, [(f["start_s"], f["end_s"]) for f in flights], inputs.sha256),
        "flights_table": flights_table,
        "key_results": key_results(ev_flights),
        "flights_notes": [],
        "sufficiency": suff,
        "timeline": timeline,
        "flights": flights,
        "no_flights_note": "no flight (arm to disarm, or airborne interval) was found in this log, so there "
                           "are no per-phase tables.",
        "vibration": vibration,
        "motors": motors,
        "steps": steps,
        "replay": replay,
        "params": logsections.parameters_section(log, analysis.parameters if analysis is not None else None),
        "issues": logsections.issues_section(log, analysis_issues),
        "texts": logsections.texts_section(log),
        "toc": toc,
    }
