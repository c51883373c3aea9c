"""The CLI front door: exit codes, one-line errors, info JSON shape, export."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from flightlog.app.cli import main

REPO = Path(__file__).resolve().parents[1]
SAMPLES = sorted((REPO / "sample_logs").glob("*.bin"))


def sample_log() -> Path:
    if not SAMPLES:
        pytest.skip("no sample log in sample_logs/")
    return SAMPLES[0]


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "flightlog", *args], capture_output=True, text=True,
                          cwd=REPO, timeout=300)


@pytest.mark.parametrize("make", ["missing", "empty", "directory", "garbage", "text"])
def test_unreadable_input_is_one_line_exit_1(tmp_path, capsys, make):
    path = tmp_path / f"{make}.bin"
    if make == "empty":
        path.write_bytes(b"")
    elif make == "directory":
        path.mkdir()
    elif make == "garbage":
        path.write_bytes(bytes(range(256)) * 40)
    elif make == "text":
        path.write_text("hello, this is not a flight log\n" * 50)
    code = main(["info", str(path)])
    err = capsys.readouterr().err
    assert code == 1
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert str(path) in lines[0]
    assert "Traceback" not in err


def test_debug_shows_traceback(tmp_path):
    proc = run_cli("info", str(tmp_path / "nope.bin"), "--debug")
    assert proc.returncode == 1
    assert "Traceback" in proc.stderr


@pytest.mark.parametrize("argv", [["info"], ["frobnicate"], ["export", "x.bin", "--format", "xls", "-o", "d"], []])
def test_usage_errors_exit_2(argv, capsys):
    assert main(argv) == 2
    assert "Traceback" not in capsys.readouterr().err


def test_info_json_shape():
    log = sample_log()
    proc = run_cli("info", str(log), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    for key in ("log", "messages", "modes", "events", "issues", "flights"):
        assert key in doc
    assert doc["log"]["sha256"] and doc["log"]["format"] == "dataflash"
    att = doc["messages"]["ATT"]
    assert att["count"] > 0 and att["rate_hz"] > 0
    assert "NaN" not in proc.stdout and "Infinity" not in proc.stdout


def test_info_text_mentions_everything():
    proc = run_cli("info", str(sample_log()))
    assert proc.returncode == 0, proc.stderr
    for word in ("vehicle", "firmware", "flights", "messages", "modes", "events", "parse issues"):
        assert word in proc.stdout


def test_damaged_log_exits_0_and_lists_issues(tmp_path):
    data = sample_log().read_bytes()
    cut = tmp_path / "cut.bin"
    mid = len(data) // 2
    cut.write_bytes(data[:mid] + b"\x00" * 4096 + bytes(range(256)) * 3 + data[mid:len(data) - 7])
    proc = run_cli("info", str(cut), "--json")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    kinds = {i["kind"] for i in doc["issues"]}
    assert kinds & {"zero_block", "corrupt_bytes"}
    assert "truncated_tail" in kinds
    assert doc["messages"]["ATT"]["count"] > 0


def test_export_csv_matches_frames(tmp_path):
    import flightlog

    log_path = sample_log()
    out = tmp_path / "csv"
    assert main(["export", str(log_path), "--format", "csv", "-o", str(out), "--messages", "ATT,MODE"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["ATT.csv", "MODE.csv"]
    log = flightlog.read(log_path)
    back = pd.read_csv(out / "ATT.csv")
    assert list(back.columns) == list(log.messages["ATT"].columns)
    assert len(back) == len(log.messages["ATT"])
    pd.testing.assert_series_equal(back["time_s"], log.messages["ATT"]["time_s"], check_names=False)


def test_export_parquet_round_trip(tmp_path):
    pytest.importorskip("pyarrow")
    import flightlog

    log_path = sample_log()
    out = tmp_path / "pq"
    assert main(["export", str(log_path), "--format", "parquet", "-o", str(out)]) == 0
    log = flightlog.read(log_path)
    assert len(list(out.glob("*.parquet"))) == len(log.messages)
    back = pd.read_parquet(out / "ATT.parquet")
    pd.testing.assert_frame_equal(back, log.messages["ATT"].reset_index(drop=True), check_dtype=False)


def test_export_unknown_message_is_an_error(tmp_path, capsys):
    code = main(["export", str(sample_log()), "-o", str(tmp_path / "x"), "--messages", "NOPE"])
    err = capsys.readouterr().err
    assert code == 1 and "NOPE" in err and "ATT" in err


def test_export_file_names_cannot_escape(tmp_path):
    from flightlog.app.export import safe_file_stem

    assert safe_file_stem("../../etc/passwd") == "______etc_passwd"
    assert "/" not in safe_file_stem("a/b") and safe_file_stem("") == "_"


@pytest.mark.parametrize("argv", [
    ["report", "{log}", "-o", "{bad}/x.html", "--quiet"],
    ["export", "{log}", "--format", "csv", "-o", "{bad}"],
    ["metrics", "{log}", "--json", "-o", "{bad}/m.json"],
])
def test_unwritable_output_is_one_line_exit_1(argv, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    bad = blocker / "sub"  # a path under a regular file cannot be created
    argv = [a.format(log=REPO / "sample_logs" / "sample_copter.bin", bad=bad) for a in argv]
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("flightlog: error: ") and "a_file" in err
    assert "\n" not in err and "Traceback" not in err and "internal error" not in err


def test_info_armed_intervals_point_at_the_flights_they_hold():
    """One numbering: armed intervals are not numbered, each names the flight(s) inside it or why
    none was flown; a crash's reason is printed once."""
    from flightlog.app.commands.info import _armed_outcome, _story_lines

    seg = {
        "flights": [{"index": 1, "start_s": 10.0, "end_s": 50.0, "liftoff_s": 12.0, "touchdown_s": None,
                     "ending": "crash", "ending_reason": "inverted from 40 s",
                     "flags": [{"kind": "crash", "message": "inverted from 40 s"},
                               {"kind": "aborted_land", "message": "LAND left at 30 s"}]}],
        "flags": [{"kind": "ground_test", "start_s": 60.0, "end_s": 70.0, "message": "motors below lift"}],
        "notes": [],
    }
    assert _armed_outcome({"start_s": 9.0, "end_s": 51.0}, seg) == "  -> flight #1"
    assert _armed_outcome({"start_s": 60.0, "end_s": 70.0}, seg) == "  -> no flight: motors below lift"
    assert _armed_outcome({"start_s": 80.0, "end_s": 90.0}, seg) == "  -> no flight (armed on the ground)"
    back_to_back = {"flights": [{"index": 1, "start_s": 0.0, "end_s": 90.4},
                                {"index": 2, "start_s": 90.4, "end_s": 173.4}], "flags": []}
    assert _armed_outcome({"start_s": 0.0, "end_s": 90.4}, back_to_back) == "  -> flight #1"
    assert _armed_outcome({"start_s": 90.4, "end_s": 173.4}, back_to_back) == "  -> flight #2"
    text = "\n".join(_story_lines(seg))
    assert text.count("inverted from 40 s") == 1
    assert "aborted_land: LAND left at 30 s" in text


def test_info_real_ground_test_interval_has_no_flight_number(real_logs_dir):
    path = real_logs_dir / "erlerobot__pxf_copter_2014-10-09_31.BIN"
    if not path.exists():
        pytest.skip(f"{path} not present")
    out = run_cli("info", str(path)).stdout
    armed = out.split("armed (", 1)[1].split("\n\n", 1)[0].splitlines()[1:]
    assert len(armed) == 6
    assert [line.split("->")[1].strip()[:9] for line in armed].count("no flight") == 1
    assert "flights (5:" in out


def test_info_sufficiency_says_a_slow_pair_gets_no_metric_and_keeps_its_columns(real_logs_dir):
    """A 1.1 Hz telemetry attitude pair: the sufficiency row says it is too slow for its loop and
    gets no tracking metric (as ``metrics`` then shows), and a long MAVLink name does not run into
    the next column."""
    path = real_logs_dir / "phoenix__mission1_2018-09-17_16-44-06.tlog"
    if not path.exists():
        pytest.skip(f"{path} not present")
    out = run_cli("info", str(path)).stdout
    rows = out.split("data sufficiency", 1)[1].split("\n\n", 1)[0].splitlines()
    roll = next(r for r in rows if r.strip().startswith("roll "))
    assert "too slow to resolve the attitude loop (needs 4 Hz): no tracking metric" in roll
    assert "NAV_CONTROLLER_OUTPUT.nav_bearing ATTITUDE.yaw" in " ".join(" ".join(r.split()) for r in rows)
    assert all("POSITION_TARGET_LOCAL_NED.xLOCAL" not in r for r in rows)
