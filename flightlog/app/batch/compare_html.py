"""The comparison as one offline HTML page: context (pure) + render (templates/compare.html).

Box plots are inline SVG drawn from numbers computed here (no scripts, no network, printable);
every text that comes from logs or the database is escaped by the template (autoescape on).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from flightlog import __version__
from flightlog.app import numfmt
from flightlog.app.batch.compare_text import design_text, finding_text, interval_text, n_tested, p_adjusted_text
from flightlog.app.batch.comparison import cells_of, shown_param_differences
from flightlog.app.report.render import environment
from flightlog.app.report.svg import Scale, tick_label

PAGE = "compare.html"
#: box-plot geometry in SVG user units
PLOT_WIDTH = 720
LABEL_WIDTH = 230
ROW_HEIGHT = 22
AXIS_HEIGHT = 28
PALETTE = ("#1f6fb4", "#d9822b", "#2e7d32", "#8e44ad", "#b3261e", "#00838f", "#6d4c41", "#546e7a",
           "#c2185b", "#827717", "#283593", "#ef6c00")


#: a value range this many times wider than the boxes and whiskers shows them clipped to these
#: (values beyond are marked at the edge with their number); a positive range spanning more than
#: LOG_RATIO from its smallest to its largest box value is drawn on a log axis instead
CLIP_FACTOR = 3.0
LOG_RATIO = 30.0


def _finite(v: Any) -> bool:
    return numfmt.finite(v) is not None


def _axis(rows: list[dict]) -> tuple[float, float, str]:
    """``(lo, hi, kind)`` of a cell's value axis; kind is ``linear``, ``clipped`` (to the boxes and
    whiskers, an outlier lies far beyond) or ``log`` (positive values spread over decades).

    The median's confidence interval does not widen a clipped axis: with few replicates it reaches
    the extreme values, and is then drawn to the edge (its numbers are in the table)."""
    core = [v for r in rows for k in ("whisker_low", "whisker_high", "q1", "q3", "median")
            if _finite(v := r["metric"][k])]
    full = core + [v for r in rows for v in (r["metric"]["min"], r["metric"]["max"], *r["metric"]["values"],
                                             *r["metric"]["outliers"]) if _finite(v)]
    if not full:
        return 0.0, 1.0, "linear"
    lo, hi, kind = min(full), max(full), "linear"
    if core:
        c_lo, c_hi = min(core), max(core)
        c_span = (c_hi - c_lo) or abs(c_hi) or 1.0
        if hi - lo > CLIP_FACTOR * c_span and (lo < c_lo - 1e-12 * c_span or hi > c_hi + 1e-12 * c_span):
            lo, hi, kind = c_lo, c_hi, "clipped"
        elif c_lo > 0 and c_hi / c_lo > LOG_RATIO and lo > 0:
            kind = "log"
    if kind != "log" and lo >= 0 and lo < 0.25 * hi:
        lo = 0.0
    if hi <= lo:
        hi = lo + (abs(lo) or 1.0)
    return lo, hi, kind


def box_plot(rows: list[dict]) -> dict:
    """Geometry of one cell's horizontal box plot; ``rows`` are (key, colour, metric summary).
    The box, whiskers, median and its interval describe the per-replicate values; every flight's
    value is a dot under them. An outlier far beyond every box does not squash them: the axis is
    clipped (``axis`` = ``"clipped"``; values beyond are drawn at the edge, listed in ``beyond``)
    or logarithmic (``"log"``) when positive values spread over decades."""
    lo, hi, kind = _axis(rows)
    inner = PLOT_WIDTH - LABEL_WIDTH - 16
    log = kind == "log"
    if log:
        pad = 0.04 * (math.log10(hi) - math.log10(lo))
        lo_ax, hi_ax = 10 ** (math.log10(lo) - pad), 10 ** (math.log10(hi) + pad)
    else:
        pad = 0.04 * (hi - lo)
        lo_ax, hi_ax = lo - (pad if lo != 0 else 0), hi + pad
    scale = Scale(lo_ax, hi_ax, LABEL_WIDTH, LABEL_WIDTH + inner, log=log)

    def x(v: float) -> float:
        return round(min(max(scale(v), LABEL_WIDTH), LABEL_WIDTH + inner), 2)

    boxes = []
    beyond_count = 0
    for i, r in enumerate(rows):
        m = r["metric"]
        y = AXIS_HEIGHT // 2 + i * ROW_HEIGHT
        box = {"key": r["key"], "colour": r["colour"], "y": y, "mid": y + ROW_HEIGHT / 2, "n": m["n_units"],
               "median": m["median"], "ci_low": m["ci_low"], "ci_high": m["ci_high"], "empty": not m["n_units"],
               "beyond": []}
        if m["n_units"]:
            box.update(x_q1=x(m["q1"]), x_q3=x(m["q3"]), x_med=x(m["median"]), x_wlo=x(m["whisker_low"]),
                       x_whi=x(m["whisker_high"]),
                       x_cilo=x(m["ci_low"]) if _finite(m["ci_low"]) else None,
                       x_cihi=x(m["ci_high"]) if _finite(m["ci_high"]) else None,
                       outliers=[x(v) for v in m["outliers"] if lo_ax <= v <= hi_ax],
                       flights=[x(v) for v in m["values"] if _finite(v) and lo_ax <= v <= hi_ax])
            out_of_axis = sorted({v for v in (*m["outliers"], *m["values"]) if _finite(v) and not lo_ax <= v <= hi_ax})
            for side, vals in (("high", [v for v in out_of_axis if v > hi_ax]), ("low", [v for v in out_of_axis if v < lo_ax])):
                if vals:
                    extreme = vals[-1] if side == "high" else vals[0]
                    label = (f"{len(vals)} beyond: " if len(vals) > 1 else "") + numfmt.number(extreme, 3)
                    box["beyond"].append({"side": side, "x": LABEL_WIDTH + inner if side == "high" else LABEL_WIDTH,
                                          "label": label, "values": vals})
                    beyond_count += len(vals)
        boxes.append(box)
    height = AXIS_HEIGHT // 2 + len(rows) * ROW_HEIGHT + AXIS_HEIGHT
    step = scale.step(5)
    ticks = [{"x": x(t), "label": tick_label(t, step)} for t in scale.ticks(5)]
    note = ""
    if kind == "clipped":
        note = (f"axis clipped to the boxes and whiskers: {beyond_count} value{'s' if beyond_count != 1 else ''} far "
                f"beyond {'is' if beyond_count == 1 else 'are'} marked at the edge with {'its' if beyond_count == 1 else 'the extreme'} number")
    elif kind == "log":
        note = "logarithmic axis: the values spread over decades"
    return {"width": PLOT_WIDTH, "height": height, "axis_y": height - AXIS_HEIGHT + 4, "x0": LABEL_WIDTH,
            "x1": PLOT_WIDTH - 16, "ticks": ticks, "boxes": boxes, "label_x": LABEL_WIDTH - 8, "axis": kind,
            "axis_note": note}


def report_href(path: str | None) -> str | None:
    """A link to a report file that can only be a ``file:`` URL: the absolute path, percent-encoded.

    The path comes from the file system (a folder may be named ``javascript:alert(1)``), so it is
    never used as a URL by itself; None when there is no report.
    """
    if not path:
        return None
    return Path(os.path.abspath(path)).as_uri()


def build_context(document: dict, *, title: str = "Controller comparison") -> dict:
    """Everything compare.html shows, from a comparison document (schema flightlog.compare/2)."""
    colours = {g["key"]: PALETTE[i % len(PALETTE)] for i, g in enumerate(document["groups"])}
    tests = {(t["group"], t["phase"], t["axis"], t["quantity"]): t for t in document["tests"]}
    cells = []
    for phase, axis, quantity, unit in cells_of(document):
        rows, table = [], []
        for g in document["groups"]:
            m = next((m for m in g["metrics"] if (m["phase"], m["axis"], m["quantity"]) == (phase, axis, quantity)),
                     None)
            if m is None or not m["n_units"]:
                continue
            rows.append({"key": g["key"], "colour": colours[g["key"]], "metric": m})
            t = tests.get((g["key"], phase, axis, quantity))
            table.append({"key": g["key"], "baseline": g["baseline"], "metric": m, "test": t,
                          "ci_text": interval_text(m["ci_low"], m["ci_high"]),
                          "design_text": design_text(t) if t else "\u2014",
                          "difference_ci_text": interval_text(t["difference_ci_low"], t["difference_ci_high"]) if t else "",
                          "p_text": numfmt.p_value(t["p_value"]) if t else "\u2014",
                          "p_adj_text": p_adjusted_text(t) if t else "\u2014"})
        cells.append({"id": f"cell-{len(cells)}", "phase": phase, "axis": axis, "quantity": quantity, "unit": unit,
                      "plot": box_plot(rows), "rows": table})
    keys = [g["key"] for g in document["groups"]]
    diffs = document["param_differences"]
    shown = shown_param_differences(diffs)
    return {
        "generator": f"flightlog {__version__}",
        "title": title,
        "document": document,
        "by": document["by"],
        "statistic": document["statistic"],
        "baseline": document["baseline"],
        "groups": [dict(g, colour=colours[g["key"]], logs=[dict(log, report_href=report_href(log.get("report")))
                                                           for log in g.get("logs", [])])
                   for g in document["groups"]],
        "cells": cells,
        "significant": [dict(t, p_adj_text=numfmt.p_value(t["p_adjusted"]), design_text=design_text(t),
                             difference_ci_text=interval_text(t["difference_ci_low"], t["difference_ci_high"]),
                             sentence=finding_text(t))
                        for t in document.get("significant", [])],
        "n_tested": n_tested(document),
        "param_keys": keys,
        "param_rows": [{"name": d["name"], "per_group": [d["values"].get(k) for k in keys]} for d in shown],
        "param_more": len(diffs) - len(shown),
        "replay_gains": document.get("replay_gains", {}),
        "failures": document["failures"],
        "method": document.get("method", {}),
        "notes": document.get("notes", []),
        "excluded_logs": document.get("excluded_logs", []),
        "confidence_text": f"{(document.get('method') or {}).get('confidence', 0.95):.0%}",
    }


def render(context: dict) -> str:
    """The comparison page as one self-contained HTML string."""
    return environment().get_template(PAGE).render(**context)
