"""The app on all three log formats, from generated logs with known truth (no real logs needed):
the same synthetic flight as a DataFlash .bin, as a text log, and as a MAVLink tlog through
``report``, ``metrics --json`` and ``batch``/``compare``."""

from __future__ import annotations

import json

import pytest

import flightlog
from flightlog.app.batch import ResultStore
from flightlog.app.cli import main
from flightlog.app.report import make_report

from helpers import figure_count, section, write_synthetic_flight, write_synthetic_tlog, write_text_log

pytest.importorskip("pymavlink.dialects.v20.ardupilotmega")

#: truth of the generated flights: armed 5 s .. 52 s, attitude error N(0, 0.5 deg) + 0.25 deg
ARM_S, DISARM_S, ERROR_DEG = 5.0, 52.0, 0.5


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("formats")
    binary = write_synthetic_flight(d / "flight.bin", duration_s=40.0, error_deg=ERROR_DEG)
    return {"dataflash": binary, "text": write_text_log(d / "flight.log", binary),
            "tlog": write_synthetic_tlog(d / "flight.tlog", duration_s=40.0)}


def _reject_constant(name):
    raise AssertionError(f"JSON holds {name}")


@pytest.mark.parametrize("fmt", ["dataflash", "text", "tlog"])
def test_report_on_each_format(logs, fmt):
    log = flightlog.read(logs[fmt])
    assert log.source.format == fmt and not log.issues
    report = make_report(log, max_figure_flights=1)
    doc = json.loads(json.dumps(report.document), parse_constant=_reject_constant)
    axes = {p["axis"] for p in doc["pairs"]}
    assert {"roll", "pitch", "yaw"} <= axes
    # NAV_CONTROLLER_OUTPUT.alt_error is the distance to the waypoint's altitude: never an altitude pair
    assert ("alt" in axes) == (fmt != "tlog")
    (flight,) = doc["flights"]
    assert flight["start_s"] == pytest.approx(ARM_S, abs=0.3) and flight["end_s"] == pytest.approx(DISARM_S, abs=0.3)
    assert [p["name"] for p in flight["phases"]] == ["takeoff", "flight", "land"]
    roll = next(m for p in flight["phases"] if p["name"] == "flight" for m in p["metrics"] if m["axis"] == "roll")
    # |N(0.25, 0.5)| has mean 0.5 * sqrt(2/pi) * exp(-0.125) + 0.25 * erf(0.25/sqrt(0.5)) = 0.446
    assert roll["mean_abs_error"] == pytest.approx(0.446, abs=0.05) and roll["n"] > 100
    html = report.html
    assert log.source.sha256 in html and "ArduCopter V4.5.7 (2a3dc4b7)" in html
    assert 'data-table="table3"' in section(html, "flight-1") and figure_count(html) >= 4


@pytest.mark.parametrize("fmt", ["text", "tlog"])
def test_metrics_json_on_text_and_tlog(logs, fmt, tmp_path):
    out = tmp_path / "m.json"
    assert main(["metrics", str(logs[fmt]), "--json", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(), parse_constant=_reject_constant)
    assert doc["schema"] == "flightlog.metrics/1" and doc["log"]["format"] == fmt
    for flight in doc["flights"]:
        for phase in flight["phases"]:
            for m in phase["metrics"]:
                assert 0 <= m["n"] and (m["coverage"] is None or 0 <= m["coverage"] <= 1)


def test_batch_and_compare_over_the_three_formats(logs, tmp_path, capsys):
    db = tmp_path / "r.sqlite"
    folder = logs["dataflash"].parent
    assert main(["batch", str(folder), "--db", str(db), "--jobs", "0"]) == 0
    assert "3 log(s) found" in capsys.readouterr().out
    with ResultStore(db) as store:
        assert sorted(store.logs()["format"]) == ["dataflash", "text", "tlog"]
        assert store.integrity_problems() == []
    assert main(["compare", "--db", str(db), "--by", "dir", "--json", "--resamples", "100"]) == 0
    document = json.loads(capsys.readouterr().out)
    (group,) = document["groups"]
    assert group["flights"] == 3
