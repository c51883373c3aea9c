"""``flightlog simulate`` and ``flightlog replay`` from the command line."""

from __future__ import annotations

import json

import pytest

import flightlog
from flightlog.app.cli import main


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "short.bin"
    code = main(["simulate", "--scenario", "penstock", "--duration", "240", "--seed", "3", "--controller",
                 "cascade-pid", "--disturbance", "none", "--sensors", "ideal", "-o", str(out)])
    assert code == 0
    return out


def test_simulate_writes_the_log_and_its_truth(simulated):
    truth = json.loads(simulated.with_name("short.truth.json").read_text())
    assert set(truth) >= {"phases", "vehicle", "disturbances", "seed"}
    assert truth["seed"] == 3 and truth["disturbances"] == {"members": []}
    assert [p["name"] for p in truth["phases"]] == ["takeoff", "flight", "land"]
    assert truth["vehicle"]["mass_kg"] == 5.5
    log = flightlog.read(simulated)
    # the log's own time base: truth phases lie inside the armed interval in seconds since boot
    (arm, disarm), = log.armed_intervals()
    assert arm <= truth["phases"][0]["start_s"] < truth["phases"][-1]["end_s"] <= disarm
    assert "cascade_pid" in " ".join(t.text for t in log.texts)


def test_replay_json_follows_the_schema_and_has_no_nan(simulated, capsys):
    assert main(["replay", str(simulated), "--json", "--controller", "hybrid,cascade-pid", "--no-spreads"]) == 0
    text = capsys.readouterr().out
    assert "NaN" not in text and "Infinity" not in text
    doc = json.loads(text)
    assert doc["schema"] == "flightlog.replay/2" and doc["mode"] == "full"
    runs = {r["name"]: r for r in doc["runs"]}
    assert list(runs) == ["recorded", "hybrid", "cascade_pid"]
    assert "fidelity" not in runs["recorded"]
    assert runs["cascade_pid"]["role"] == "counterfactual"
    # the log was flown by the cascade PID without disturbances: replaying it with its gains through the
    # reconstructed (here: nearly zero) disturbance reproduces it
    z = runs["cascade_pid"]["fidelity"]["z"]
    assert runs["cascade_pid"]["fidelity"]["x"]["rmse"] < 0.01 and z["rmse"] < 0.03 and z["unit"] == "m"
    assert set(z) == {"rmse", "baseline_rmse", "ratio", "tracking_rmse", "n", "unit"}
    flight = runs["cascade_pid"]["flights"][0]
    assert flight["fidelity"]["z"]["n"] == z["n"] and "output_fidelity" in flight
    assert doc["vehicle"]["source"].startswith("log") and doc["reconstruction"]["available"]
    metric = runs["hybrid"]["flights"][0]["phases"][1]["metrics"][0]
    for key in ("axis", "quantity", "unit", "desired", "actual", "n", "coverage", "mean_abs_error", "std_error",
                "percent_of_mean_actual", "bias", "rmse", "max_abs_error", "p95_abs_error"):
        assert key in metric


def test_replay_text_prints_a_table_per_run(simulated, tmp_path):
    out = tmp_path / "replay.txt"
    assert main(["replay", str(simulated), "--mode", "attitude", "--controller", "as-flown,hybrid", "--no-spreads",
                 "-o", str(out)]) == 0
    text = out.read_text()
    assert "=== run: recorded (recorded) ===" in text and "=== run: hybrid (counterfactual) ===" in text
    assert "=== run: as_flown (self-replay) ===" in text
    assert "Table III. Attitude tracking" in text and "fidelity (rmse simulated vs recorded" in text
    assert "replay in attitude mode" in text and "disturbance: reconstructed from the log" in text
    # every replayed run says which tuning it flew (the self-replay flies the log's own gains)
    assert "tuning hybrid: as_logged (the controller's own gains, untuned)" in text
    assert "tuning as_flown: as_logged" in text
    assert "  the self-replay explains (ratio <= 0.3): " in text


def test_counterfactual_rows_are_marked_where_the_self_replay_does_not_explain_the_flight():
    """Self-replay ratio 0.2 on roll (explained) and 0.9 on pitch (not): the self-replay block names
    both; the counterfactual marks pitch, not roll, and says what its pitch numbers describe."""
    from types import SimpleNamespace

    from flightlog.app.commands.replay import _fidelity_lines
    from flightlog.app.replay_support import Support

    def entry(ratio):
        return {"rmse": ratio, "baseline_rmse": 1.0, "ratio": ratio, "tracking_rmse": 1.0, "n": 50, "unit": "deg"}

    support = Support({(1, "roll"): 0.2, (1, "pitch"): 0.9})
    flights = [SimpleNamespace(flight=SimpleNamespace(index=1))]

    def run(role):
        return SimpleNamespace(role=role, evaluation=SimpleNamespace(flights=flights), spread=None,
                               flight_fidelity=[{"roll": entry(0.2), "pitch": entry(0.9)}], flight_output_fidelity=[{}])

    own = "\n".join(_fidelity_lines(run("self_replay"), support))
    assert "the self-replay explains (ratio <= 0.3): roll; not (ratio): pitch 0.9" in own
    assert "not supported" not in own
    other = _fidelity_lines(run("counterfactual"), support)
    (roll,) = [line for line in other if line.lstrip().startswith("roll ")]
    (pitch,) = [line for line in other if line.lstrip().startswith("pitch ")]
    assert not roll.endswith("(not supported)") and pitch.endswith("(not supported)")
    assert other[-1].startswith("  not supported by this log on pitch: the self-replay does not reproduce")


def test_simulate_and_replay_name_the_matched_tuning_with_its_cost_and_margins(simulated, tmp_path, capsys):
    sim = tmp_path / "matched.bin"
    assert main(["simulate", "--scenario", "penstock", "--duration", "200", "--seed", "3", "--controller", "cascade-pid",
                 "--tuning", "matched", "--disturbance", "none", "--sensors", "ideal", "-o", str(sim)]) == 0
    err = capsys.readouterr().err
    assert "tuning cascade_pid: matched in the penstock environment (cost " in err and "plant variants all ok" in err
    truth = json.loads(sim.with_name("matched.truth.json").read_text())
    assert truth["tuning"]["tuning"] == "matched" and truth["tuning"]["budget"] > 0
    assert truth["tuning"]["margins"]["accepted"] and len(truth["tuning"]["margins"]["plant_tests"]) == 6
    assert main(["replay", str(simulated), "--json", "--mode", "attitude", "--controller", "hybrid", "--no-spreads",
                 "--tuning", "matched"]) == 0
    run = json.loads(capsys.readouterr().out)["runs"][1]
    assert run["name"] == "hybrid" and run["tuning"]["tuning"] == "matched" and run["tuning"]["cost"] > 0
    shared = set(run["tuning"]["gains"]) & set(run["gains"])
    assert shared and all(run["gains"][k] == pytest.approx(run["tuning"]["gains"][k]) for k in shared)  # flew them


def test_replay_with_a_vehicle_file_and_disturbance(simulated, tmp_path, capsys):
    vehicle = tmp_path / "v.toml"
    vehicle.write_text('name = "heavier"\nmass_kg = 6.0\n')
    assert main(["replay", str(simulated), "--json", "--controller", "hybrid", "--vehicle", str(vehicle),
                 "--disturbance", "torque:0.05,chimney:3", "--seed", "4"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["vehicle"]["source"] == "file" and doc["vehicle"]["identified"] is None
    assert doc["vehicle"]["simulated"]["name"] == "heavier" and doc["vehicle"]["simulated"]["mass_kg"] == 6.0
    assert doc["runs"][1]["fidelity"]["z"]["rmse"] > 0.0
    assert [m["kind"] for m in doc["disturbances"]["members"]] == ["torque", "chimney"] and doc["seed"] == 4


def test_replay_says_when_the_simulated_runs_fly_in_still_air(simulated, capsys):
    assert main(["replay", str(simulated), "--controller", "as-flown,hybrid", "--still-air"]) == 0
    text = capsys.readouterr().out
    assert "disturbance: not asked for" in text and "fly in still air" in text
    assert "as_flown (self-replay) not run" in text and "=== run: hybrid (still-air) ===" in text


def test_replay_writes_the_identified_vehicle_that_vehicle_reads_back(tmp_path):
    import dataclasses

    from flightlog.formats.dataflash_writer import write_dataflash
    from flightlog.replay.mission import fly
    from flightlog.replay.scenarios import outdoor_wind
    from flightlog.replay.vehicle import SIM_PARAMS, load_vehicle

    mission = fly(outdoor_wind(200.0), "as_flown", seed=1)
    frames = dict(mission.frames)
    parm = frames["PARM"]
    frames["PARM"] = parm[~parm["Name"].isin(list(SIM_PARAMS))].reset_index(drop=True)  # a log without FLOG_*
    path = tmp_path / "no_flog.bin"
    write_dataflash(path, frames)
    toml = tmp_path / "identified.toml"
    assert main(["replay", str(path), "--mode", "attitude", "--controller", "as-flown", "--no-spreads", "--quick",
                 "--write-vehicle", str(toml), "-o", str(tmp_path / "r.txt")]) == 0
    vehicle = load_vehicle(toml)
    text = toml.read_text()
    assert "prior:" in text and ("identified:" in text or "log:" in text)  # provenance in the comments
    assert vehicle.frame == "quad-x" and vehicle.drag_coeff_n_s_m == 0.0
    assert 0.1 < vehicle.hover_throttle < 0.9


@pytest.mark.parametrize("argv, message", [
    (["simulate", "--scenario", "mars", "-o", "x.bin"], "unknown scenario"),
    (["simulate", "--scenario", "penstock", "--controller", "lqr", "-o", "x.bin"], "unknown controller"),
    (["simulate", "--scenario", "penstock", "--duration", "10", "-o", "x.bin"], "at least 180"),
    (["simulate", "--scenario", "penstock", "--disturbance", "gale:3", "-o", "x.bin"], "unknown disturbance"),
])
def test_bad_arguments_are_one_line_usage_errors(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written into the repository
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x.bin").exists()


def test_help_documents_the_disturbance_spec(capsys):
    assert main(["replay", "--help"]) == 0
    text = capsys.readouterr().out
    assert "chimney:" in text and "dryden:" in text and "torque:" in text


def test_replay_of_a_log_without_setpoints_is_one_line_exit_1(tmp_path, capsys):
    from flightlog.formats.dataflash_writer import write_dataflash
    import pandas as pd

    path = tmp_path / "nothing.bin"
    write_dataflash(path, {"MSG": pd.DataFrame({"TimeUS": [1000], "Message": ["hello"], "time_s": [0.001]})})
    assert main(["replay", str(path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "attitude setpoints" in err[0]
