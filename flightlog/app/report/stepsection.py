"""The rate-loop step response by Wiener deconvolution: per axis the mean response of each parameter
set with its 95 % bootstrap band, the metrics with their intervals, and "not enough data" with
the reason where the log cannot support it.

Numbers come from the typed :class:`~flightlog.evaluation.stepresponse.StepResponses` (the JSON's
``analysis.step_response``). Parameter sets of one axis are drawn on one plot; two consecutive
sets are also compared metric by metric (:func:`~flightlog.evaluation.stepresponse.compare_step_responses`).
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


def section(responses: StepResponses | None, draw: bool) -> dict:
    """Template data: one entry per rate axis, and one figure with a panel per axis."""
    if responses is None:
        return {"available": False, "axes": [], "figure": None, "params": {}}
    axes, panels = [], []
    for ax in responses.axes:
        label = AXIS_LABELS.get(ax.axis, ax.axis)
        overall = [g for g in ax.groups if g.phase == "all"]
        rows = [_group_row(g) for g in overall] + [_group_row(g) for g in ax.groups if g.phase != "all"]
        comparisons = []
        usable = [g for g in overall if g.available]
        for a, b in zip(usable, usable[1:]):
            c = compare_step_responses(a, b, label_a=a.parameter_label, label_b=b.parameter_label)
            comparisons.append({"a": c.label_a, "b": c.label_b, "note": c.note,
                                "metrics": [{"label": METRIC_LABELS.get(m.name, (m.name, ""))[0],
                                             "unit": METRIC_LABELS.get(m.name, (m.name, ""))[1], "a": m.a, "b": m.b,
                                             "difference": m.difference, "low": m.low, "high": m.high,
                                             "differs": m.differs} for m in c.metrics]})
        axes.append({"axis": ax.axis, "label": label, "available": ax.available, "reason": ax.reason,
                     "source": ax.source, "rate_hz": ax.rate_hz, "n_windows": ax.n_windows, "groups": rows,
                     "comparisons": comparisons})
        lines, bands = [], []
        for k, g in enumerate(usable):
            colour = svg.colour_of(k)
            name = g.parameter_label if len(usable) > 1 else f"mean of {g.n_windows} windows"
            bands.append(plots.Band(g.time_s, g.step_low, g.step_high, colour, "95 % bootstrap band" if k == 0 else ""))
            lines.append(plots.Line(g.time_s, g.step, colour, name, width=1.8))
        panels.append(plots.XYPanel(f"{label} ({ax.source or 'no pair'})", "time after step (s)", "response",
                                    lines=tuple(lines), bands=tuple(bands), hlines=(0.0, 1.0),
                                    note=("not enough data: " + ax.reason) if not usable else ""))
    figure = None
    if draw and any(a["available"] for a in axes):
        figure = plots.small_multiples(
            panels, alt="Rate-loop step responses (Wiener deconvolution)", ncols=3, panel_height=200,
            caption="Step response of each rate loop (target to gyro), deconvolved over 2 s Hann windows that pass "
                    "the input and coherence gates, per parameter set (one colour each), with the 95 % bootstrap "
                    "band; 1 = the target.")
    p = responses.params
    return {"available": True, "axes": axes, "figure": figure,
            "params": {"min_rate_hz": p.min_rate_hz, "window_s": p.window_s, "overlap": p.overlap,
                       "min_input_dps": p.min_input_dps, "min_coherence": p.min_coherence,
                       "min_windows": p.min_windows, "regularisation": p.regularisation, "band_hz": p.band_hz}}
