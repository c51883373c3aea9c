"""``flightlog compare`` on stored results: groups (firmware by version, gains by their values,
runs, seeds), the document's contract (schema flightlog.compare/2, method, excluded logs), the
store's replicate and run dimensions, and the terminal and HTML views."""

from __future__ import annotations

import json
import re
import sqlite3

import pytest

from flightlog.app.batch import ResultStore, RunResult
from flightlog.app.batch.comparison import SCHEMA, compare_store
from flightlog.app.batch.group_names import firmware_group, name_sort_key, names_by_difference
from flightlog.app.batch.replicate import replicate_from_truth, replicate_of, truth_file
from flightlog.app.cli import main
from helpers import TOOL, metrics_document, result, write_synthetic_flight


def compare_json(capsys, *args) -> dict:
    capsys.readouterr()
    assert main(["compare", *args, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def group_tests(doc: dict, group: str) -> list[dict]:
    return [t for t in doc["tests"] if t["group"] == group]


# --------------------------------------------------------------------------- synthetic groups, end to end
@pytest.fixture(scope="module")
def synthetic_db(tmp_path_factory):
    """Four batches of seven flights: gain set 1 (0.3 deg error), gain set 2 (0.8 deg error) and
    two seed sets of the same setup (0.5 deg error, same gains)."""
    root = tmp_path_factory.mktemp("synthetic")
    db = root / "r.sqlite"
    setups = {"gains1": dict(error_deg=0.3, gain=0.135, seed=0), "gains2": dict(error_deg=0.8, gain=0.09, seed=100),
              "seedsA": dict(error_deg=0.5, gain=0.11, seed=200), "seedsB": dict(error_deg=0.5, gain=0.11, seed=300)}
    for label, setup in setups.items():
        folder = root / label
        folder.mkdir()
        for i in range(7):
            write_synthetic_flight(folder / f"{label}_{i}.bin", error_deg=setup["error_deg"], gain=setup["gain"],
                                   seed=setup["seed"] + i, duration_s=20.0)
        assert main(["batch", str(folder), "--db", str(db), "--label", label, "--jobs", "2", "--no-progress"]) == 0
    return db


def test_compare_finds_the_gain_difference(synthetic_db, capsys):
    doc = compare_json(capsys, "--db", str(synthetic_db), "--by", "label", "--baseline", "gains1")
    assert doc["schema"] == SCHEMA == "flightlog.compare/2"
    assert [g["key"] for g in doc["groups"]] == ["gains1", "gains2", "seedsA", "seedsB"]
    assert all(g["n_logs"] == 7 and g["n_units"] == 7 and g["flights"] == 7 for g in doc["groups"])
    found = {(t["phase"], t["axis"]) for t in doc["significant"] if t["group"] == "gains2"}
    for phase in ("takeoff", "flight", "land"):
        for axis in ("roll", "pitch", "yaw"):
            assert (phase, axis) in found
    assert all(t["difference"] > 0 and t["difference_ci_low"] > 0 for t in doc["significant"] if t["group"] == "gains2")
    assert all(t["design"] == "unpaired" and t["test"] == "Mann-Whitney U" for t in doc["tests"])
    assert not any(t["axis"] == "alt" for t in doc["significant"])  # altitude tracking was the same
    # one family: every in-family test of every group, adjusted together
    assert doc["method"]["n_tests"] == sum(t["in_family"] for t in doc["tests"]) > 2 * 9
    assert f"over all {doc['method']['n_tests']} tests" in doc["method"]["adjustment"]
    gains = {d["name"]: d["values"] for d in doc["param_differences"]}
    assert gains["ATC_RAT_RLL_P"]["gains1"] == [pytest.approx(0.135)]
    assert gains["ATC_RAT_RLL_P"]["gains2"] == [pytest.approx(0.09)]
    roll = next(m for m in doc["groups"][0]["metrics"] if (m["phase"], m["axis"]) == ("flight", "roll"))
    assert roll["ci_low"] <= roll["median"] <= roll["ci_high"] and roll["ci_coverage"] >= 0.95
    assert len(roll["values"]) == len(roll["unit_values"]) == 7


def test_compare_finds_nothing_between_two_seed_sets(synthetic_db, capsys):
    doc = compare_json(capsys, "--db", str(synthetic_db), "--by", "label", "--baseline", "seedsA")
    assert not [t for t in doc["significant"] if t["group"] == "seedsB"]
    assert sum(t["in_family"] for t in group_tests(doc, "seedsB")) >= 9


def test_gain_groups_are_named_by_the_gains_that_differ(synthetic_db, capsys):
    doc = compare_json(capsys, "--db", str(synthetic_db), "--by", "gains")
    keys = [g["key"] for g in doc["groups"]]
    assert keys == ["ATC_RAT_RLL_P 0.09 (+1 more)", "ATC_RAT_RLL_P 0.11 (+1 more)", "ATC_RAT_RLL_P 0.135 (+1 more)"]
    assert [g["n_logs"] for g in doc["groups"]] == [7, 14, 7]
    assert doc["baseline"] == "ATC_RAT_RLL_P 0.11 (+1 more)" and doc["baseline_rule"] == "largest"
    assert all(re.fullmatch(r"gains hash [0-9a-f]{16}", g["detail"][0]) for g in doc["groups"])
    params = compare_json(capsys, "--db", str(synthetic_db), "--by", "params")
    assert [g["key"] for g in params["groups"]] == keys  # the gains are the only tuning that differs


def test_compare_text_and_html(synthetic_db, capsys, tmp_path):
    capsys.readouterr()
    assert main(["compare", "--db", str(synthetic_db), "--by", "label", "--baseline", "gains1"]) == 0
    text = capsys.readouterr().out
    assert "group (* = baseline)" in text and "* gains1" in text and "replicates" in text
    assert re.search(r"flight / roll angle \[deg\]", text)
    assert "p adj: Holm" in text and "Mann-Whitney U" in text and "Wilcoxon signed-rank" in text
    assert re.search(r"gains2: flight roll angle higher: 0\.\d+ \[0\.\d+, 0\.\d+\] \(median 0\.\d+ vs 0\.\d+, "
                     r"\+\d+ %\); 7 vs 7, effect 1\.0, p adj [\d.e-]+ \(p 5\.8e-04 = the floor of 7 vs 7\)", text)
    assert "ATC_RAT_RLL_P" in text
    page = tmp_path / "compare.html"
    assert main(["compare", "--db", str(synthetic_db), "--by", "label", "-o", str(page)]) == 0
    html = page.read_text()
    assert html.startswith("<!DOCTYPE html>") and "<svg class=\"box\"" in html
    assert html.count('data-phase="flight" data-axis="roll"') == 1
    method = html[html.index('id="method"'):html.index('id="findings"')]
    assert "per-replicate aggregation" in method and "Holm" in method and "order statistics" in method
    assert 'class="flight"' in html  # every flight drawn under the per-replicate box
    assert not re.search(r"(src|href)=\"(https?:)?//", html)  # nothing fetched from the network
    assert "@media print" in html


def test_html_escapes_text_from_the_database(tmp_path):
    folder = tmp_path / "logs"
    folder.mkdir()
    for i in range(2):
        write_synthetic_flight(folder / f"f{i}.bin", seed=i, duration_s=15.0,
                               firmware="ArduCopter V4.5.7 (<script>x</script>)")
    db = tmp_path / "r.sqlite"
    assert main(["batch", str(folder), "--db", str(db), "--label", "<b>lab</b>", "--jobs", "0", "--no-progress"]) == 0
    page = tmp_path / "c.html"
    assert main(["compare", "--db", str(db), "--by", "label", "-o", str(page)]) == 0
    html = page.read_text()
    assert "<b>lab</b>" not in html and "&lt;b&gt;lab&lt;/b&gt;" in html
    assert main(["compare", "--db", str(db), "--by", "firmware", "-o", str(page)]) == 0
    assert "<script>x" not in page.read_text()


def test_compare_logs_directly_and_usage_errors(tmp_path, capsys):
    folder = tmp_path / "logs"
    folder.mkdir()
    for i in range(2):
        write_synthetic_flight(folder / f"f{i}.bin", seed=i, duration_s=15.0)
    (folder / "f0.html").write_text("<html>report of f0</html>")  # a per-log report beside its log
    doc = compare_json(capsys, str(folder), "--jobs", "0")
    assert [g["key"] for g in doc["groups"]] == ["Copter 4.5.7"]
    assert doc["groups"][0]["detail"] == ["ArduCopter V4.5.7 (2a3dc4b7)"]
    reports = {log["name"]: log["report"] for log in doc["groups"][0]["logs"]}
    assert reports == {"f0.bin": str(folder / "f0.html"), "f1.bin": None}
    doc = compare_json(capsys, str(folder), "--jobs", "0", "--by", "dir")
    assert [g["key"] for g in doc["groups"]] == [str(folder)]
    assert main(["compare", "--db", str(tmp_path / "missing.sqlite")]) == 2
    assert main(["compare", str(folder), "--db", str(tmp_path / "x.sqlite")]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["compare", str(folder), "--jobs", "0", "--alpha", "1.5"]) == 2
    assert "--alpha must be between 0 and 1" in capsys.readouterr().err
    assert main(["compare", str(folder), "--jobs", "0", "--seed", "3", "--json"]) == 0
    assert "--seed is ignored" in capsys.readouterr().err  # the bootstrap is gone; said, not silently dropped
    doc = compare_json(capsys, str(folder), "--jobs", "0", "--adjust", "bh")
    assert doc["method"]["adjustment_method"] == "bh"


# --------------------------------------------------------------------------- groups
def test_firmware_groups_are_versions_and_keep_the_strings_as_detail():
    assert firmware_group("ArduCopter V3.2.1-rc1 (0c3f43b2)")[0] == "Copter 3.2.1-rc1"
    assert firmware_group("APM:Copter V3.2.1-rc1 (deadbeef)")[0] == "Copter 3.2.1-rc1"
    assert firmware_group("APM:Copter V3.3-dev (ae3192b8)")[0] == "Copter 3.3.0-dev"
    assert firmware_group("ArduCopter V3.2 (c8e0f3e1)")[0] == "Copter 3.2.0"
    assert firmware_group("ArduPlane V3.1.2beta1 (834f90e8)")[0] == "Plane 3.1.2-beta1"
    assert firmware_group("unknown")[0] == firmware_group(None)[0] == "unknown firmware"
    assert firmware_group("PX4 v1.14")[0] == "PX4 v1.14"
    ordered = sorted(["ArduCopter V3.10.0", "ArduCopter V3.9.1", "ArduCopter V3.9.1-rc2", "ArduCopter V3.9.1-rc10",
                      "ArduCopter V3.9.1-dev"], key=lambda s: firmware_group(s)[1])
    assert ordered == ["ArduCopter V3.9.1-dev", "ArduCopter V3.9.1-rc2", "ArduCopter V3.9.1-rc10",
                       "ArduCopter V3.9.1", "ArduCopter V3.10.0"]


def test_firmware_comparison_merges_builds_of_one_version(tmp_path, capsys):
    folder = tmp_path / "logs"
    folder.mkdir()
    for i, fw in enumerate(["ArduCopter V3.2.1-rc1 (0c3f43b2)", "APM:Copter V3.2.1-rc1 (deadbeef)",
                            "ArduCopter V3.2.1 (36b405fb)"]):
        write_synthetic_flight(folder / f"f{i}.bin", seed=i, duration_s=15.0, firmware=fw)
    doc = compare_json(capsys, str(folder), "--jobs", "0", "--by", "firmware")
    groups = {g["key"]: g for g in doc["groups"]}
    assert list(groups) == ["Copter 3.2.1-rc1", "Copter 3.2.1"]
    assert groups["Copter 3.2.1-rc1"]["detail"] == ["APM:Copter V3.2.1-rc1 (deadbeef)", "ArduCopter V3.2.1-rc1 (0c3f43b2)"]
    assert groups["Copter 3.2.1-rc1"]["n_logs"] == 2 and doc["baseline"] == "Copter 3.2.1-rc1"


def test_parameter_sets_are_named_by_their_differences():
    names = names_by_difference({"h1": {"ATC_RAT_RLL_P": 0.135, "ATC_ANG_RLL_P": 4.5, "MOT_SPIN_MIN": 0.15},
                                 "h2": {"ATC_RAT_RLL_P": 0.09, "ATC_ANG_RLL_P": 4.5, "MOT_SPIN_MIN": 0.12},
                                 "h3": {"ATC_RAT_RLL_P": 0.09, "ATC_ANG_RLL_P": 6.0}}, prefix="gains")
    # as few as tell the sets apart, rate gains first, then angle gains, then the rest
    assert names == {"h1": "ATC_RAT_RLL_P 0.135 (+2 more)", "h2": "ATC_RAT_RLL_P 0.09, ATC_ANG_RLL_P 4.5 (+1 more)",
                     "h3": "ATC_RAT_RLL_P 0.09, ATC_ANG_RLL_P 6 (+1 more)"}
    # a set names the gains it has (old firmware: RATE_/STB_ names), not the ones it lacks
    old_new = names_by_difference({"new": {"ATC_RAT_RLL_P": 0.135}, "old": {"RATE_RLL_P": 0.15, "STB_RLL_P": 4.5},
                                   "none": {}}, prefix="gains")
    assert old_new == {"new": "ATC_RAT_RLL_P 0.135 (+2 more)", "old": "RATE_RLL_P 0.15 (+2 more)", "none": "no gains logged"}
    many = {f"h{i}": {f"ATC_RAT_RLL_{k}": float(i == j) for j, k in enumerate("PIDQRS")} for i in range(6)}
    assert len(set(names_by_difference(many, prefix="gains").values())) == 6  # unique (the key added if need be)
    assert names_by_difference({"only": {"A": 1.0}}, prefix="gains") == {"only": "gains only"}
    assert sorted(["P 0.2", "P 0.14", "P absent", "P 0.036"], key=name_sort_key) == ["P 0.036", "P 0.14", "P 0.2",
                                                                                     "P absent"]


# --------------------------------------------------------------------------- pairing from the store
def _store_with_replays(tmp_path, n_logs: int):
    store = ResultStore(tmp_path / "r.sqlite")
    for i in range(n_logs):
        stored = result(f"{i:064x}", runs=())
        runs = (RunResult("recorded", metrics_document(1, error=1.0 + i / 10)),
                RunResult("hybrid", metrics_document(2, error=0.1 + i / 100)))  # one extra flight
        store.write_result(type(stored)(**{**stored.__dict__, "runs": runs}))
    return store


def test_replays_of_the_same_flights_are_paired(tmp_path):
    with _store_with_replays(tmp_path, 8) as store:
        doc = compare_store(store, by="run")
    assert {g["key"]: g["flights"] for g in doc["groups"]} == {"recorded": 8, "hybrid": 8}
    assert any("left out" in note for note in doc["notes"])  # the extra replay flight
    assert doc["baseline"] == "recorded"
    hybrid = group_tests(doc, "hybrid")
    assert len(hybrid) == 4 and all(t["design"] == "paired" and t["n"] == 8 for t in hybrid)
    assert all(t["p_value"] == pytest.approx(2 / 2 ** 8) and t["difference"] < 0 for t in hybrid)
    # Holm over the 4 tests: 4 x 0.0078 = 0.031
    assert all(t["significant"] and t["p_adjusted"] == pytest.approx(4 * 2 / 2 ** 8) for t in hybrid)


def test_few_replays_are_reported_but_not_tested(tmp_path):
    with _store_with_replays(tmp_path, 3) as store:
        doc = compare_store(store, by="run")
    hybrid = group_tests(doc, "hybrid")
    assert all(not t["in_family"] and t["note"].startswith("too few: with 3 pair(s)") for t in hybrid)
    assert doc["method"]["n_tests"] == 0 and not doc["significant"]


def write_simulated(folder, label: str, seeds, error_deg: float):
    """Synthetic flights with a simulator truth file beside each (scenario + seed)."""
    folder.mkdir(parents=True)
    for seed in seeds:
        log = write_synthetic_flight(folder / f"{label}_{seed}.bin", seed=seed, error_deg=error_deg, duration_s=20.0)
        truth_file(log).write_text(json.dumps({"seed": seed, "scenario": {"name": "penstock", "duration_s": 300.0},
                                               "disturbances": {"members": []}, "controller": label}))


def test_simulated_seeds_pair_across_controllers(tmp_path, capsys):
    db = str(tmp_path / "r.sqlite")
    write_simulated(tmp_path / "a", "a", range(1, 7), 0.3)
    write_simulated(tmp_path / "b", "b", range(1, 7), 0.6)
    write_simulated(tmp_path / "c", "c", range(101, 107), 0.3)
    for label in "abc":
        assert main(["batch", str(tmp_path / label), "--db", db, "--label", label, "--jobs", "0", "--no-progress"]) == 0
    with ResultStore(db) as store:
        assert sorted(store.logs()["replicate"].str.extract(r"seed (\d+)")[0].astype(int)) == sorted(
            [*range(1, 7), *range(1, 7), *range(101, 107)])
    doc = compare_json(capsys, "--db", db, "--by", "label", "--baseline", "a", "--phases", "flight", "--axes", "roll")
    (b,), (c,) = group_tests(doc, "b"), group_tests(doc, "c")
    assert b["design"] == "paired" and b["n"] == 6 and b["p_value"] == pytest.approx(2 / 2 ** 6)
    assert c["design"] == "unpaired" and (c["n"], c["n_baseline"]) == (6, 6)
    logs = doc["groups"][0]["logs"]
    assert all(log["replicate"].startswith("penstock seed ") for log in logs)


def test_replicates_from_truth_files(tmp_path):
    truth = {"seed": 3, "scenario": {"name": "penstock"}, "disturbances": {"members": [{"kind": "torque"}]}}
    name = replicate_from_truth(truth)
    assert re.fullmatch(r"penstock seed 3 \([0-9a-f]{8}\)", name)
    assert replicate_from_truth({**truth, "controller": "other", "vehicle": {"mass_kg": 6.6}}) == name
    assert replicate_from_truth({**truth, "seed": 4}) != name
    assert replicate_from_truth({**truth, "disturbances": {}}) != name
    for bad in (None, [], {"seed": "3", "scenario": {"name": "x"}}, {"seed": True, "scenario": {"name": "x"}},
                {"seed": 3, "scenario": {}}):
        assert replicate_from_truth(bad) == ""
    log = tmp_path / "m.bin"
    assert truth_file(log) == tmp_path / "m.truth.json"
    assert replicate_of(log) == ""  # no truth file: a real log, its own replicate
    truth_file(log).write_text("{not json")
    assert replicate_of(log) == ""


# --------------------------------------------------------------------------- logs in no group
def test_logs_without_a_flight_are_named_in_the_notes(tmp_path, capsys):
    with ResultStore(tmp_path / "r.sqlite") as store:
        for i in range(3):
            store.write_result(result(f"{i:064x}", path=f"/logs/good{i}.bin"))
        store.write_result(result("e" * 64, path="/logs/bench_test.bin", n_flights=0))
        no_pairs = result("f" * 64, path="/logs/no_pairs.bin")
        document = {"schema": "flightlog.metrics/1", "issues": [],
                    "flights": [{"index": 1, "start_s": 0.0, "end_s": 9.0, "phases": []}]}
        store.write_result(type(no_pairs)(**{**no_pairs.__dict__, "runs": (RunResult("recorded", document),)}))
        replay_only = result("d" * 64, path="/logs/replay_only.bin")
        store.write_result(type(replay_only)(**{**replay_only.__dict__, "runs": (
            RunResult("recorded", document), RunResult("hybrid", metrics_document(1)))}))
        doc = compare_store(store, by="label")
        assert {e["name"]: e["reason"] for e in doc["excluded_logs"]} == {
            "bench_test.bin": "no flight (no armed interval with lift-off)",
            "no_pairs.bin": "flights without a tracking metric (no desired/actual pair in them)",
            "replay_only.bin": "replay metrics only: the recorded flights have no metric for the same phases and axes"}
        assert any("bench_test.bin" in n and "no flight" in n for n in doc["notes"])
        assert any("no_pairs.bin" in n for n in doc["notes"])
        filtered = compare_store(store, by="label", axes=["roll"], phases=["takeoff"])
        assert len(filtered["excluded_logs"]) == 3


# --------------------------------------------------------------------------- store schema 2
def test_a_version_1_database_is_migrated_with_its_data(tmp_path):
    from flightlog.app.batch import schema

    db = tmp_path / "v1.sqlite"
    con = sqlite3.connect(db)
    con.execute("CREATE TABLE schema_version (version INTEGER NOT NULL)")
    for statement in schema._SCHEMA_V1.split(";"):
        if statement.strip():
            con.execute(statement)
    con.execute("INSERT INTO schema_version VALUES (1)")
    con.execute("INSERT INTO logs (id, sha256, tool_version, path, name, directory, n_flights, evaluated_at) "
                f"VALUES (1, '{'a' * 64}', '{TOOL}', '/l/a.bin', 'a.bin', '/l', 1, 'now')")
    con.execute("INSERT INTO runs (id, log_id, name, document_json) VALUES (7, 1, 'recorded', '{}')")
    con.execute("INSERT INTO metrics (run_id, flight_index, phase, axis, quantity, mean_abs_error) "
                "VALUES (7, 1, 'flight', 'roll', 'angle', 0.5)")
    con.commit()
    con.close()
    with ResultStore(db) as store:
        assert store.schema_version == schema.SCHEMA_VERSION == 3
        rows = store.metric_rows()
        assert rows[["run_id", "run", "tuning", "robustness", "mean_abs_error"]].values.tolist() == [
            [7, "recorded", "", "", 0.5]]
        assert rows["replicate"].isna().all()
        assert store._con.execute("PRAGMA foreign_keys").fetchone()[0] == 1


def test_runs_of_one_controller_differ_by_tuning_and_robustness(tmp_path):
    base = result("b" * 64, runs=())
    runs = tuple(RunResult("hybrid", metrics_document(1, error=e), tuning=t, robustness=r)
                 for e, t, r in ((0.1, "matched", ""), (0.2, "matched", "inertia-40%"), (0.3, "as_logged", "")))
    with ResultStore(tmp_path / "r.sqlite") as store:
        store.write_result(type(base)(**{**base.__dict__, "runs": (RunResult("recorded", metrics_document(1)), *runs)}))
        store.write_result(type(base)(**{**base.__dict__, "runs": runs}))  # stored once
        assert sorted(store.runs()[["name", "tuning", "robustness"]].itertuples(index=False, name=None)) == [
            ("hybrid", "as_logged", ""), ("hybrid", "matched", ""), ("hybrid", "matched", "inertia-40%"),
            ("recorded", "", "")]
        by_run = compare_store(store, by="run")
        by_tuning = compare_store(store, by="tuning")
        by_robustness = compare_store(store, by="robustness")
    assert [g["key"] for g in by_run["groups"]] == ["recorded", "hybrid (as_logged)", "hybrid (matched)",
                                                    "hybrid (matched, inertia-40%)"]
    assert [g["key"] for g in by_tuning["groups"]] == ["as flown", "as_logged / hybrid", "matched / hybrid",
                                                       "matched / hybrid (inertia-40%)"]
    assert [g["key"] for g in by_robustness["groups"]] == ["nominal", "nominal / hybrid (as_logged)",
                                                           "nominal / hybrid (matched)", "inertia-40% / hybrid (matched)"]


# --------------------------------------------------------------------------- simulated controllers
SIMULATED_SEEDS = 8  # 8 pairs: p >= 2 / 2^8 = 0.0078; Holm over the 4 tests of 2 cells x 2 groups: 0.031


@pytest.fixture(scope="module")
def simulated_db(tmp_path_factory):
    """Penstock missions flown by the simulator: hybrid (seeds 1-8), cascade PID (the same seeds)
    and hybrid again with other seeds (11-18), each set batched under its own label; the
    simulator's truth files make the seed the replicate."""
    import importlib.util

    if importlib.util.find_spec("flightlog.app.commands.simulate") is None:
        pytest.skip("flightlog simulate is not available")
    root = tmp_path_factory.mktemp("simulated")
    db = root / "r.sqlite"
    sets = {"hybrid": ("hybrid", 1), "cascade": ("cascade-pid", 1), "hybrid-seeds2": ("hybrid", 11)}
    for label, (controller, first_seed) in sets.items():
        folder = root / label
        folder.mkdir()
        for seed in range(first_seed, first_seed + SIMULATED_SEEDS):
            assert main(["simulate", "--scenario", "penstock", "--seed", str(seed), "--duration", "180",
                         "--controller", controller, "-o", str(folder / f"{label}_{seed}.bin")]) == 0
        assert main(["batch", str(folder), "--db", str(db), "--label", label, "--jobs", "2", "--no-progress"]) == 0
    return db


def test_simulated_controllers_are_paired_by_seed(simulated_db, capsys):
    doc = compare_json(capsys, "--db", str(simulated_db), "--by", "label", "--baseline", "hybrid",
                       "--phases", "flight", "--axes", "roll,yaw")
    assert {g["key"]: g["n_units"] for g in doc["groups"]} == {"cascade": 8, "hybrid": 8, "hybrid-seeds2": 8}
    cascade, seeds2 = group_tests(doc, "cascade"), group_tests(doc, "hybrid-seeds2")
    assert all(t["design"] == "paired" and t["n"] == SIMULATED_SEEDS for t in cascade)
    assert all(t["design"] == "unpaired" for t in seeds2)
    assert all(t["significant"] and t["difference_ci_low"] > 0 for t in cascade)  # cascade PID tracks attitude worse
    assert not any(t["significant"] for t in seeds2)
    # every cell: Holm over ~50 tests needs p <= 0.001 first, 8 pairs give at best 0.0078; the
    # comparison says the number of seeds, not the data, limits it
    doc = compare_json(capsys, "--db", str(simulated_db), "--by", "label", "--baseline", "hybrid")
    assert not any(t["significant"] for t in group_tests(doc, "cascade"))
    assert any(note.startswith("cascade: ") and "smallest p their n can give" in note for note in doc["notes"])
