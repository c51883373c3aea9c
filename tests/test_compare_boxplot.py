"""Compare-page box plots stay readable with an outlier (robust clipped axis, or log axis)."""

from __future__ import annotations

import numpy as np
import pytest

from flightlog.app.batch.compare_html import box_plot
from flightlog.evaluation.compare import summarize_cell


def _row(key: str, values: list[float]) -> dict:
    c = summarize_cell({(f"r{i}", 1): v for i, v in enumerate(values)}, cell=("flight", "roll_rate", "mean_abs_error"),
                       unit="deg/s", statistic="mean_abs_error", confidence=0.95)
    metric = {"n_units": c.n_units, "median": c.median, "ci_low": c.ci_low, "ci_high": c.ci_high, "q1": c.q1,
              "q3": c.q3, "whisker_low": c.whisker_low, "whisker_high": c.whisker_high, "min": c.minimum,
              "max": c.maximum, "outliers": list(c.outliers), "values": list(c.values)}
    return {"key": key, "colour": "#123456", "metric": metric}


def test_a_far_outlier_clips_the_axis_and_is_marked_at_the_edge():
    """One log read in the wrong unit (7352 deg/s among values near 1-2) must not squash the boxes."""
    rows = [_row("old", [1.0, 1.2, 1.4, 1.1, 1.3, 1.25, 7352.0]), _row("new", [2.0, 2.2, 2.5, 2.1, 2.4, 2.3, 2.35])]
    plot = box_plot(rows)
    assert plot["axis"] == "clipped" and "1 value far beyond is marked" in plot["axis_note"]
    old, new = plot["boxes"]
    assert [b["label"] for b in old["beyond"]] == ["7352"] and old["beyond"][0]["side"] == "high"
    assert old["beyond"][0]["x"] == plot["x1"]
    # the boxes use most of the width: q1 of the lower and q3 of the higher group far apart
    assert new["x_q3"] - old["x_q1"] > 0.6 * (plot["x1"] - plot["x0"])
    assert all(plot["x0"] <= x <= plot["x1"] for b in plot["boxes"] for x in b["flights"] + b["outliers"])
    assert not new["beyond"]


def test_positive_values_over_decades_get_a_log_axis():
    rows = [_row("a", [1.0, 1.2, 1.4, 1.1, 1.3]), _row("b", [200.0, 220.0, 250.0, 210.0, 240.0])]
    plot = box_plot(rows)
    assert plot["axis"] == "log" and {"1", "10", "100"} <= {t["label"] for t in plot["ticks"]}
    a, b = plot["boxes"]
    width = plot["x1"] - plot["x0"]
    # on a log axis the small group's box is visible (a linear axis would give it < 0.2 % of the width)
    assert a["x_q3"] - a["x_q1"] > 0.02 * width and b["x_q1"] > a["x_q3"]


def test_ordinary_values_keep_a_linear_axis():
    rows = [_row("a", [1.0, 1.2, 1.4, 1.1, 1.3]), _row("b", [1.5, 1.7, 1.6, 1.9, 1.8])]
    plot = box_plot(rows)
    assert plot["axis"] == "linear" and plot["axis_note"] == ""
    ticks = [float(t["label"]) for t in plot["ticks"]]
    assert ticks == sorted(ticks) and len(ticks) >= 3 and ticks[0] <= 1.0
    assert plot["boxes"][1]["x_whi"] < plot["x1"] and plot["boxes"][0]["x_wlo"] > plot["x0"] - 1e-9
    assert np.all(np.diff([t["x"] for t in plot["ticks"]]) > 0)


@pytest.mark.parametrize("values", [[-5.0, -4.0, -4.5, -4.2, 900.0, -4.8], [0.0, 0.0, 0.0]])
def test_negative_and_flat_values(values):
    plot = box_plot([_row("a", values)])
    assert plot["axis"] in ("linear", "clipped")
    b = plot["boxes"][0]
    assert plot["x0"] <= b["x_q1"] <= b["x_q3"] <= plot["x1"]
