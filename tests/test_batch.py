"""``flightlog batch``: discovery by content, resumable runs, failures recorded, Dask = local pool."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import REPO
from helpers import write_synthetic_flight
from flightlog.app.batch import ResultStore, discover_logs, run_batch
from flightlog.app.cli import main


def make_log_dir(root: Path, count: int, **kw) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    for i in range(count):
        write_synthetic_flight(root / f"flight_{i:02d}.bin", seed=i, **kw)
    return root


def cli_env() -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def stored_rows(db: Path) -> pd.DataFrame:
    """Stored metrics without row ids or timings, sorted: what two runs must agree on."""
    with ResultStore(db) as store:
        rows = store.metric_rows()
    keep = ["sha256", "path", "firmware", "param_hash", "gains_hash", "label", "run", "flight_index", "phase",
            "axis", "quantity", "n", "mean_abs_error", "std_error", "rmse", "bias", "max_abs_error"]
    return rows[keep].sort_values(keep[:11]).reset_index(drop=True)


# --------------------------------------------------------------------------- discovery
def test_discovery_goes_by_content_not_names(tmp_path):
    logs = tmp_path / "logs"
    (logs / "nested" / "deep").mkdir(parents=True)
    write_synthetic_flight(logs / "nested" / "deep" / "flight.txt")  # a log, whatever its name
    (logs / "notes.bin").write_bytes(b"not a log at all\n" * 50)
    (logs / "empty.BIN").write_bytes(b"")
    (logs / "report.html").write_text("<html>a report, not a log</html>")
    (tmp_path / "nothing_here").mkdir()
    junk = tmp_path / "random.bin"
    junk.write_bytes(np.random.default_rng(1).bytes(4096))
    found = discover_logs([logs, tmp_path / "nothing_here", junk, tmp_path / "missing.bin", logs])
    assert [Path(f.path).name for f in found.logs] == ["flight.txt"]
    assert found.logs[0].format == "dataflash"
    assert found.ignored == 1  # report.html: not named like a log, passed over (and counted)
    reasons = {Path(r.path).name: r.reason for r in found.rejected}
    # named like logs inside the walked directory but not logs: failures, never passed over
    assert reasons["notes.bin"].startswith("is not an ArduPilot log") and "named like a log" in reasons["notes.bin"]
    assert reasons["empty.BIN"] == "is empty (0 bytes) (named like a log)"
    assert len(found.rejected) == 5  # notes.bin and empty.BIN once each, though `logs` is given twice
    assert reasons["nothing_here"] == "directory contains no log files"
    assert "not an ArduPilot log" in reasons["random.bin"]
    assert reasons["missing.bin"] == "no such file or directory"


# --------------------------------------------------------------------------- CLI batch
def test_batch_records_failures_and_skips_what_is_stored(tmp_path, capsys):
    logs = make_log_dir(tmp_path / "logs", 3)
    junk = tmp_path / "junk.bin"
    junk.write_bytes(np.random.default_rng(2).bytes(2048))
    empty = tmp_path / "empty.bin"
    empty.write_bytes(b"")
    db = tmp_path / "r.sqlite"
    code = main(["batch", str(logs), str(junk), str(empty), "--db", str(db), "--jobs", "0", "--label", "A",
                 "--no-progress"])
    out = capsys.readouterr().out
    assert code == 3
    assert "3 evaluated, 0 skipped, 2 log(s) failed in" in out
    assert f"{junk}: is not an ArduPilot log" in out and f"{empty}: is empty (0 bytes)" in out
    with ResultStore(db) as store:
        counts = store.counts()
        assert counts["logs"] == 3 and counts["runs"] == 3 and counts["failures"] == 2
        logs_table = store.logs()
        assert set(logs_table["label"]) == {"A"}
        assert set(logs_table["firmware"]) == {"ArduCopter V4.5.7 (2a3dc4b7)"}
        assert logs_table["sha256"].str.len().eq(64).all()
        assert store.params()[int(logs_table["id"].iloc[0])]["ATC_RAT_RLL_P"] == pytest.approx(0.135)
        rows = store.metric_rows()
        assert {"takeoff", "flight", "land"} <= set(rows["phase"])
        assert {"roll", "pitch", "yaw"} <= set(rows["axis"])
        assert store.integrity_problems() == []
    # the rerun skips the three stored logs and retries only the failures
    code = main(["batch", str(logs), "--db", str(db), "--jobs", "0", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 0 and "0 evaluated, 3 skipped, 0 log(s) failed in" in out
    with ResultStore(db) as store:
        assert store.counts() == counts


def test_resume_after_the_batch_is_killed(tmp_path):
    logs = make_log_dir(tmp_path / "logs", 10, duration_s=60.0)
    db = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "flightlog", "batch", str(logs), "--db", str(db), "--jobs", "1", "--no-progress"]
    proc = subprocess.Popen(cmd, cwd=tmp_path, env=cli_env(), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    committed = 0
    deadline = time.monotonic() + 60
    try:
        while committed == 0 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
            try:
                con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
                committed = con.execute("SELECT COUNT(*) FROM logs").fetchone()[0]
                con.close()
            except sqlite3.OperationalError:  # not created yet
                committed = 0
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its pool worker, mid-run
        proc.wait(10)
    assert committed >= 1, proc.stderr.read().decode()
    with ResultStore(db) as store:
        assert store.integrity_problems() == []
        interrupted = store.counts()
    assert 1 <= interrupted["logs"] < 10, "the batch finished before it could be interrupted"
    rerun = subprocess.run(cmd, cwd=tmp_path, env=cli_env(), capture_output=True, text=True, timeout=120)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{10 - interrupted['logs']} evaluated, {interrupted['logs']} skipped, 0 log(s) failed" in rerun.stdout
    with ResultStore(db) as store:
        assert store.integrity_problems() == []
        counts = store.counts()
        assert counts["logs"] == 10 and counts["runs"] == 10
        assert store.logs()["path"].nunique() == 10


def test_two_batches_on_the_same_database_at_once(tmp_path):
    logs = make_log_dir(tmp_path / "logs", 4, duration_s=20.0)
    db = tmp_path / "r.sqlite"
    cmd = [sys.executable, "-m", "flightlog", "batch", str(logs), "--db", str(db), "--jobs", "0", "--no-progress"]
    procs = [subprocess.Popen(cmd, cwd=tmp_path, env=cli_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
             for _ in range(2)]
    outcomes = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outcomes
    with ResultStore(db) as store:
        assert store.integrity_problems() == []
        assert store.counts()["logs"] == 4 and store.counts()["runs"] == 4
    rows = stored_rows(db)
    assert not rows.duplicated(["sha256", "run", "flight_index", "phase", "axis", "quantity"]).any()
    assert rows.groupby("sha256").size().nunique() == 1  # every log has all its rows


def test_dask_cluster_stores_the_same_results_as_the_local_pool(tmp_path, capsys):
    distributed = pytest.importorskip("distributed")
    logs = make_log_dir(tmp_path / "logs", 4)
    (tmp_path / "logs" / "junk.bin").write_bytes(b"\xa3\x95" + bytes(500))  # sniffs as DataFlash, is not
    pool_db, dask_db = tmp_path / "pool.sqlite", tmp_path / "dask.sqlite"
    assert main(["batch", str(logs), "--db", str(pool_db), "--jobs", "2", "--label", "L", "--no-progress"]) == 3
    pool_out = capsys.readouterr().out
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False, protocol="tcp://",
                                  dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        assert address.startswith("tcp://")
        assert main(["batch", str(logs), "--db", str(dask_db), "--scheduler", address, "--label", "L",
                     "--no-progress"]) == 3
    dask_out = capsys.readouterr().out
    assert f"on dask {address}" in dask_out and "on 2 processes" in pool_out
    for out in (pool_out, dask_out):
        assert "5 evaluated, 0 skipped, 1 log(s) failed in" in out
    pd.testing.assert_frame_equal(stored_rows(pool_db), stored_rows(dask_db))
    with ResultStore(pool_db) as a, ResultStore(dask_db) as b:
        assert a.failures()[["path", "error"]].equals(b.failures()[["path", "error"]])
        assert a.failures()["path"].tolist() == [str(logs / "junk.bin")]


def _crash_on_some_logs(task):
    """Stands in for the worker function: dies like a segfault on logs named crash*."""
    from flightlog.app.batch.worker import evaluate_log

    if Path(task.path).name.startswith("crash"):
        os._exit(7)
    return evaluate_log(task)


def test_a_log_that_kills_its_worker_is_recorded_and_the_rest_is_stored(tmp_path, monkeypatch):
    import flightlog.app.batch.runner as runner

    logs = make_log_dir(tmp_path / "logs", 3, duration_s=15.0)
    write_synthetic_flight(logs / "crash.bin", seed=9, duration_s=15.0)
    monkeypatch.setattr(runner, "evaluate_log", _crash_on_some_logs)
    with ResultStore(tmp_path / "r.sqlite") as store:
        summary = run_batch(discover_logs([logs]), store, jobs=2)
        assert store.counts()["logs"] == 3
        failures = store.failures()
    assert [Path(p).name for p, _ in summary.failures] == ["crash.bin"]
    assert "worker process died" in failures.loc[0, "error"]


def test_replay_runs_are_added_to_stored_logs(tmp_path, capsys):
    pytest.importorskip("flightlog.replay.log_replay")
    logs = make_log_dir(tmp_path / "logs", 2, duration_s=15.0)
    db = tmp_path / "r.sqlite"
    assert main(["batch", str(logs), "--db", str(db), "--jobs", "0", "--no-progress"]) == 0
    with ResultStore(db) as store:
        recorded_ids = store.runs()["id"].tolist()
    # asking for replay later computes only the missing runs of the stored logs
    assert main(["batch", str(logs), "--db", str(db), "--jobs", "0", "--replay", "hybrid,cascade-pid",
                 "--no-progress"]) == 0
    assert "2 evaluated, 0 skipped, 0 log(s) failed in" in capsys.readouterr().out
    with ResultStore(db) as store:
        runs = store.runs()
        assert sorted(runs["name"]) == ["cascade_pid"] * 2 + ["hybrid"] * 2 + ["recorded"] * 2
        assert set(recorded_ids) <= set(runs["id"])
        assert runs.query("name != 'recorded'")["fidelity_json"].str.contains("rmse").all()
        assert "c1_roll" in runs.query("name == 'hybrid'")["gains_json"].iloc[0]
        assert set(runs.query("name != 'recorded'")["tuning"]) == {"as_logged"}  # every replay run says its tuning
        assert store.integrity_problems() == []
    assert main(["batch", str(logs), "--db", str(db), "--replay", "hybrid", "--no-progress"]) == 0
    assert "0 evaluated, 2 skipped" in capsys.readouterr().out
    assert main(["compare", "--db", str(db), "--by", "run", "--json"]) == 0
    import json

    document = json.loads(capsys.readouterr().out)
    assert [g["key"] for g in document["groups"]] == ["recorded", "hybrid (as_logged)", "cascade_pid (as_logged)"]
    assert document["baseline"] == "recorded"
    assert set(document["replay_gains"]) == {"hybrid (as_logged)", "cascade_pid (as_logged)"}  # per group
    assert main(["compare", "--db", str(db), "--by", "label", "--runs", "recorded,cascade-pid", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert [g["key"] for g in document["groups"]] == ["(no label)", "(no label) / cascade_pid (as_logged)"]


@pytest.mark.real_logs
def test_real_logs_with_junk_give_a_complete_database(tmp_path, real_logs_dir, capsys):
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "random.bin").write_bytes(np.random.default_rng(3).bytes(10_000))
    (junk / "empty.tlog").write_bytes(b"")
    (tmp_path / "no_logs_here").mkdir()
    (tmp_path / "no_logs_here" / "readme.txt").write_text("nothing to see")
    db = tmp_path / "r.sqlite"
    code = main(["batch", str(real_logs_dir), str(junk / "random.bin"), str(junk / "empty.tlog"),
                 str(tmp_path / "no_logs_here"), "--db", str(db), "--jobs", "2", "--no-progress"])
    out = capsys.readouterr().out
    assert code == 3
    found = discover_logs([real_logs_dir]).logs
    with ResultStore(db) as store:
        counts = store.counts()
        failures = store.failures()
        assert store.integrity_problems() == []
    # every real log is either stored or recorded as failed, plus the three junk paths
    assert counts["logs"] + len(failures) == len(found) + 3
    assert counts["logs"] >= len(found) - 4
    assert {str(junk / "random.bin"), str(junk / "empty.tlog"), str(tmp_path / "no_logs_here")} <= set(failures["path"])
    assert failures["error"].str.len().gt(0).all()
    assert "failed:" in out
    code = main(["compare", "--db", str(db), "--by", "firmware", "--json"])
    import json

    document = json.loads(capsys.readouterr().out)
    assert code == 0
    assert len(document["groups"]) >= 5
    # the three telemetry logs hold only attitude pairs at 1-4 Hz, too slow for the loop (low_rate):
    # their groups get no metric; every other group has flights and metrics
    scored = [g for g in document["groups"] if not all(log["name"].endswith(".tlog") for log in g["logs"])]
    assert len(scored) >= 5 and all(g["flights"] >= 1 and g["metrics"] for g in scored)
    assert len(document["failures"]) == len(failures)
