"""Hostile paths and conditions at the app level (issue 14): FIFOs, symlink loops, unwritable or
wrong outputs found before any work, safe links on the compare page, pool workers that die with
a killed batch, usage errors that create nothing, a progress bar only on a terminal, failure
counts per log and per run, and commands that say what they wrote."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import flightlog
from flightlog.app.batch import ResultStore, discover_logs
from flightlog.app.cli import main
from flightlog.formats.dataflash_writer import write_dataflash

from conftest import REPO
from helpers import write_synthetic_flight

pytestmark = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs POSIX FIFOs and symlinks")


class _Hung(Exception):
    pass


def within(seconds: int, fn, *args):
    """``fn(*args)``, failing the test instead of hanging when it blocks (a FIFO opened for reading)."""
    def alarm(signum, frame):
        raise _Hung(f"{fn.__name__} blocked for {seconds} s")

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.alarm(seconds)
    try:
        return fn(*args)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def flight(tmp_path_factory) -> Path:
    return write_synthetic_flight(tmp_path_factory.mktemp("hostile") / "flight.bin", duration_s=15.0)


@pytest.fixture
def never_read(monkeypatch):
    """Fail the test if a command starts reading a log (its outputs must be refused first)."""
    def refuse(*args, **kwargs):
        raise AssertionError("the log was read before the output was checked")

    monkeypatch.setattr(flightlog, "read", refuse)  # the commands call flightlog.read from run()


# --------------------------------------------------------------------------- FIFOs, symlink loops


def test_batch_discovery_records_fifos_without_opening_them(tmp_path, flight):
    folder = tmp_path / "logs"
    folder.mkdir()
    (folder / "a.bin").write_bytes(flight.read_bytes())
    os.mkfifo(folder / "pipe.bin")
    os.mkfifo(folder / "pipe")
    os.mkfifo(tmp_path / "named.tlog")
    found = within(20, discover_logs, [folder, tmp_path / "named.tlog"])
    assert [Path(f.path).name for f in found.logs] == ["a.bin"]
    reasons = {Path(r.path).name: r.reason for r in found.rejected}
    assert reasons["named.tlog"] == "is a FIFO (named pipe), not a regular file: not read"
    assert reasons["pipe.bin"].startswith("is a FIFO") and reasons["pipe.bin"].endswith("(named like a log)")
    assert found.ignored == 1  # the pipe not named like a log: counted, not opened


def test_batch_cli_on_a_fifo_is_a_stored_failure_naming_it(tmp_path, flight, capsys):
    os.mkfifo(tmp_path / "pipe.bin")
    db = tmp_path / "r.sqlite"
    code = within(60, main, ["batch", str(flight), str(tmp_path / "pipe.bin"), "--db", str(db), "--jobs", "0"])
    assert code == 3
    assert f"{tmp_path / 'pipe.bin'}: is a FIFO (named pipe), not a regular file" in capsys.readouterr().out
    with ResultStore(db) as store:
        assert store.counts()["logs"] == 1 and store.failures()["path"].tolist() == [str(tmp_path / "pipe.bin")]


def test_walks_survive_symlink_loops_and_links_to_folders_already_walked(tmp_path, flight, capsys):
    root = tmp_path / "logs"
    (root / "sub").mkdir(parents=True)
    (root / "sub" / "x.bin").write_bytes(flight.read_bytes())
    os.symlink("b", root / "a")  # a -> b -> a
    os.symlink("a", root / "b")
    os.symlink("a", root / "loop.bin")  # a loop named like a log
    os.symlink("..", root / "sub" / "up")  # back to the root
    os.symlink("sub", root / "again")  # the same folder twice
    os.symlink("missing.bin", root / "broken.bin")
    found = within(20, discover_logs, [root, root / "again"])
    assert [f.path for f in found.logs] == [str(root / "sub" / "x.bin")]
    reasons = {Path(r.path).name: r.reason for r in found.rejected}
    assert reasons == {"loop.bin": "is a symlink loop (named like a log)",
                       "broken.bin": "is a broken symlink (named like a log)"}
    assert found.ignored == 2  # a and b
    code = main(["batch", str(root), "--db", str(tmp_path / "r.sqlite"), "--jobs", "0"])
    out, err = capsys.readouterr()
    assert code == 3 and "internal error" not in err and "1 evaluated" in out


def test_a_symlinked_folder_of_logs_is_walked(tmp_path, flight):
    real = tmp_path / "real"
    real.mkdir()
    (real / "x.bin").write_bytes(flight.read_bytes())
    top = tmp_path / "top"
    top.mkdir()
    os.symlink(real, top / "linked")
    assert [f.path for f in discover_logs([top]).logs] == [str(top / "linked" / "x.bin")]


# --------------------------------------------------------------------------- outputs checked first


@pytest.mark.parametrize("argv, flag", [
    (["report", "{log}", "-o", "/proc/flightlog-report.html"], "-o /proc/flightlog-report.html"),
    (["report", "{log}", "-o", "{folder}.html"], "-o {folder}.html"),
    (["metrics", "{log}", "-o", "{file}/x.txt"], "-o {file}/x.txt"),
    (["info", "{log}", "-o", "{folder}"], "-o {folder}"),
    (["export", "{log}", "-o", "{file}"], "-o {file}"),
    (["replay", "{log}", "-o", "/proc/x.txt"], "-o /proc/x.txt"),
    (["simulate", "--scenario", "penstock", "--duration", "200", "-o", "{folder}"], "-o {folder}"),
    (["batch", "{log}", "--db", "{folder}"], "--db {folder}"),
    (["compare", "{log}", "-o", "{folder}"], "-o {folder}"),
])
def test_outputs_that_cannot_be_written_are_refused_before_any_work(tmp_path, flight, never_read, capsys,
                                                                    argv, flag):
    folder = tmp_path / "out"
    (tmp_path / "out.html").mkdir()
    folder.mkdir()
    file = tmp_path / "a_file"
    file.write_text("keep me")
    names = {"log": str(flight), "folder": str(folder), "file": str(file)}
    code = main([a.format(**names) for a in argv])
    err = capsys.readouterr().err
    assert code == 1, err
    assert err.startswith(f"flightlog: error: {flag.format(**names)}: "), err
    assert str(flight) not in err  # the output is named, not the input
    assert file.read_text() == "keep me" and list(folder.iterdir()) == []


def test_an_existing_output_file_is_overwritten(tmp_path, flight, capsys):
    out = tmp_path / "m.txt"
    out.write_text("old")
    assert main(["metrics", str(flight), "-o", str(out)]) == 0
    assert out.read_text() != "old" and "roll" in out.read_text()
    assert capsys.readouterr().err == f"flightlog metrics: wrote {out}\n"


# --------------------------------------------------------------------------- batch and compare


def test_batch_on_a_missing_path_is_a_usage_error_and_creates_nothing(tmp_path, flight, capsys):
    db = tmp_path / "x.sqlite"
    assert main(["batch", "--db", str(db), str(tmp_path / "nonexistent")]) == 2
    assert f"{tmp_path / 'nonexistent'}: no such file or directory" in capsys.readouterr().err
    assert main(["batch", "--db", str(db), str(flight), str(tmp_path / "typo.bin")]) == 2
    assert main(["compare", str(flight), str(tmp_path / "typo.bin")]) == 2
    assert not db.exists()


def test_progress_bar_only_on_a_terminal(tmp_path, flight, capsys):
    assert main(["batch", str(flight), "--db", str(tmp_path / "r.sqlite"), "--jobs", "0"]) == 0
    err = capsys.readouterr().err
    assert "log/s" not in err and "|" not in err and "\r" not in err


def _log_without_attitude_setpoints(src: Path, dst: Path) -> Path:
    """Same flight, ATT dropped: the altitude pair is scored, the replay cannot run."""
    log = flightlog.read(src)
    frames = {name: frame.drop(columns=["time_s"]) for name, frame in log.messages.items()
              if name not in ("ATT", "FMT", "FMTU", "UNIT", "MULT")}
    write_dataflash(dst, frames)
    return dst


def test_summary_counts_failed_logs_and_failed_replay_runs_apart(tmp_path, flight, capsys):
    logs = tmp_path / "logs"
    logs.mkdir()
    (logs / "good.bin").write_bytes(flight.read_bytes())
    _log_without_attitude_setpoints(flight, logs / "no_att.bin")
    code = main(["batch", str(logs), "--db", str(tmp_path / "r.sqlite"), "--jobs", "0",
                 "--replay", "hybrid,cascade-pid"])
    out = capsys.readouterr().out
    assert code == 3
    assert "2 evaluated, 0 skipped, 0 log(s) failed, 2 replay run(s) failed on 1 log(s) in" in out
    failed = [line for line in out.splitlines() if line.startswith(f"  {logs / 'no_att.bin'}: ")]
    assert len(failed) == 2 and "hybrid replay failed" in failed[0] and "cascade_pid replay failed" in failed[1]


def test_compare_page_links_reports_only_by_file_url(tmp_path, flight, capsys):
    evil = tmp_path / "javascript:alert(1)"
    evil.mkdir()
    log = evil / "f.bin"
    log.write_bytes(flight.read_bytes())
    log.with_suffix(".html").write_text("<html>report</html>")
    page = tmp_path / "compare.html"
    assert main(["compare", str(log), "-o", str(page), "--resamples", "100"]) == 0
    assert f"flightlog compare: wrote {page}" in capsys.readouterr().err
    html = page.read_text()
    hrefs = [h.split('"')[0] for h in html.split('href="')[1:]]
    links = [h for h in hrefs if not h.startswith("#")]
    assert links and all(h.startswith("file:///") for h in links), links
    assert "javascript%3Aalert%281%29/f.html" in links[0]
    assert 'href="javascript' not in html.lower()


# --------------------------------------------------------------------------- workers die with the batch


def _children(pid: int) -> set[int]:
    out = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out |= {int(p) for p in (task / "children").read_text().split()}
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_pool_workers_die_with_a_killed_batch(tmp_path):
    logs = tmp_path / "logs"
    logs.mkdir()
    for i in range(6):
        write_synthetic_flight(logs / f"f{i}.bin", seed=i, duration_s=120.0)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "flightlog", "batch", str(logs), "--db", str(tmp_path / "r.sqlite"), "--jobs", "2",
           "--replay", "hybrid"]
    proc = subprocess.Popen(cmd, env=env, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        workers: set[int] = set()
        deadline = time.monotonic() + 60
        while len(workers) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.1)
            workers = {p for p in _children(proc.pid) if _alive(p)}
        assert len(workers) >= 2, "the batch started no pool"
        os.kill(proc.pid, signal.SIGKILL)  # the batch only, not its process group
        proc.wait(10)
        deadline = time.monotonic() + 10  # a bound, not a speed measurement
        while any(_alive(p) for p in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(p) for p in workers), "pool workers outlived the killed batch"
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


# --------------------------------------------------------------------------- damaged logs


def test_report_and_batch_on_damaged_logs_give_a_result_or_a_documented_error(tmp_path, flight):
    """Truncations and zeroed blocks (seeded): every variant gets a report and a stored batch
    outcome, or a FlightLogError; never another exception."""
    import numpy as np

    from flightlog.app.batch.results import LogFailure, LogTask
    from flightlog.app.batch.worker import evaluate_log
    from flightlog.app.report import make_report
    from flightlog.errors import FlightLogError

    data = flight.read_bytes()
    rng = np.random.default_rng(14)
    variants = [data[:n] for n in (0, 3, 90, 4096, len(data) // 3, len(data) - 1)]
    for _ in range(4):
        damaged = bytearray(data)
        start = int(rng.integers(0, len(data) - 4096))
        damaged[start:start + 4096] = bytes(4096)
        variants.append(bytes(damaged))
    reported = 0
    for k, variant in enumerate(variants):
        path = tmp_path / f"v{k}.bin"
        path.write_bytes(variant)
        try:
            report = make_report(flightlog.read(path), figures=False, replay=("hybrid",) if k == 7 else ())
        except FlightLogError as exc:
            assert str(path) in str(exc)
        else:
            reported += 1
            assert "<html" in report.html and report.document["schema"] == "flightlog.metrics/1"
        outcome = evaluate_log(LogTask(str(path), "x", "t"))
        if isinstance(outcome, LogFailure):
            assert outcome.error_type in {"UnreadableLogError", "UnknownFormatError", "MissingMessageError",
                                          "CorruptLogError"}, outcome.detail
    assert reported >= 5  # the zeroed blocks and the long truncations still give reports
