"""The report's replay section on a simulated log with a known plant (issue 11, point 6): first
whether the model explains the flight (self-replay ratios against the 0.3 goal), then the
counterfactuals with their spreads, masked where the self-replay does not explain an axis.

The log is flown by the simulator with ArduPilot's controllers (``as_flown``) through a known
disturbance and written as DataFlash without its FLOG_* vehicle, so the replay identifies the
plant, reconstructs the disturbance and runs the uncertainty spreads (as on a real log)."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest

import flightlog
from flightlog.app.report import analyse, build_context, render
from flightlog.app.choices import RATIO_GOAL
from flightlog.app.replay_support import support_of
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.jsonout import dumps, json_safe
from flightlog.replay.disturbances import BoundedRandomTorque, ConstantTorque, DisturbanceSet
from flightlog.replay.mission import fly
from flightlog.replay.scenarios import outdoor_wind
from flightlog.replay.vehicle import SIM_PARAMS, preset

from helpers import EVIL_FILE, section

HOSTILE = "<script>alert('replay')</script>&<b>"


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    vehicle = preset("generic-quad-x")
    disturbance = DisturbanceSet((BoundedRandomTorque(bound_nm=(0.05, 0.05, 0.01)),
                                  ConstantTorque((0.02, -0.03, 0.005))))
    mission = fly(outdoor_wind(180.0, vehicle=vehicle, disturbances=disturbance), "as_flown", seed=3,
                  log_rate_hz=50.0)
    frames = dict(mission.frames)
    parm = frames["PARM"]
    frames["PARM"] = parm[~parm["Name"].isin(list(SIM_PARAMS))].reset_index(drop=True)
    path = tmp_path_factory.mktemp("report_replay") / EVIL_FILE
    write_dataflash(path, frames)
    log = flightlog.read(path)
    return log, analyse(log, replay=("hybrid",))


def _html(log, inputs) -> str:
    return section(render(build_context(log, inputs, max_figure_flights=1)), "replay")


def _run(result, name):
    return next(run for run in result.runs if run.name == name)


def _rows(html: str, table_class: str, flight: int | None = None) -> dict[str, str]:
    """axis -> the row's HTML of the table with this class (for this flight)."""
    start = html.index(f'<table class="{table_class}"' + (f' data-flight="{flight}"' if flight is not None else ""))
    table = html[start:html.index("</table>", start)]
    return dict(re.findall(r'<tr data-axis="([^"]+)"[^>]*>(.*?)</tr>', table, flags=re.S))


def _cell(row: str, field: str) -> str:
    m = re.search(rf'data-field="{field}" data-value="([^"]*)"', row)
    assert m, (field, row)
    return m.group(1)


def _with_ratio(result, axis: str, ratio: float, **fields):
    """The result with the self-replay's ratio (and ``fields``) on ``axis`` of flight 1 replaced
    (the rest as replayed)."""
    run = _run(result, "as_flown")
    fid = [dict(f) for f in run.flight_fidelity]
    fid[0] = {**fid[0], axis: {**fid[0][axis], "ratio": ratio, **fields}}
    runs = tuple(dataclasses.replace(r, flight_fidelity=tuple(fid)) if r is run else r for r in result.runs)
    return dataclasses.replace(result, runs=runs)


def test_report_runs_the_self_replay_first(inputs):
    log, inp = inputs
    assert inp.replay_requested == ("as_flown", "hybrid")
    doc = json.loads(dumps(inp.document()))
    assert doc["replay"]["schema"] == "flightlog.replay/2"
    assert [r["name"] for r in doc["replay"]["runs"]] == ["recorded", "as_flown", "hybrid"]
    assert [r["role"] for r in doc["replay"]["runs"]] == ["recorded", "self_replay", "counterfactual"]


def test_self_replay_table_shows_the_typed_ratios(inputs):
    log, inp = inputs
    result = inp.replay
    html = _html(log, inp)
    assert html.index("Does the model explain this flight?") < html.index("What would other controllers")
    run = _run(result, "as_flown")
    fid = run.flight_fidelity[0]
    rows = _rows(html, "replay-fidelity", run.evaluation.flights[0].index)
    assert {"roll", "pitch", "yaw"} <= set(rows)
    assert set(rows) == {axis for axis, v in fid.items() if v["n"]}
    for axis, row in rows.items():
        v = fid[axis]
        for field in ("rmse", "baseline_rmse", "ratio"):
            assert _cell(row, field) == repr(v[field]), (axis, field)
        assert f'<td class="num">{v["n"]}</td>' in row
    statuses = dict(re.findall(r'<tr data-axis="([^"]+)" data-status="([A-Z]+)"', html))
    assert statuses == {a: "PASS" if fid[a]["ratio"] <= RATIO_GOAL else "FAIL" for a in rows}
    # the matching controller on the identified plant through the reconstructed disturbance explains it
    assert all(fid[a]["ratio"] < RATIO_GOAL for a in ("roll", "pitch", "yaw"))


def test_vehicle_and_disturbance_from_the_typed_result(inputs):
    log, inp = inputs
    result = inp.replay
    html = _html(log, inp)
    for name, est in result.identified.estimates().items():
        assert f'data-estimate="{name}"' in html
        row = html[html.index(f'data-estimate="{name}"'):]
        row = row[:row.index("</tr>")]
        assert f'data-value="{est.value!r}"' in row and est.provenance in row
    summary = result.reconstruction_summary()
    assert summary["available"]
    rows = _rows(html, "compact replay-disturbance")
    for axis, s in summary["summary"].items():
        assert _cell(rows[axis], "rms") == repr(s["rms"])


def test_counterfactuals_with_spreads_and_no_caveat_when_explained(inputs):
    log, inp = inputs
    result = inp.replay
    html = _html(log, inp)
    hybrid = _run(result, "hybrid")
    rows = _rows(html, "replay-counterfactual", hybrid.evaluation.flights[0].index)
    assert "Not supported:" not in html and "not supported" not in html
    for axis in ("roll", "pitch", "yaw"):
        spread = hybrid.spread[0][axis]
        assert spread["variants"] == 6 and spread["low"] <= spread["tracking_rmse"] <= spread["high"]
        cell = re.search(r'data-run="hybrid" data-value="([^"]*)" data-low="([^"]*)" data-high="([^"]*)">([^<]*)<',
                         rows[axis])
        assert cell.groups()[:3] == (repr(hybrid.flight_fidelity[0][axis]["tracking_rmse"]), repr(spread["low"]),
                                     repr(spread["high"]))
        assert re.fullmatch(r"[0-9.e-]+ \[[0-9.e-]+\.\.[0-9.e-]+\]", cell.group(4))
    # a band per bar in the counterfactual figures
    assert 'class="band"' in html


def test_caveat_where_the_self_replay_does_not_explain_an_axis(inputs):
    log, inp = inputs
    result = _with_ratio(inp.replay, "roll", 0.45)
    assert not support_of(result).supported(1, "roll") and support_of(result).supported(1, "pitch")
    html = _html(log, dataclasses.replace(inp, replay=result))
    assert "Not supported:" in html and "roll (self-replay ratio 0.45 &gt; 0.3)" in html
    assert 'data-axis="roll" data-status="FAIL"' in html and 'data-axis="pitch" data-status="PASS"' in html
    rows = _rows(html, "replay-counterfactual", 1)
    hybrid = _run(result, "hybrid")
    assert re.search(r'data-run="hybrid" data-value="" data-low="" data-high="">not supported<', rows["roll"])
    assert repr(hybrid.flight_fidelity[0]["pitch"]["tracking_rmse"]) in rows["pitch"]
    # the self-replay's own number stays (it is the evidence), the counterfactual's is not on the page
    assert repr(_run(result, "as_flown").flight_fidelity[0]["roll"]["tracking_rmse"]) in rows["roll"]
    assert repr(hybrid.flight_fidelity[0]["roll"]["tracking_rmse"]) not in html
    # the per-phase tables mask the counterfactual's roll too
    roll_phase = hybrid.evaluation.flights[0].phases[0]
    roll_metric = next(m for m in roll_phase.metrics if m.axis == "roll")
    assert repr(json_safe(roll_metric.stats.rmse)) not in html
    # just below the goal: no caveat
    html = _html(log, dataclasses.replace(inp, replay=_with_ratio(inp.replay, "roll", RATIO_GOAL)))
    assert "Not supported:" not in html


def test_without_a_self_replay_nothing_is_supported(inputs):
    log, inp = inputs
    hybrid = dataclasses.replace(_run(inp.replay, "hybrid"), role="still_air")
    result = dataclasses.replace(inp.replay, runs=(hybrid,))
    html = _html(log, dataclasses.replace(inp, replay=result))
    assert "no disturbance could be reconstructed, so there is no self-replay" in html
    assert "Not supported:" in html
    assert not re.search(r'data-run="hybrid" data-value="[0-9]', html)


def test_everything_from_the_log_is_escaped(inputs):
    log, inp = inputs
    result = inp.replay
    ident = result.identified
    est = dataclasses.replace(ident.hover_throttle, source=HOSTILE + "source", note=HOSTILE + "note")
    hybrid = dataclasses.replace(_run(result, "hybrid"), warnings=(HOSTILE + "warning",))
    result = dataclasses.replace(result, identified=dataclasses.replace(ident, hover_throttle=est),
                                 notes=result.notes + (HOSTILE + "remark",),
                                 runs=tuple(hybrid if r.name == "hybrid" else r for r in result.runs))
    page = render(build_context(log, dataclasses.replace(inp, replay=result), max_figure_flights=1))
    html = section(page, "replay")
    assert "<script>alert" not in page and "<b>" not in html
    escaped = "&lt;script&gt;alert(&#39;replay&#39;)&lt;/script&gt;&amp;&lt;b&gt;"
    for where in ("source", "note", "warning", "remark"):
        assert html.count(escaped + where) == 1, where
    assert "Effort beyond the validated range" in html
    assert np.isfinite(ident.hover_throttle.value)


def test_a_ratio_of_numerical_noise_is_not_shown(inputs):
    """A recording that follows its setpoint to numerical precision (baseline 1e-16 deg) has no
    meaningful ratio: NA, no number, and the counterfactual on that axis is not supported."""
    log, inp = inputs
    result = _with_ratio(inp.replay, "yaw", 3.5, rmse=3.5e-16, baseline_rmse=1e-16)
    html = _html(log, dataclasses.replace(inp, replay=result))
    row = _rows(html, "replay-fidelity", 1)["yaw"]
    assert _cell(row, "ratio") == "" and "numerical precision" in row
    assert 'data-axis="yaw" data-status="NA"' in html
    assert "yaw (no self-replay ratio on this axis)" in html
    assert not support_of(result).supported(1, "yaw") and support_of(result).supported(1, "roll")



def test_the_replay_section_names_the_estimates_the_controllers_measured(inputs):
    """The report says which attitude (and in full mode which position) every run's controllers
    measured, as the replay text and JSON do."""
    log, inp = inputs
    html = _html(log, inp)
    lines = re.findall(r'<p class="hint replay-estimate-model">([^<]*)</p>', html)
    estimates = inp.replay.estimator_summary()
    assert inp.replay.mode == "full"
    assert lines == [f"Attitude: {estimates['model']}.", f"Position: {estimates['position']['model']}."]
