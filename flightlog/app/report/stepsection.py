"""The rate-loop step response by Wiener deconvolution: per axis the mean response of each parameter
set with its 95 % bootstrap band, the metrics with their intervals, and "not enough data" with
the reason where the log cannot support it.

Numbers come from the typed :class:`~flightlog.evaluation.stepresponse.StepResponses` (the JSON's
``analysis.step_response``). Parameter sets of one axis are drawn on one plot; two consecutive
sets are also compared metric by metric (:func:`~flightlog.evaluation.stepresponse.compare_step_responses`).
With a baseline (another log's responses, ``flightlog report --steps-against OTHER``) its usable
sets are drawn dashed on the same plots and its first set is compared with this log's first.
"""

from __future__ import annotations

from flightlog.app.report import plots, svg
from flightlog.evaluation.signals import AXIS_LABELS
from flightlog.evaluation.stepresponse import METRICS, StepResponses, compare_step_responses

METRIC_LABELS = {"rise_time_s": ("rise time", "s"), "overshoot_pct": ("overshoot", "%"),
                 "settling_time_s": ("settling time", "s"), "latency_s": ("latency (50 %)", "s"),
                 "final": ("steady state", "")}


def _metrics(group) -> list[dict]:
    out = []
    for name in METRICS:
        m = group.metrics.get(name)
        label, unit = METRIC_LABELS.get(name, (name, ""))
        out.append({"name": name, "label": label, "unit": unit, "value": None if m is None else m.value,
                    "low": None if m is None else m.low, "high": None if m is None else m.high,
                    "window_std": None if m is None else m.window_std})
    return out


def _group_row(g) -> dict:
    where = "all flights" if g.flight is None else f"flight {g.flight}"
    return {"where": where, "phase": g.phase, "parameter_set": g.parameter_set, "parameter_label": g.parameter_label,
            "available": g.available, "note": g.note, "n_windows": g.n_windows, "n_low_input": g.n_low_input,
            "n_low_coherence": g.n_low_coherence, "mean_coherence": g.mean_coherence, "metrics": _metrics(g)}


def _comparison(a, b, label_a: str, label_b: str, title: str = "Parameter sets compared") -> dict:
    c = compare_step_responses(a, b, label_a=label_a, label_b=label_b)
    return {"title": title, "a": c.label_a, "b": c.label_b, "note": c.note,
            "metrics": [{"label": METRIC_LABELS.get(m.name, (m.name, ""))[0],
                         "unit": METRIC_LABELS.get(m.name, (m.name, ""))[1], "a": m.a, "b": m.b,
                         "difference": m.difference, "low": m.low, "high": m.high,
                         "differs": m.differs} for m in c.metrics]}


def _usable(axis_response) -> list:
    return [g for g in axis_response.groups if g.phase == "all" and g.available]


def section(responses: StepResponses | None, draw: bool, baseline=None) -> dict:
    """Template data: one entry per rate axis, and one figure with a panel per axis.

    ``baseline`` : :class:`~flightlog.app.report.analysis.StepBaseline` or None -- another log's
    responses, drawn dashed and compared (``b - a`` with the other log as ``a``).
    """
    if responses is None:
        return {"available": False, "axes": [], "figure": None, "params": {}, "baseline": None}
    other_axes = {a.axis: a for a in baseline.responses.axes} if baseline is not None else {}
    axes, panels = [], []
    for ax in responses.axes:
        label = AXIS_LABELS.get(ax.axis, ax.axis)
        overall = [g for g in ax.groups if g.phase == "all"]
        rows = [_group_row(g) for g in overall] + [_group_row(g) for g in ax.groups if g.phase != "all"]
        usable = [g for g in overall if g.available]
        comparisons = [_comparison(a, b, a.parameter_label, b.parameter_label) for a, b in zip(usable, usable[1:])]
        other = _usable(other_axes[ax.axis]) if ax.axis in other_axes else []
        baseline_note = ""
        if baseline is not None and not other:
            reason = other_axes[ax.axis].reason if ax.axis in other_axes else "no such axis"
            baseline_note = f"{baseline.name}: no step response on this axis ({reason or 'no usable window'})"
        if usable and other:
            comparisons.insert(0, _comparison(other[0], usable[0], f"{baseline.name}: {other[0].parameter_label}",
                                              f"this log: {usable[0].parameter_label}", "Logs compared"))
        axes.append({"axis": ax.axis, "label": label, "available": ax.available, "reason": ax.reason,
                     "source": ax.source, "rate_hz": ax.rate_hz, "n_windows": ax.n_windows, "groups": rows,
                     "comparisons": comparisons, "baseline_note": baseline_note})
        lines, bands = [], []
        for k, g in enumerate(usable):
            colour = svg.colour_of(k)
            name = g.parameter_label if len(usable) > 1 else f"mean of {g.n_windows} windows"
            bands.append(plots.Band(g.time_s, g.step_low, g.step_high, colour, "95 % bootstrap band" if k == 0 else ""))
            lines.append(plots.Line(g.time_s, g.step, colour, name, width=1.8))
        for k, g in enumerate(other):
            lines.append(plots.Line(g.time_s, g.step, svg.colour_of(len(usable) + k),
                                    f"{baseline.name}: {g.parameter_label}", dash=True, width=1.8))
        panels.append(plots.XYPanel(f"{label} ({ax.source or 'no pair'})", "time after step (s)", "response",
                                    lines=tuple(lines), bands=tuple(bands), hlines=(0.0, 1.0),
                                    note=("not enough data: " + ax.reason) if not usable else ""))
    figure = None
    if draw and any(a["available"] for a in axes):
        figure = plots.small_multiples(
            panels, alt="Rate-loop step responses (Wiener deconvolution)", ncols=3, panel_height=200,
            caption="Step response of each rate loop (target to gyro), deconvolved over 2 s Hann windows that pass "
                    "the input and coherence gates, per parameter set (one colour each), with the 95 % bootstrap "
                    "band; 1 = the target." + (f" Dashed: {baseline.name}, the log compared against." if baseline is not None else ""))
    p = responses.params
    return {"available": True, "axes": axes, "figure": figure,
            "baseline": None if baseline is None else {"name": baseline.name, "sha256": baseline.sha256},
            "params": {"min_rate_hz": p.min_rate_hz, "window_s": p.window_s, "overlap": p.overlap,
                       "min_input_dps": p.min_input_dps, "min_coherence": p.min_coherence,
                       "min_windows": p.min_windows, "regularisation": p.regularisation, "band_hz": p.band_hz}}
