"""The report's analysis sections: rate-loop step response, vibration and filters, motors and
power, parameters — on written logs with known content; the numbers on the page are the JSON's.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import flightlog
from flightlog.app.report import make_report
from flightlog.formats.dataflash_writer import write_dataflash

from helpers import figure_count, quad_frames, second_order, section

#: the rate loops before and after the logged gain change at 62 s: (natural frequency Hz, damping)
BEFORE, AFTER, CHANGE_S = (8.0, 0.5), (14.0, 0.7), 62.0


def _truth(wn_hz: float, zeta: float, rate_hz: float = 400.0) -> tuple[float, float]:
    """Rise time (10-90 %, s) and overshoot (%) of the discretised loop's own step response."""
    t = np.arange(0, 1.0, 1 / rate_hz)
    y = second_order(np.ones(t.size), rate_hz, wn_hz, zeta)
    rise = t[np.argmax(y >= 0.9)] - t[np.argmax(y >= 0.1)]
    return float(rise), float((y.max() - 1.0) * 100)


@pytest.fixture(scope="module")
def fast(tmp_path_factory):
    path = tmp_path_factory.mktemp("fast") / "fast.bin"
    write_dataflash(path, quad_frames("clean", fast_rate=(400.0, BEFORE, AFTER, CHANGE_S)))
    return make_report(flightlog.read(path))


@pytest.fixture(scope="module")
def slow(tmp_path_factory):
    path = tmp_path_factory.mktemp("slow") / "slow.bin"
    write_dataflash(path, quad_frames("saturation"))
    return make_report(flightlog.read(path))


def _cells(html: str, name: str) -> list[float]:
    return [float(v) for v in re.findall(rf'data-metric="{name}" data-value="([^"]+)"', html)]


def test_step_response_of_known_loops_split_at_the_gain_change(fast):
    axes = {a["axis"]: a for a in fast.document["analysis"]["step_response"]["axes"]}
    steps = section(fast.html, "steps")
    for axis in ("roll_rate", "pitch_rate", "yaw_rate"):
        overall = [g for g in axes[axis]["groups"] if g["phase"] == "all"]
        assert [g["parameter_set"] for g in overall] == [1, 2] and all(g["available"] for g in overall)
        for g, loop in zip(overall, (BEFORE, AFTER)):
            rise, overshoot = _truth(*loop)
            m = g["metrics"]
            assert m["rise_time_s"]["value"] == pytest.approx(rise, rel=0.2), (axis, loop)
            assert m["overshoot_pct"]["value"] == pytest.approx(overshoot, abs=3.0), (axis, loop)
            assert m["rise_time_s"]["low"] <= m["rise_time_s"]["value"] <= m["rise_time_s"]["high"]
    # every metric cell of the page is a JSON value (the page lists each axis' overall groups first)
    want = [g["metrics"]["overshoot_pct"]["value"] for a in axes.values() for g in a["groups"] if g["available"]]
    assert sorted(_cells(steps, "overshoot_pct")) == sorted(want)
    assert steps.count("Parameter sets compared") == 3 and "ATC_RAT_RLL_P 0.135 -&gt; 0.2" in steps
    assert figure_count(steps) == 1


def test_slow_or_missing_rate_says_not_enough_data_and_why(slow):
    steps = section(slow.html, "steps")
    assert steps.count("Not available:") == 3 and "not enough data" in steps
    for a in slow.document["analysis"]["step_response"]["axes"]:
        assert a["reason"] and a["reason"] in steps.replace("&#39;", "'")
    assert figure_count(steps) == 0


def test_vibration_section_levels_and_chart(slow):
    vib = section(slow.html, "vibration")
    doc = slow.document["analysis"]["flights"][0]["vibration"]
    assert doc["available"] and "Vibration levels while airborne (VIBE)" in vib
    worst = doc["worst"]
    assert f"{worst['percentile_mps2']:.3g}" in vib or f"{worst['percentile_mps2']:.4g}" in vib
    assert "Filter settings" in vib and "INS_GYRO_FILTER" in vib
    assert 'id="chart-f1-vibe"' in vib and "warn 30" in vib  # the verdict's threshold drawn on the levels
    assert "spectra: the log has no IMU" in vib  # this log has VIBE but no IMU / batch-sampler records


def test_motors_section_marks_the_saturated_motor(slow):
    mot = section(slow.html, "motors")
    motors = slow.document["analysis"]["flights"][0]["motors"]
    first = motors["motors"][0]
    assert first["motor"] == 1 and first["at_max_s"] == pytest.approx(12.0, abs=0.3)
    assert f'<td class="num bad">{first["at_max_s"]:.1f}</td>' in mot
    assert 'id="chart-f1-motors"' in mot and "a motor at maximum" in mot
    assert 'id="chart-f1-battery"' in mot and "low 14.00 V (BATT_LOW_VOLT)" in mot
    battery = slow.document["analysis"]["flights"][0]["power"]["batteries"][0]
    assert battery["sag_v"] is not None and f"{battery['sag_v']:.2f}" in mot


def test_parameter_table_marks_changes_in_flight_and_non_defaults(fast):
    params = section(fast.html, "params")
    table = fast.document["analysis"]["parameters"]
    assert len(re.findall(r"<tr class=\"[^\"]*\"><td class=\"mono\">", params)) >= len(table["rows"])
    # ATC_RAT_RLL_P went 0.135 -> 0.2 at 62 s in flight 1: the change row and the parameter row are marked
    assert re.search(r'<tr class="inflight"><td class="num">62.00</td><td class="mono">ATC_RAT_RLL_P</td>', params)
    assert re.search(r'<tr class="nd inflight"><td class="mono">ATC_RAT_RLL_P</td><td class="num">0.2</td>'
                     r'<td class="num">0.135</td>', params)
    assert "3 parameters set in flight" in params
