"""The replay fields in the batch store (schema version 3): per run, flight and axis the fidelity
(rmse, baseline_rmse, ratio, tracking_rmse, n) and the tracking spread, the run's role and the
identified vehicle with provenance; migration of a version 2 store from its stored documents;
``compare --metric ratio``."""

from __future__ import annotations

import json
import math
import sqlite3

import pytest

from flightlog.app.batch import schema
from flightlog.app.batch.comparison import NO_FIDELITY, compare_store
from flightlog.app.batch.replayrows import run_document
from flightlog.app.batch.results import LogTask, RunResult
from flightlog.app.batch.store import STATISTICS, ResultStore, _metric_tuples
from flightlog.app.batch.worker import evaluate_log
from flightlog.app.cli import main as cli_main
from flightlog.formats.dataflash_writer import write_dataflash

from helpers import TOOL, metrics_document, result, simulated_frames


def replay_document(ratio: float, *, role: str = "self_replay", flights: int = 1) -> dict:
    """A flightlog.replay/2 document with one run whose flights carry fidelity and spread."""
    run_flights = []
    for index in range(1, flights + 1):
        doc = metrics_document(1)["flights"][0]
        doc["index"] = index
        doc["fidelity"] = {axis: {"rmse": ratio * 2.0 * (k + 1), "baseline_rmse": 2.0 * (k + 1),
                                  "ratio": ratio, "tracking_rmse": 2.1 * (k + 1), "n": 500 + k, "unit": "deg"}
                           for k, axis in enumerate(("roll", "pitch"))}
        doc["spread"] = {"roll": {"tracking_rmse": 2.1, "low": 1.9, "high": 2.6, "variants": 6, "unit": "deg"}}
        doc["output_fidelity"] = {}
        run_flights.append(doc)
    vehicle = {"source": "identified", "simulated": {"name": "x"},
               "identified": {"frame": "quad-x", "estimates": {
                   "hover_throttle": {"value": 0.25, "low": 0.24, "high": 0.26, "unit": "1",
                                      "provenance": "identified", "source": "CTUN.ThO", "note": ""},
                   "mass_kg": {"value": 1.5, "low": 0.5, "high": 10.0, "unit": "kg", "provenance": "prior",
                               "source": "not in a log", "note": ""}}}}
    return {"schema": "flightlog.replay/2", "mode": "attitude", "vehicle": vehicle, "issues": [],
            "runs": [{"name": "as_flown", "role": role, "flights": run_flights, "gains": {}}]}


def _with_runs(sha: str, runs, **extra):
    base = result(sha, runs=())
    return type(base)(**{**base.__dict__, "runs": tuple(runs), **extra})


def _replay_run(ratio: float, name: str = "as_flown", role: str = "self_replay", flights: int = 1) -> RunResult:
    document = replay_document(ratio, role=role, flights=flights)
    run = dict(document["runs"][0], name=name)
    return RunResult(name, run_document(document, run), fidelity={})


def test_new_fields_round_trip(tmp_path):
    run = _replay_run(0.2, flights=2)
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.write_result(_with_runs("a" * 64, (RunResult("recorded", metrics_document(2)), run)))
        rows = store.fidelity_rows()
        runs = store.runs().set_index("name")
        estimates = store.vehicle_estimates()
        assert store.integrity_problems() == []
    assert runs.loc["as_flown", "role"] == "self_replay" and runs.loc["recorded", "role"] == "recorded"
    assert runs.loc["as_flown", "vehicle_source"] == "identified"
    assert len(rows) == 2 * 2 and set(rows["run"]) == {"as_flown"}
    for flight in run.document["flights"]:
        for axis, want in flight["fidelity"].items():
            got = rows[(rows["flight_index"] == flight["index"]) & (rows["axis"] == axis)].iloc[0]
            for field in ("rmse", "baseline_rmse", "ratio", "tracking_rmse", "n"):
                assert got[field] == want[field], (axis, field)
            assert got["unit"] == "deg" and got["phase"] == "replay"
            spread = flight["spread"].get(axis)
            if spread:
                assert (got["spread_low"], got["spread_high"], got["spread_variants"]) == (1.9, 2.6, 6)
            else:
                assert math.isnan(got["spread_low"]) and got["spread_variants"] == 0
    assert estimates.set_index("name").loc["hover_throttle", ["value", "low", "high", "provenance", "source"]].tolist() \
        == [0.25, 0.24, 0.26, "identified", "CTUN.ThO"]
    assert estimates.set_index("name").loc["mass_kg", "provenance"] == "prior"


def test_a_version_2_store_is_migrated_from_its_documents(tmp_path):
    db = tmp_path / "v2.sqlite"
    con = sqlite3.connect(db, isolation_level=None)
    con.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
    con.execute("BEGIN")
    for version in (1, 2):
        schema.MIGRATIONS[version](con)
    con.execute("INSERT INTO schema_version VALUES (2)")
    con.execute("INSERT INTO logs (id, sha256, tool_version, path, name, directory, n_flights, evaluated_at) "
                f"VALUES (1, '{'a' * 64}', '{TOOL}', '/l/a.bin', 'a.bin', '/l', 1, 'now')")
    # a replay/2 run stored by version 2: flights with fidelity and spread, no role / vehicle
    document = replay_document(0.4)
    old = {"schema": document["schema"], "mode": "attitude", "flights": document["runs"][0]["flights"], "issues": []}
    for run_id, name, doc in ((3, "recorded", metrics_document(1)), (4, "hybrid", old)):
        con.execute("INSERT INTO runs (id, log_id, name, document_json) VALUES (?, 1, ?, ?)",
                    (run_id, name, json.dumps(doc)))
        for row in _metric_tuples(run_id, doc):  # the metric rows version 2 wrote
            con.execute(f"INSERT INTO metrics (run_id, flight_index, flight_start_s, flight_end_s, phase, "
                        f"phase_start_s, phase_end_s, phase_source, axis, quantity, unit, desired, actual, scale, n, "
                        f"coverage, excluded, {', '.join(STATISTICS)}) VALUES ({', '.join('?' * len(row))})", row)
    con.execute("COMMIT")
    con.close()
    with ResultStore(db) as store:
        assert store.schema_version == schema.SCHEMA_VERSION == 3
        rows = store.fidelity_rows()
        assert rows[["run_id", "run", "axis", "ratio", "n"]].values.tolist() == [[4, "hybrid", "pitch", 0.4, 501],
                                                                                [4, "hybrid", "roll", 0.4, 500]]
        assert rows.set_index("axis").loc["roll", ["spread_low", "spread_high"]].tolist() == [1.9, 2.6]
        roles = store.runs().set_index("name")["role"]
        assert roles["recorded"] == "recorded" and roles.isna()["hybrid"]  # not stored before replay/2 said it
        assert store.vehicle_estimates().empty
        assert len(store.metric_rows()) == 2 * 4 and store.counts()["runs"] == 2
        assert store.integrity_problems() == []
        # a run added after the migration gets every field
        store.write_result(_with_runs("a" * 64, (_replay_run(0.1),)))
        assert store.runs().set_index("name").loc["as_flown", "role"] == "self_replay"
        assert len(store.vehicle_estimates()) == 2


def test_compare_on_the_self_replay_ratio(tmp_path):
    with ResultStore(tmp_path / "r.sqlite") as store:
        for i in range(6):
            stored = _with_runs(f"{i:064x}", (RunResult("recorded", metrics_document(1)), _replay_run(0.1 + i / 100)),
                                firmware=f"ArduCopter V4.{4 + i % 2}.0 (x)", firmware_version=f"4.{4 + i % 2}.0")
            store.write_result(stored)
        store.write_result(_with_runs("f" * 64, (RunResult("recorded", metrics_document(1)),)))  # no replay
        doc = compare_store(store, by="firmware", statistic="ratio", runs=["as_flown"])
    assert doc["statistic"] == "ratio"
    medians = {g["key"]: {m["axis"]: m["median"] for m in g["metrics"]} for g in doc["groups"]}
    assert medians == {"Copter 4.4.0 / as_flown": {"roll": pytest.approx(0.12), "pitch": pytest.approx(0.12)},
                       "Copter 4.5.0 / as_flown": {"roll": pytest.approx(0.13), "pitch": pytest.approx(0.13)}}
    assert {m["phase"] for g in doc["groups"] for m in g["metrics"]} == {"replay"}
    assert [e["reason"] for e in doc["excluded_logs"]] == [NO_FIDELITY]


def test_worker_stores_the_replay_fields_of_a_real_replay(tmp_path):
    """A simulated log through the batch worker and the store: the stored rows are the replay
    document's values (this log has no RATE outputs: the hybrid flies in still air, as the role says)."""
    pytest.importorskip("flightlog.replay.log_replay")
    log = tmp_path / "full.bin"
    write_dataflash(log, simulated_frames())
    done = evaluate_log(LogTask(str(log), "b" * 64, TOOL, runs=("recorded", "hybrid")))
    assert done.ok, getattr(done, "error", "")
    hybrid = next(run for run in done.runs if run.name == "hybrid")
    assert hybrid.document["role"] == "still_air" and hybrid.document["vehicle"]["source"] == "identified"
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.write_result(done)
        rows = store.fidelity_rows()
        estimates = store.vehicle_estimates().set_index("name")
        assert store.runs().set_index("name").loc["hybrid", "role"] == "still_air"
        assert store.integrity_problems() == []
    stored = {(r.flight_index, r.axis): r for r in rows.itertuples()}
    want = {(f["index"], axis): v for f in hybrid.document["flights"] for axis, v in f["fidelity"].items()}
    assert want and set(stored) == set(want)
    for key, v in want.items():
        assert (stored[key].rmse, stored[key].ratio, stored[key].n) == (v["rmse"], v["ratio"], v["n"])
    identified = hybrid.document["vehicle"]["identified"]["estimates"]
    assert set(estimates.index) == set(identified)
    assert all(estimates.loc[name, "provenance"] == e["provenance"] for name, e in identified.items())


def test_cli_compare_metric_ratio(tmp_path, capsys):
    db = tmp_path / "r.sqlite"
    with ResultStore(db) as store:
        for i in range(4):
            store.write_result(_with_runs(f"{i:064x}", (RunResult("recorded", metrics_document(1)),
                                                        _replay_run(0.2 + i / 100))))
    assert cli_main(["compare", "--db", str(db), "--metric", "ratio", "--by", "run", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["statistic"] == "ratio" and [g["key"] for g in doc["groups"]] == ["as_flown"]


def test_compare_notes_counterfactuals_the_self_replay_does_not_explain(tmp_path):
    """hybrid's tracking metrics are compared as before, with a note on those whose flight and axis
    the stored self-replay does not explain (pitch ratio 0.5 > 0.3 here; roll 0.2 explains)."""
    run = _replay_run(0.2)
    run.document["flights"][0]["fidelity"]["pitch"]["ratio"] = 0.5
    with ResultStore(tmp_path / "r.sqlite") as store:
        for i in range(3):
            store.write_result(_with_runs(f"{i:064x}", (RunResult("recorded", metrics_document(1)), run,
                                                        RunResult("hybrid", metrics_document(1, error=0.2)))))
        doc = compare_store(store, by="run")
        assert sorted(g["key"] for g in doc["groups"]) == ["as_flown", "hybrid", "recorded"]
        # per log: hybrid has roll and pitch in two phases; the pitch ones are not explained
        assert any(n.startswith("6 of 12 counterfactual metric(s) (hybrid) are on flights and axes the stored "
                                "self-replay does not explain") for n in doc["notes"])
    with ResultStore(tmp_path / "bare.sqlite") as store:  # no self-replay stored: nothing is explained
        store.write_result(_with_runs("a" * 64, (RunResult("recorded", metrics_document(1)),
                                                 RunResult("hybrid", metrics_document(1, error=0.2)))))
        assert any(n.startswith("4 of 4 counterfactual") for n in compare_store(store, by="run")["notes"])
    with ResultStore(tmp_path / "none.sqlite") as store:  # no replay: no note
        store.write_result(_with_runs("b" * 64, (RunResult("recorded", metrics_document(1)),)))
        assert not any("counterfactual" in n for n in compare_store(store, by="run")["notes"])
