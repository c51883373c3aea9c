"""The HTML report an engineer reads after every flight.

Two steps, as everywhere in flightlog: :func:`build_context` (pure: log + analysis in, plain
data and inline figures out) and :func:`render` (jinja2 templates from the ``templates``
package, autoescaped). :func:`make_report` runs the analysis and both steps;
:func:`write_report` also writes the HTML and the JSON document beside it.

    >>> from flightlog.app.report import write_report
    >>> write_report("flight.bin", "flight.html")          # doctest: +SKIP
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from flightlog.evaluation.verdict import DEFAULT_THRESHOLDS, VerdictThresholds
from flightlog.jsonout import dumps
from flightlog.log import FlightLog
from flightlog.reader import read
from flightlog.app.report.analysis import ReportInputs, analyse, parse_replay_list
from flightlog.app.report.context import build_context
from flightlog.app.report.render import render

__all__ = ["Report", "ReportInputs", "analyse", "build_context", "render", "make_report", "write_report",
           "parse_replay_list", "json_path_for"]


@dataclass(frozen=True)
class Report:
    """A rendered report: the page and the JSON document with every number on it."""

    html: str
    document: dict


def make_report(log: FlightLog, *, phases_spec: str | None = None, replay: Sequence[str] = (),
                vehicle_file: str | None = None, disturbance: str | None = None, figures: bool = True,
                max_figure_flights: int | None = None, thresholds: VerdictThresholds = DEFAULT_THRESHOLDS,
                progress: Callable[[str], None] | None = None, steps_against: FlightLog | None = None) -> Report:
    """Analyse ``log`` and render its report (no file is written).

    ``max_figure_flights`` limits per-flight figures to the longest flights (default
    :data:`flightlog.app.report.context.MAX_FIGURE_FLIGHTS`); ``thresholds`` are the verdict's;
    ``steps_against`` is another log whose rate-loop step responses are drawn beside this one's.
    The document is the ``flightlog.metrics/1`` dict with the ``flightlog.analysis/1`` document
    (verdict first) under ``"analysis"``; with ``replay`` it also has a ``"replay"`` key holding
    the replay document.
    """
    inputs = analyse(log, phases_spec=phases_spec, replay=replay, vehicle_file=vehicle_file,
                     disturbance=disturbance, thresholds=thresholds, progress=progress,
                     steps_against=steps_against)
    extra = {} if max_figure_flights is None else {"max_figure_flights": max_figure_flights}
    context = build_context(log, inputs, figures=figures, progress=progress, **extra)
    if progress is not None:
        progress("render")
    html = render(context)
    return Report(html=html, document=inputs.document())


def json_path_for(html_path: str | os.PathLike) -> Path:
    """``out/flight.html`` -> ``out/flight.json``."""
    return Path(html_path).with_suffix(".json")


def write_report(log: FlightLog | str | os.PathLike, html_path: str | os.PathLike, **kwargs) -> tuple[Path, Path]:
    """Write the report of ``log`` (a FlightLog or a path) to ``html_path`` and its JSON beside it.

    Keyword arguments go to :func:`make_report`. Returns ``(html_path, json_path)``.
    """
    if not isinstance(log, FlightLog):
        log = read(log)
    report = make_report(log, **kwargs)
    html_path = Path(html_path)
    html_path.parent.mkdir(parents=True, exist_ok=True)
    json_path = json_path_for(html_path)
    html_path.write_text(report.html, encoding="utf-8")
    json_path.write_text(dumps(report.document) + "\n", encoding="utf-8")
    return html_path, json_path
