"""Benchmark: everyday ``flightlog`` commands as whole processes, paired with a bare pymavlink read.

Each round runs, as fresh processes and in alternating order, the pymavlink baseline (import
``pymavlink.DFReader`` / ``mavutil``, open the log, ``recv_msg()`` until the end: what the
shortest pymavlink script reading the log costs) and one ``flightlog`` command on the same log.
Every process is timed from spawn to exit (wall clock) and its own CPU time and peak resident
memory are taken from ``wait4``'s resource usage of that child alone. A round gives one ratio
(pymavlink wall / flightlog wall); the medians of the rounds and the spread of the ratios
(min .. max and the interquartile range) are printed, so a noisy, shared machine shows as
spread rather than as a wrong figure.

Goals (issue 15), on a 1.3 MB real log: ``info`` >= 2x faster than the pymavlink read, peak
memory < 200 MB, ``--help`` < 0.3 s.

Usage::

    python bench/startup.py                      # info, --help, metrics, report on andy8901 (1.4 MB)
    python bench/startup.py --log FILE --rounds 11 --cases info,help
    python bench/startup.py --cases info --log ../shared/real_logs/phoenix__mission1_2018-09-17_16-44-06.tlog

The flightlog command is the installed console script next to this Python (``bin/flightlog``),
else ``python -m flightlog``. Before timing, flightlog's modules are compiled to bytecode, as
``pip install`` does for an installed package (pymavlink's already are): without it a machine
that sets ``PYTHONDONTWRITEBYTECODE`` (this one does) recompiles every module in every process,
which no installed copy does. ``--source`` skips that step.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DEFAULT_LOG = REPO.parent / "shared" / "real_logs" / "andy8901__log_11_2026-6-3-09-17-42.bin"

PYMAVLINK_DATAFLASH = """
import sys
from pymavlink.DFReader import DFReader_binary
reader = DFReader_binary(sys.argv[1])
while reader.recv_msg() is not None:
    pass
"""
PYMAVLINK_TEXT = """
import sys
from pymavlink.DFReader import DFReader_text
reader = DFReader_text(sys.argv[1])
while reader.recv_msg() is not None:
    pass
"""
PYMAVLINK_TLOG = """
import sys
from pymavlink import mavutil
reader = mavutil.mavlink_connection(sys.argv[1])
while reader.recv_msg() is not None:
    pass
"""


@dataclass(frozen=True)
class Run:
    """One finished child process: wall seconds, CPU seconds (user + system), peak RSS in MB."""

    wall_s: float
    cpu_s: float
    peak_mb: float
    code: int


def run_process(argv: list[str], cwd: Path) -> Run:
    """Spawn ``argv``, wait for it, and read its own resource usage (``os.wait4``)."""
    start = time.perf_counter()
    child = subprocess.Popen(argv, cwd=str(cwd), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE)
    _, status, usage = os.wait4(child.pid, 0)
    wall = time.perf_counter() - start
    child.returncode = os.waitstatus_to_exitcode(status)
    err = child.stderr.read().decode(errors="replace") if child.stderr else ""
    child.stderr.close()
    if child.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} exited {child.returncode}:\n{err}")
    return Run(wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, child.returncode)


def flightlog_command() -> list[str]:
    script = Path(sys.executable).with_name("flightlog")
    return [str(script)] if script.exists() else [sys.executable, "-m", "flightlog"]


def log_kind(path: Path) -> str:
    """'dataflash', 'text' or 'tlog', from the file's content (as flightlog decides).

    Asked in a child process: this process stays small, because a child's peak RSS as
    ``wait4`` reports it also counts the memory of the process it was forked from.
    """
    code = "import sys; from flightlog.formats import detect_format; print(detect_format(sys.argv[1]))"
    return subprocess.run([sys.executable, "-c", code, str(path)], cwd=str(REPO), check=True,
                          capture_output=True, text=True).stdout.strip()


PRECOMPILE = """
import compileall, importlib.util
for name in ("flightlog", "flightlog.evaluation", "flightlog.replay"):
    spec = importlib.util.find_spec(name)
    for location in (spec.submodule_search_locations or []) if spec is not None else []:
        compileall.compile_dir(location, quiet=1)
"""


def precompile() -> None:
    """flightlog's modules to bytecode (``__pycache__``), as an install does."""
    subprocess.run([sys.executable, "-c", PRECOMPILE], cwd=str(REPO), check=True)


def pymavlink_command(path: Path, kind: str) -> list[str]:
    code = {"dataflash": PYMAVLINK_DATAFLASH, "text": PYMAVLINK_TEXT, "tlog": PYMAVLINK_TLOG}[kind]
    return [sys.executable, "-c", code, str(path)]


def cases(log: Path, out_dir: Path) -> dict[str, list[str]]:
    fl = flightlog_command()
    return {
        "help": fl + ["--help"],
        "info": fl + ["info", str(log)],
        "metrics": fl + ["metrics", str(log)],
        "report": fl + ["report", str(log), "-o", str(out_dir / "report.html")],
    }


def _quartiles(values: list[float]) -> tuple[float, float]:
    if len(values) < 4:
        return min(values), max(values)
    q = statistics.quantiles(values, n=4)
    return q[0], q[2]


def measure(name: str, ours: list[str], theirs: list[str], rounds: int, cwd: Path) -> dict:
    """Paired rounds of (pymavlink, flightlog), order alternating; one warm-up pair first
    (page cache, and numba's on-disk cache where a command still uses it)."""
    run_process(theirs, cwd)
    run_process(ours, cwd)
    pairs: list[tuple[Run, Run]] = []
    for k in range(rounds):
        if k % 2:
            mine = run_process(ours, cwd)
            base = run_process(theirs, cwd)
        else:
            base = run_process(theirs, cwd)
            mine = run_process(ours, cwd)
        pairs.append((mine, base))
    ratios = [b.wall_s / m.wall_s for m, b in pairs]
    cpu_ratios = [b.cpu_s / m.cpu_s for m, b in pairs]
    return {
        "name": name,
        "ours_wall": statistics.median(m.wall_s for m, _ in pairs),
        "ours_cpu": statistics.median(m.cpu_s for m, _ in pairs),
        "ours_peak": max(m.peak_mb for m, _ in pairs),
        "base_wall": statistics.median(b.wall_s for _, b in pairs),
        "base_cpu": statistics.median(b.cpu_s for _, b in pairs),
        "base_peak": max(b.peak_mb for _, b in pairs),
        "ratio": statistics.median(ratios),
        "ratio_range": (min(ratios), max(ratios)),
        "ratio_iqr": _quartiles(ratios),
        "cpu_ratio": statistics.median(cpu_ratios),
        "walls": sorted(m.wall_s for m, _ in pairs),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--rounds", type=int, default=9, help="paired rounds per command (default 9)")
    ap.add_argument("--cases", default="help,info,metrics,report",
                    help="comma-separated: help, info, metrics, report")
    ap.add_argument("--source", action="store_true",
                    help="do not compile flightlog's modules to bytecode first")
    args = ap.parse_args(argv)
    if not args.log.exists():
        print(f"{args.log} not found (needs ../shared/real_logs)", file=sys.stderr)
        return 1
    log = args.log.resolve()
    if not args.source:
        precompile()
    kind = log_kind(log)
    theirs = pymavlink_command(log, kind)
    print(f"log: {log.name} ({log.stat().st_size / 1e6:.2f} MB, {kind}); {args.rounds} paired rounds "
          f"per command; baseline: pymavlink {kind} read (recv_msg loop) as a whole process")
    print(f"flightlog command: {' '.join(flightlog_command())}; modules "
          f"{'run from source (no bytecode compiled first)' if args.source else 'compiled to bytecode first'}")
    print(f"{'command':<9}{'flightlog wall':>15}{'CPU':>7}{'peak MB':>9}{'pymavlink wall':>16}{'CPU':>7}"
          f"{'peak MB':>9}   {'speed-up (wall) median [IQR] min..max':<40}{'CPU':>6}")
    with tempfile.TemporaryDirectory() as tmp:
        table = cases(log, Path(tmp))
        for name in [c.strip() for c in args.cases.split(",") if c.strip()]:
            if name not in table:
                raise SystemExit(f"unknown case {name!r}; choose from {', '.join(table)}")
            r = measure(name, table[name], theirs, args.rounds, Path(tmp))
            lo, hi = r["ratio_iqr"]
            spread = f"{r['ratio']:.2f}x [{lo:.2f}..{hi:.2f}] {r['ratio_range'][0]:.2f}..{r['ratio_range'][1]:.2f}"
            print(f"{name:<9}{r['ours_wall']:>13.3f} s{r['ours_cpu']:>7.3f}{r['ours_peak']:>9.0f}"
                  f"{r['base_wall']:>14.3f} s{r['base_cpu']:>7.3f}{r['base_peak']:>9.0f}   {spread:<40}"
                  f"{r['cpu_ratio']:>5.2f}x", flush=True)
    print("speed-up = pymavlink wall / flightlog wall per round (> 1: flightlog faster); CPU = the same for "
          "CPU seconds (steadier on a shared machine); peak MB = the largest peak RSS of any round")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
