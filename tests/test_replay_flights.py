"""Replay of multi-flight logs: each flight's airborne stretch is simulated on its own window.

The two-flight log is made of two clean simulated penstock flights (flown with the hybrid
controller, no disturbances) written one after the other with the DataFlash writer, the second
one 300 s of ground time later and 5 m further north, then read back.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import flightlog
from flightlog.app.cli import main
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.replay.disturbances import DisturbanceSet
from flightlog.jsonout import json_safe
from flightlog.replay.log_replay import replay_log
from flightlog.replay.mission import fly
from flightlog.replay.scenarios import penstock

from conftest import REAL_LOGS
from helpers import section

GROUND_GAP_S = 300.0
SECOND_SPOT_NORTH_M = 5.0
#: boot-time records written once, from the first flight
ONCE = ("PARM", "VER", "MSG")


def _shifted(frame, offset_s: float, north_m: float):
    out = frame.copy()
    out["time_s"] = out["time_s"] + offset_s
    out["TimeUS"] = np.rint(out["time_s"].to_numpy() * 1e6).astype(np.uint64)
    for column in ("DPN", "TPN", "PN"):
        if column in out.columns:
            out[column] = (out[column] + north_m).astype(out[column].dtype)
    return out


def two_flight_frames(first, second, offset_s: float, north_m: float) -> dict:
    """``first``'s frames, then ``second``'s shifted by ``offset_s`` (s) and ``north_m`` (m)."""
    import pandas as pd

    frames = {}
    for name, frame in first.items():
        if name in ONCE or name not in second:
            frames[name] = frame
        else:
            frames[name] = pd.concat([frame, _shifted(second[name], offset_s, north_m)], ignore_index=True)
    return frames


@pytest.fixture(scope="module")
def missions():
    still = DisturbanceSet(())
    first = fly(penstock(200.0, disturbances=still), "hybrid", seed=1)
    second = fly(penstock(240.0, disturbances=still), "hybrid", seed=1)
    return first, second, first.scenario.disarm_s + GROUND_GAP_S


@pytest.fixture(scope="module")
def two_flights(missions, tmp_path_factory):
    first, second, offset = missions
    path = tmp_path_factory.mktemp("two_flights") / "two_flights.bin"
    write_dataflash(path, two_flight_frames(first.frames, second.frames, offset, SECOND_SPOT_NORTH_M))
    return flightlog.read(path)


@pytest.fixture(scope="module")
def two_flight_replay(two_flights):
    return replay_log(two_flights, mode="full", controllers=["hybrid"], spreads=False)


def test_each_flight_is_replayed_airborne_and_reproduced(two_flight_replay):
    result = two_flight_replay
    assert result.mode == "full" and len(result.recorded.flights) == 2
    assert result.vehicle_source.startswith("log")  # the simulated log's FLOG_* vehicle
    assert result.reconstructions and len(result.reconstructions) == len(result.windows_s)
    run = result.runs[0]
    assert run.role == "counterfactual" and len(run.flight_fidelity) == 2
    for fid in run.flight_fidelity:
        for axis in ("x", "y", "z", "roll", "pitch"):
            assert fid[axis]["n"] > 500, axis
        # the same controller through the disturbance reconstructed from the flight's own 10 Hz log
        # (clean flights: all that is left is what 10 Hz samples do not resolve)
        assert fid["x"]["rmse"] < 0.01 and fid["y"]["rmse"] < 1e-3 and fid["z"]["rmse"] < 0.05
        assert fid["roll"]["rmse"] < 1e-3 and fid["pitch"]["rmse"] < 0.1
    first, second = run.flight_fidelity
    for axis in ("x", "z", "pitch"):
        assert second[axis]["rmse"] <= 2.0 * first[axis]["rmse"] + 0.01, axis


def test_windows_are_airborne_within_each_flight_and_ground_gaps_not_simulated(two_flight_replay):
    result = two_flight_replay
    flights = [fe.flight for fe in result.recorded.flights]
    doc = json.loads(json.dumps(json_safe(result.to_dict())))
    assert doc["schema"] == "flightlog.replay/2"
    assert set(doc) >= {"mode", "runs", "window_s", "windows_s", "sources", "vehicle", "reconstruction",
                        "controller", "uncertainty"}
    assert len(doc["windows_s"]) == 2
    for (lo, hi), flight in zip(doc["windows_s"], flights):
        assert flight.liftoff_s < lo < hi < flight.touchdown_s
    run = result.runs[0]
    assert len(run.results) == 2
    gap = (flights[0].end_s, flights[1].start_s)
    for name in ("ATT", "RATE", "PSCN", "PSCE", "PSCD", "CTUN"):
        t = run.log.messages[name]["time_s"].to_numpy()
        assert np.all(np.diff(t) > 0), name  # in time order
        assert not np.any((t > gap[0]) & (t < gap[1])), name
    names = [r["name"] for r in doc["runs"]]
    assert names == ["recorded", "hybrid"] and len(doc["runs"][1]["flights"]) == 2
    assert {"fidelity", "output_fidelity", "spread"} <= set(doc["runs"][1]["flights"][0])


def test_replay_cli_prints_the_windows(two_flights, capsys):
    assert main(["replay", two_flights.source.path, "--controller", "hybrid", "--mode", "attitude",
                 "--no-spreads"]) == 0
    text = capsys.readouterr().out
    header = text.splitlines()[0]
    assert "windows " in header and header.count("-") >= 2
    assert "fidelity" in text and "baseline" in text


def test_report_replay_section_names_the_windows(two_flights):
    from flightlog.app.report import make_report

    report = make_report(two_flights, replay=("hybrid",), max_figure_flights=1)
    doc = report.document["replay"]
    assert doc["schema"] == "flightlog.replay/2" and len(doc["windows_s"]) == 2
    html = section(report.html, "replay")
    assert "simulated on its own" in html and "Does the model explain this flight?" in html


def test_log_without_flights_or_arming_is_replayed_over_its_setpoints_split_at_gaps(two_flights):
    import dataclasses

    frames = {name: two_flights.messages[name] for name in ("ATT", "RATE")}
    log = dataclasses.replace(two_flights, messages=frames, arming=(), events=())
    result = replay_log(log, mode="attitude", controllers=["hybrid"], spreads=False)
    # one span of setpoints, split where nothing was logged between the two flights
    assert len(result.windows_s) == 2
    assert result.windows_s[0][1] < result.windows_s[1][0] - 200.0
    assert any("no flight found" in note for note in result.notes)
    assert result.runs[0].fidelity["roll"]["n"] > 0


@pytest.mark.real_logs
def test_beastayyg_flights_are_explained_by_the_self_replay():
    """Two flights of a real 3.6 log, each replayed from its own airborne window: the as-flown
    controller through the reconstructed disturbance reproduces the recorded attitude better than
    the setpoint does (ratio < 1; measured 0.4/0.2/0.03 on flight 2, 1.3/0.6/0.1 on flight 1)."""
    path = REAL_LOGS / "beastayyg__sample.bin"
    if not path.is_file():
        pytest.skip(f"{path} not present")
    result = replay_log(flightlog.read(path), mode="attitude", controllers=["as_flown"], spreads=False)
    assert len(result.windows_s) == 2
    run = result.runs[0]
    assert run.role == "self_replay"
    second = run.flight_fidelity[1]
    for axis in ("roll", "pitch", "yaw"):
        assert second[axis]["n"] > 100 and second[axis]["ratio"] < 1.0, axis
    assert run.flight_fidelity[0]["yaw"]["ratio"] < 1.0
