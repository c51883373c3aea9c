"""``flightlog metrics``: tables, JSON (flightlog.metrics/1), CSV, --phases, error exits."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from flightlog.app.cli import main

from conftest import REAL_LOGS


def _reject_constant(name):
    raise AssertionError(f"JSON contains {name}")


def write_flight_log(path, *, with_setpoints=True):
    """A 4.5-style copter flight: arm 10 s, NOT_LANDED 15 s, climb to 10 m by 25 s, hover, sink from
    85 s, LAND_COMPLETE 106 s, disarm 110 s. Known errors: roll +1 deg, yaw desired 359 vs actual 1 deg,
    PSCN 0.2 m, PSCD height 0.5 m (PD = -(h - 0.5)), CTUN DAlt - Alt = 0.5 m."""
    from flightlog.formats.dataflash_writer import write_dataflash

    t = np.arange(0.0, 120.0, 0.1).round(6)
    h = np.interp(t, [0, 15, 25, 85, 105, 120], [0, 0, 10, 10, 0, 0])
    n = t.size
    us = (t * 1e6).astype(np.int64)
    f32 = lambda v: np.broadcast_to(np.asarray(v, dtype=np.float32), (n,)).copy()  # noqa: E731
    frames = {
        "CTUN": pd.DataFrame({"TimeUS": us, "ThI": f32(0.5), "ABst": f32(0), "ThO": f32(0.5), "ThH": f32(0.4),
                              "DAlt": f32(h + 0.5), "Alt": f32(h), "BAlt": f32(h), "DSAlt": f32(0), "SAlt": f32(0),
                              "TAlt": f32(0), "DCRt": np.zeros(n, np.int16), "CRt": np.zeros(n, np.int16),
                              "time_s": t}),
        "EV": pd.DataFrame({"TimeUS": (np.array([15.0, 106.0]) * 1e6).astype(np.int64),
                            "Id": np.array([28, 18], np.uint8), "time_s": np.array([15.0, 106.0])}),
        "ARM": pd.DataFrame({"TimeUS": np.array([10_000_000, 110_000_000], np.int64),
                             "ArmState": np.array([1, 0], np.uint8), "ArmChecks": np.zeros(2, np.uint32),
                             "Forced": np.zeros(2, np.uint8), "Method": np.zeros(2, np.uint8),
                             "time_s": np.array([10.0, 110.0])}),
        "MODE": pd.DataFrame({"TimeUS": np.array([1_000_000], np.int64), "Mode": np.array([5], np.int8),
                              "ModeNum": np.array([5], np.uint8), "Rsn": np.array([1], np.uint8),
                              "time_s": np.array([1.0])}),
        "MSG": pd.DataFrame({"TimeUS": np.array([0], np.int64), "Message": ["ArduCopter V4.5.7 (abcdef12)"],
                             "time_s": np.array([0.0])}),
    }
    if with_setpoints:
        frames["ATT"] = pd.DataFrame({"TimeUS": us, "DesRoll": f32(2.0), "Roll": f32(1.0), "DesPitch": f32(0),
                                      "Pitch": f32(0), "DesYaw": f32(359.0), "Yaw": f32(1.0),
                                      "AEKF": np.full(n, 3, np.uint8), "time_s": t})
        for axis in "NE":
            frames[f"PSC{axis}"] = pd.DataFrame({"TimeUS": us, f"DP{axis}": f32(5.2), f"TP{axis}": f32(5.2),
                                                 f"P{axis}": f32(5.0), f"DV{axis}": f32(0), f"TV{axis}": f32(0),
                                                 f"V{axis}": f32(0), f"DA{axis}": f32(0), f"TA{axis}": f32(0),
                                                 f"A{axis}": f32(0), "time_s": t})
        frames["PSCD"] = pd.DataFrame({"TimeUS": us, "DPD": f32(-h), "TPD": f32(-h), "PD": f32(-(h - 0.5)),
                                       "DVD": f32(0), "TVD": f32(0), "VD": f32(0), "DAD": f32(0), "TAD": f32(0),
                                       "AD": f32(0), "time_s": t})
    write_dataflash(path, frames)
    return path


@pytest.fixture(scope="module")
def flight_bin(tmp_path_factory):
    return write_flight_log(tmp_path_factory.mktemp("metrics") / "flight.bin")


def test_json_document(flight_bin, tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["metrics", str(flight_bin), "--json", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(), parse_constant=_reject_constant)
    assert doc["schema"] == "flightlog.metrics/1"
    assert set(doc["log"]) >= {"path", "sha256", "format", "vehicle", "firmware"}
    assert doc["log"]["format"] == "dataflash" and len(doc["log"]["sha256"]) == 64
    assert len(doc["flights"]) == 1
    flight = doc["flights"][0]
    assert {"index", "start_s", "end_s", "phases"} <= set(flight)
    assert [p["name"] for p in flight["phases"]] == ["takeoff", "flight", "land"]
    phase = flight["phases"][1]
    assert phase["source"] == "auto" and phase["reason"]
    by_axis = {m["axis"]: m for m in phase["metrics"]}
    keys = {"axis", "quantity", "unit", "desired", "actual", "scale", "n", "coverage", "excluded", "mean_abs_error",
            "std_error", "percent_of_mean_actual", "bias", "rmse", "max_abs_error", "p95_abs_error"}
    for m in phase["metrics"]:
        assert keys <= set(m)
    assert by_axis["roll"]["mean_abs_error"] == pytest.approx(1.0)
    assert by_axis["roll"]["percent_of_mean_actual"] == pytest.approx(100.0)
    assert by_axis["yaw"]["mean_abs_error"] == pytest.approx(2.0, abs=1e-4)
    assert by_axis["yaw"]["bias"] == pytest.approx(-2.0, abs=1e-4)
    assert by_axis["x"]["mean_abs_error"] == pytest.approx(0.2, abs=1e-5)
    assert by_axis["z"]["scale"] == -1 and by_axis["z"]["desired"] == "PSCD.TPD"
    assert by_axis["z"]["mean_abs_error"] == pytest.approx(0.5, abs=1e-5)
    # one denominator for the flight (the paper's convention): the mean height over all phases
    assert doc["percent_basis"] == "flight" and "one denominator" in doc["percent_convention"]
    z_denominators = {m["percent_denominator"] for ph in flight["phases"] for m in ph["metrics"] if m["axis"] == "z"}
    assert len(z_denominators) == 1 and 0.5 < z_denominators.pop() < 9.5
    assert by_axis["z"]["percent_of_mean_actual"] == pytest.approx(0.5 / by_axis["z"]["percent_denominator"] * 100)
    assert by_axis["z"]["percent_frame_dependent"] and by_axis["yaw"]["percent_frame_dependent"]
    assert by_axis["roll"]["percent_frame_dependent"] is None
    assert flight["ending"] == "landed" and isinstance(flight["flags"], list) and flight["crash_window"] is None
    assert by_axis["alt"]["bias"] == pytest.approx(0.5, abs=1e-5)
    assert by_axis["roll"]["unit"] == "deg" and by_axis["x"]["unit"] == "m"
    # vz has zero actual: the percentage is null, never a huge number
    assert by_axis["vz"]["percent_of_mean_actual"] is None
    assert all(isinstance(iv, list) and len(iv) == 2 for m in phase["metrics"] for iv in m["excluded"])


def test_percent_per_phase(flight_bin, tmp_path):
    out = tmp_path / "m.json"
    assert main(["metrics", str(flight_bin), "--percent", "phase", "--json", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    z = next(m for m in doc["flights"][0]["phases"][1]["metrics"] if m["axis"] == "z")
    assert doc["percent_basis"] == "phase" and z["percent_basis"] == "phase"
    assert z["percent_of_mean_actual"] == pytest.approx(0.5 / 9.5 * 100, rel=1e-3)  # actual 9.5 m while hovering


def test_phases_outside_the_log_exit_2(flight_bin, capsys):
    assert main(["metrics", str(flight_bin), "--phases", "takeoff=500:600"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--phases" in err and "outside the log's time span (0.00-119.90 s" in err


def test_tables_like_the_paper(flight_bin, capsys):
    assert main(["metrics", str(flight_bin)]) == 0
    text = capsys.readouterr().out
    for title in ("Table I", "Table II", "Table III"):
        assert title in text
    table3 = text[text.index("Table III"):]
    assert "pitch mean|e|" in table3 and "roll std" in table3 and "yaw %" in table3
    lines = [ln for ln in table3.splitlines() if ln.startswith("flight ")]
    assert lines, table3
    cells = lines[0].split()
    # pitch (0 error, zero actual -> "-"), roll (1, 0, 100%), yaw (2, 0, ...)
    assert cells[4] == "1" and cells[6] == "100.00%"


def test_csv_rows(flight_bin, tmp_path):
    out = tmp_path / "m.csv"
    assert main(["metrics", str(flight_bin), "--csv", "-o", str(out)]) == 0
    frame = pd.read_csv(out)
    assert set(frame["phase"]) == {"takeoff", "flight", "land"}
    assert len(frame) == 3 * frame["axis"].nunique()
    row = frame[(frame.phase == "flight") & (frame.axis == "roll")].iloc[0]
    assert row["mean_abs_error"] == pytest.approx(1.0) and row["n"] > 0


def test_phases_override(flight_bin, tmp_path):
    out = tmp_path / "m.json"
    spec = "takeoff=10:30,flight=30:80,land=80:110"
    assert main(["metrics", str(flight_bin), "--phases", spec, "--json", "-o", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert len(doc["flights"]) == 1
    phases = doc["flights"][0]["phases"]
    assert [(p["name"], p["start_s"], p["end_s"], p["source"]) for p in phases] == [
        ("takeoff", 10.0, 30.0, "override"), ("flight", 30.0, 80.0, "override"), ("land", 80.0, 110.0, "override")]
    roll = next(m for m in phases[1]["metrics"] if m["axis"] == "roll")
    assert roll["n"] == 500  # 10 Hz over [30, 80)


@pytest.mark.parametrize("spec", ["takeoff=10", "flight=5:1", "hover=1:2", "takeoff=x:y"])
def test_bad_phases_exit_2(flight_bin, spec, capsys):
    assert main(["metrics", str(flight_bin), "--phases", spec]) == 2
    assert "--phases" in capsys.readouterr().err


def test_json_and_csv_are_exclusive(flight_bin, capsys):
    assert main(["metrics", str(flight_bin), "--json", "--csv"]) == 2


def test_log_without_setpoints_exit_1(tmp_path, capsys):
    path = write_flight_log(tmp_path / "nosetpoints.bin", with_setpoints=False)
    # CTUN DAlt/Alt is still a pair; drop it by writing a log with CTUN lacking DAlt.
    from flightlog.formats.dataflash_writer import write_dataflash
    import flightlog

    log = flightlog.read(path)
    frames = {k: v for k, v in log.messages.items() if k != "CTUN"}
    frames["BARO"] = pd.DataFrame({"TimeUS": log.messages["CTUN"]["TimeUS"], "Alt": log.messages["CTUN"]["Alt"],
                                   "time_s": log.messages["CTUN"]["time_s"]})
    bare = tmp_path / "bare.bin"
    write_dataflash(bare, frames)
    assert main(["metrics", str(bare)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "needs" in err and "ATT.DesRoll vs ATT.Roll" in err and "the log has" in err and "BARO" in err


def test_missing_file_exit_1(tmp_path, capsys):
    assert main(["metrics", str(tmp_path / "nope.bin")]) == 1
    assert "no such file" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["beastayyg__sample.bin", "gridlines__kresge_01.tlog",
                                  "ardupilot_loganalyzer__mechanical_fail.log", "fdeedat__00000010.BIN"])
def test_real_logs_json(name, tmp_path):
    path = REAL_LOGS / name
    if not path.exists():
        pytest.skip(f"{path} not present")
    out = tmp_path / "m.json"
    assert main(["metrics", str(path), "--json", "-o", str(out)]) == 0
    doc = json.loads(out.read_text(), parse_constant=_reject_constant)
    assert doc["schema"] == "flightlog.metrics/1"
    for flight in doc["flights"]:
        for phase in flight["phases"]:
            for m in phase["metrics"]:
                assert 0 <= m["n"] and (m["coverage"] is None or 0 <= m["coverage"] <= 1)
    if name == "fdeedat__00000010.BIN":
        assert doc["flights"] == [] and any(i["kind"] == "no_flight" for i in doc["issues"])


@pytest.mark.parametrize("name", ["erlerobot__pxf_rover_2014-08-25_61.BIN", "erlerobot__pxf_plane_2014-12-05_E.BIN"])
def test_rover_and_plane_say_what_is_missing(name, capsys):
    path = REAL_LOGS / name
    if not path.exists():
        pytest.skip(f"{path} not present")
    assert main(["metrics", str(path)]) == 1
    err = capsys.readouterr().err
    assert "no desired/actual pair" in err and "the log has" in err and "ATT" in err
