"""The HTML report (flightlog.app.report, ``flightlog report``).

Logs are simulated here and written with the DataFlash writer into tmp_path, then read back
through ``flightlog.read`` so the whole chain runs. One has ``<script>`` in a MSG text, a
parameter name and its file name; one has no position messages; one has no desired/actual pair.
"""

from __future__ import annotations

import json
import re
from html.parser import HTMLParser
from pathlib import Path

import pytest

import flightlog
from flightlog.app.cli import main as cli_main
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.app.report import make_report, write_report
from flightlog.app.numfmt import number

from conftest import real_log_params
from helpers import EVIL_FILE, EVIL_MSG, EVIL_PARAM, figure_count, page_scripts, section, simulated_frames


@pytest.fixture(scope="module")
def logs_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("report_logs")
    write_dataflash(d / "full.bin", simulated_frames())
    write_dataflash(d / EVIL_FILE, simulated_frames(evil=True))
    write_dataflash(d / "nopos.bin", simulated_frames(position=False))
    write_dataflash(d / "nopairs.bin", simulated_frames(pairs=False))
    return d


@pytest.fixture(scope="module")
def full_report(logs_dir):
    log = flightlog.read(logs_dir / "full.bin")
    return make_report(log)


@pytest.fixture(scope="module")
def evil_report(logs_dir):
    return make_report(flightlog.read(logs_dir / EVIL_FILE), figures=False)


# --------------------------------------------------------------------------- HTML helpers


class _Cells(HTMLParser):
    """Collect metric cells (``data-field``/``data-value``) of the paper tables with their row keys."""

    def __init__(self):
        super().__init__()
        self.table: str | None = None
        self.row: dict | None = None
        self.cell: dict | None = None
        self.cells: list[dict] = []
        self.ids: list[str] = []
        self.srcs: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if "id" in a:
            self.ids.append(a["id"])
        for key in ("src", "href", "xlink:href"):
            if key in a:
                self.srcs.append(a[key])
        if tag == "table":
            self.table = a.get("data-table")
        elif tag == "tr" and self.table and "data-phase" in a:
            self.row = {"table": self.table, "flight": int(a["data-flight"]), "phase": a["data-phase"],
                        "axis": a["data-axis"]}
        elif tag == "td" and self.row is not None and "data-field" in a:
            self.cell = dict(self.row, field=a["data-field"], value=a["data-value"], text="")

    def handle_data(self, data):
        if self.cell is not None:
            self.cell["text"] += data

    def handle_endtag(self, tag):
        if tag == "td" and self.cell is not None:
            self.cells.append(self.cell)
            self.cell = None
        elif tag == "tr":
            self.row = None
        elif tag == "table":
            self.table = None


def _parse(html: str) -> _Cells:
    p = _Cells()
    p.feed(html)
    return p


# --------------------------------------------------------------------------- tests


def test_every_section_is_present(full_report):
    html = full_report.html
    ids = set(_parse(html).ids)
    for section_id in ("verdict", "summary", "sufficiency", "timeline", "flight-1", "vibration", "motors", "steps",
                       "params", "issues", "texts"):
        assert section_id in ids, section_id
    assert html.index('id="verdict"') < html.index('id="summary"')  # the verdict is read first
    for title in ("Verdict", "Summary", "Data sufficiency", "Timeline", "Table I:", "Table II:", "Table III:",
                  "Extended metrics", "Step response and bandwidth", "Vibration and filters", "Motors and power",
                  "Rate-loop step response", "Parameters", "Controller gains and filters", "Every parameter",
                  "Parse and analysis issues", "Text messages"):
        assert title in html, title
    summary = section(html, "summary")
    for fact in ("copter", "ArduCopter V4.5.1 (abcdef12)", "full.bin", full_report.document["log"]["sha256"]):
        assert fact in summary
    assert figure_count(html) >= 6  # timeline + Fig. 5-7 style figures + distributions
    assert html.count("data-chart=") >= 5  # the time charts carry their data for the page's script
    assert "PSCN.TPN" in section(html, "sufficiency")
    assert "ATC_RAT_RLL_P" in section(html, "params")
    assert "EKF3 IMU0 is using GPS" in section(html, "texts")


def test_paper_table_values_equal_the_json_metrics(full_report):
    doc = full_report.document
    expected = {(f["index"], ph["name"], m["axis"]): m for f in doc["flights"] for ph in f["phases"]
                for m in ph["metrics"]}
    cells = _parse(full_report.html).cells
    assert {c["table"] for c in cells} == {"table1", "table2", "table3"}
    assert {c["axis"] for c in cells} == {"x", "y", "z", "roll", "pitch", "yaw"}
    assert len(cells) == 3 * 3 * 6  # 3 phases x 6 axes x (mean, std, %)
    for c in cells:
        want = expected[(c["flight"], c["phase"], c["axis"])][c["field"]]
        if want is None:
            assert c["value"] == "" and c["text"].strip() == "\u2014"
            continue
        assert float(c["value"]) == want  # exact: repr round-trips
        digits = 2 if c["field"] == "percent_of_mean_actual" else 4
        shown = c["text"].strip().rstrip("%")
        assert shown == (f"{want:.2f}" if digits == 2 else number(want, 4))


def test_json_is_written_beside_the_html(logs_dir, tmp_path):
    html_path, json_path = write_report(logs_dir / "full.bin", tmp_path / "out" / "r.html", figures=False)
    assert html_path.is_file() and json_path == tmp_path / "out" / "r.json"
    doc = json.loads(json_path.read_text())
    assert doc["schema"] == "flightlog.metrics/1"
    assert doc["flights"] and doc["flights"][0]["phases"][0]["metrics"]
    assert "NaN" not in json_path.read_text()


def test_log_text_is_escaped(evil_report):
    html = evil_report.html
    assert page_scripts(html) == ["<script>"]  # the page's own script, nothing from the log
    assert "&lt;script&gt;alert(&#39;msg&#39;)&lt;/script&gt;" in html
    assert "ATC_&lt;script&gt;" in section(html, "params")
    assert "evil&lt;b&gt;x&amp;.bin" in html
    assert "<b>x" not in html


def test_no_external_references(full_report):
    html = full_report.html
    refs = _parse(html).srcs
    assert all(r.startswith(("data:image/png;base64,", "#")) for r in refs), refs
    assert page_scripts(html) == ["<script>"]  # inline, no src
    stripped = re.sub(r"data:image/png;base64,[A-Za-z0-9+/=]+", "DATA", html)
    for needle in ("http:", "https:", "//", "<link", "<script src", "@import", "url(", "<img", "<iframe"):
        assert needle not in stripped, needle
    assert "@media print" in html


def test_missing_position_messages_say_not_available(logs_dir):
    report = make_report(flightlog.read(logs_dir / "nopos.bin"), figures=False)
    html = report.html
    flight = section(html, "flight-1")
    table1 = flight[flight.index("Table I:"):flight.index("Table II:")]
    assert "Not available:" in table1 and "PSCN.TPN" in table1
    assert "Not available:" in section(html, "sufficiency")
    # the height table falls back to CTUN altitude and still has numbers
    assert any(c["table"] == "table2" and c["axis"] == "alt" for c in _parse(html).cells)


def test_missing_position_figures_note(logs_dir):
    report = make_report(flightlog.read(logs_dir / "nopos.bin"), max_figure_flights=1)
    flight = section(report.html, "flight-1")
    assert "Flight 1: desired vs actual attitude" in flight
    assert "desired vs actual position" in flight  # the altitude pair still gives a position figure


def test_log_without_any_pair_still_renders(logs_dir):
    report = make_report(flightlog.read(logs_dir / "nopairs.bin"))
    html = report.html
    assert "Not available:" in section(html, "sufficiency")
    assert any(i["kind"] == "no_pairs" for i in report.document["issues"])
    assert "Table I:" in html and "Not available:" in section(html, "flight-1")
    assert "ATC_RAT_RLL_P" in html


def test_cli_default_output_in_current_folder(logs_dir, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli_main(["report", str(logs_dir / "full.bin"), "--no-figures", "--quiet"]) == 0
    assert (tmp_path / "full.html").is_file()
    doc = json.loads((tmp_path / "full.json").read_text())
    assert doc["schema"] == "flightlog.metrics/1" and "replay" not in doc


def test_cli_phase_override(logs_dir, tmp_path):
    out = tmp_path / "o.html"
    spec = "takeoff=10:30,flight=30:100,land=100:120"
    assert cli_main(["report", str(logs_dir / "full.bin"), "-o", str(out), "--phases", spec, "--no-figures"]) == 0
    doc = json.loads(out.with_suffix(".json").read_text())
    phases = [(p["name"], p["start_s"], p["end_s"]) for p in doc["flights"][0]["phases"]]
    assert phases == [("takeoff", 10, 30), ("flight", 30, 100), ("land", 100, 120)]


@pytest.mark.parametrize("argv", [["--replay", "bogus"], ["-o", "x.txt"], ["--vehicle", "missing.toml"],
                                  ["--phases", "takeoff=oops"]])
def test_cli_usage_errors(logs_dir, tmp_path, argv, capsys):
    assert cli_main(["report", str(logs_dir / "full.bin"), *argv]) == 2
    assert "error" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_cli_unreadable_log(tmp_path, capsys):
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"not a log at all")
    assert cli_main(["report", str(bad), "-o", str(tmp_path / "r.html")]) == 1
    assert "bad.bin" in capsys.readouterr().err


def test_replay_section_when_asked(logs_dir):
    report = make_report(flightlog.read(logs_dir / "full.bin"), replay=("hybrid", "cascade_pid"),
                         max_figure_flights=1)
    assert 'id="replay"' in report.html
    assert "replay" in report.document
    if report.document["replay"] is not None:
        assert report.document["replay"]["schema"] == "flightlog.replay/2"
        runs = report.document["replay"]["runs"]
        replay = section(report.html, "replay")
        assert "Does the model explain this flight?" in replay
        # the self-replay was asked for, but this log has no RATE outputs: nothing to reconstruct from
        assert any("as_flown (self-replay) not run" in i["message"] for i in report.document["replay"]["issues"])
        assert [r["name"] for r in runs] == ["recorded", "hybrid", "cascade_pid"]
        assert {r["role"] for r in runs[1:]} == {"still_air"}
        assert "no disturbance could be reconstructed, so there is no self-replay" in replay
        assert "Not supported:" in replay
    else:
        assert "Not available:" in section(report.html, "replay")


@pytest.mark.slow
@pytest.mark.parametrize("path", real_log_params())
def test_every_real_log_gets_a_report(path):
    log = flightlog.read(path)
    report = make_report(log, max_figure_flights=1)
    assert "<html" in report.html and 'id="summary"' in report.html
    assert report.document["schema"] == "flightlog.metrics/1"
    assert len(report.html) < 10_000_000
    assert log.source.sha256 in report.html


def test_replay_section_from_a_replay_result(logs_dir):
    """The replay section renders a typed ReplayResult; without a self-replay nothing shows that
    the model explains the flight, so the counterfactual's numbers are masked, the recorded ones not."""
    import dataclasses

    from flightlog.app.report import analyse, build_context, render
    from flightlog.replay.log_replay import ReplayResult, ReplayRun
    from flightlog.replay.vehicle import VehicleParams

    log = flightlog.read(logs_dir / "full.bin")
    inputs = analyse(log)
    ev = inputs.evaluation
    fidelity = {"x": {"rmse": 0.123456789, "unit": "m", "n": 10}, "roll": {"rmse": 1.5, "unit": "deg", "n": 10}}
    result = ReplayResult(log, "full", "full", ev, (ReplayRun("hybrid", (), log, ev, fidelity),), (), VehicleParams())
    inputs = dataclasses.replace(inputs, replay_requested=("hybrid",), replay=result)
    html = render(build_context(log, inputs, max_figure_flights=1))
    replay = section(html, "replay")
    assert "the self-replay (as_flown) did not run" in replay
    assert "hybrid mean |e|" in replay and "recorded RMSE" in replay
    assert "Flight 1: recorded vs simulated" in replay
    assert figure_count(replay) == 1  # the overlay, without the unsupported hybrid traces
    assert "Counterfactual traces are left out" in replay
    want = ev.flights[0].phases[1].metrics[0].stats.mean_abs_error
    assert f'data-value="{want!r}"' in replay  # the recorded number
    assert replay.count("not supported</td>") == 2 * sum(
        1 for pe in ev.flights[0].phases for m in pe.metrics if m.axis in ("x", "y", "z", "alt", "roll", "pitch", "yaw"))


def test_cli_replay_with_vehicle_file(logs_dir, tmp_path):
    from importlib import resources

    vehicle = resources.files("flightlog.replay") / "presets" / "penstock_quad.toml"
    out = tmp_path / "r.html"
    assert cli_main(["report", str(logs_dir / "full.bin"), "-o", str(out), "--replay", "hybrid",
                     "--vehicle", str(vehicle), "--no-figures", "--quiet"]) == 0
    doc = json.loads(out.with_suffix(".json").read_text())
    assert doc["schema"] == "flightlog.metrics/1"
    assert doc["replay"]["schema"] == "flightlog.replay/2"
    assert [r["name"] for r in doc["replay"]["runs"]] == ["recorded", "hybrid"]  # as_flown asked, no RATE to run it
    assert any("as_flown (self-replay) not run" in i["message"] for i in doc["replay"]["issues"])
    html = out.read_text()
    assert "Does the model explain this flight?" in section(html, "replay")
    assert "Vehicle: " in section(html, "replay")  # the --vehicle file, not an identified one


def test_build_context_is_pure(logs_dir, tmp_path):
    """build_context + render read no file: they work on a log whose file is gone."""
    import dataclasses

    from flightlog.log import SourceInfo
    from flightlog.app.report import analyse, build_context, render

    copy = tmp_path / "gone.bin"
    copy.write_bytes((logs_dir / "full.bin").read_bytes())
    log = flightlog.read(copy)
    inputs = analyse(log)
    copy.unlink()
    log = dataclasses.replace(log, source=SourceInfo(path=str(copy), format="dataflash", size_bytes=1))
    html = render(build_context(log, inputs, figures=False))
    assert inputs.sha256 in html and "gone.bin" in html
