"""Benchmark: flightlog's DataFlash reader against pymavlink DFReader_binary.

Builds a >= 20 MB log by concatenating copies of a real log (its partial trailing record, if any,
cut off first so the joins are clean) in a temporary directory, then in one run:

* times ``flightlog.read`` (every message into DataFrames; ``read_dataflash`` when
  ``flightlog.assemble`` does not exist yet), best of N, after one warm-up read of a small real
  log (first calls: imports, the kernels' shared library; the cold first call is timed separately);
* times two pymavlink baselines over the whole file (once each: slow): (a) ``DFReader_binary`` +
  a ``recv_msg()`` loop (messages unpacked, no value accessed) and (b) the same loop calling
  ``m.to_dict()`` on every message (every field's value accessed: the same data as our frames);
* measures our peak memory: tracemalloc peak, and the peak-RSS (VmHWM) growth of a fresh
  subprocess reading the file.

Usage: ``python bench/parse.py [--log PATH] [--mb 20] [--repeat 5] [--skip-pymavlink]``
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import subprocess
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

REAL_LOGS = REPO.parent / "shared" / "real_logs"
DEFAULT_LOG = REAL_LOGS / "fdeedat__00000010.BIN"
WARMUP_LOG = REAL_LOGS / "amc__backend_log_80k_truncated.bin"


def clean_length(data: bytes) -> int:
    """Bytes up to the end of the last complete record (drops a partial trailing record)."""
    from flightlog.formats.dataflash import parse_dataflash

    parsed = parse_dataflash(data)
    tail = [i for i in parsed.issues if i.kind in ("truncated_tail", "note") and i.offset is not None]
    return min((i.offset for i in tail), default=len(data))


def build_big_log(source: Path, target_mb: float, out_dir: Path) -> Path:
    data = source.read_bytes()
    data = data[: clean_length(data)]
    copies = max(1, int(-(-target_mb * 1e6 // len(data))))
    path = out_dir / f"{source.stem}_x{copies}.bin"
    path.write_bytes(data * copies)
    return path


def settle(path: Path) -> None:
    """Date the file a minute back, as a log on disk usually is (then it is memory-mapped)."""
    import os

    past = time.time() - 60
    os.utime(path, (past, past))


def our_reader(frames: bool = True):
    """(label, reader): ``flightlog.read``, then (``frames``) every message's DataFrame built, as
    a user touching every frame pays; without ``frames`` the read alone (the numpy tables every
    command works on; frames are built on first access)."""
    try:
        import flightlog.assemble  # noqa: F401

        from flightlog import read
    except ImportError:
        from flightlog.formats.dataflash import read_dataflash

        return "flightlog.formats.dataflash.read_dataflash (flightlog.assemble missing)", read_dataflash
    if not frames:
        return "flightlog.read (numpy tables; no DataFrame built)", read

    def read_with_frames(path):
        log = read(path)
        for name in log.messages:
            log.messages[name]  # noqa: B018 - built now
        return log

    return "flightlog.read + every message's DataFrame built", read_with_frames


def time_ours(path: Path, repeat: int, frames: bool = True) -> tuple[str, float, float, float, int, float]:
    """(label, warm-up s, best wall s, best CPU s, rows, median wall s)."""
    label, reader = our_reader(frames)
    t0 = time.perf_counter()
    reader(WARMUP_LOG if WARMUP_LOG.exists() else path)
    cold = time.perf_counter() - t0
    best = best_cpu = float("inf")
    rows = 0
    walls = []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        result = reader(path)
        walls.append(time.perf_counter() - t0)
        best = min(best, walls[-1])
        best_cpu = min(best_cpu, time.process_time() - c0)
        rows = sum(len(f) for f in result.messages.values())
        del result
    return label, cold, best, best_cpu, rows, sorted(walls)[len(walls) // 2]


def time_pymavlink(path: Path, access_values: bool) -> tuple[float, float, int]:
    """(wall s, CPU s, messages) of DFReader_binary + a recv_msg loop over the whole file.

    ``access_values``: also call ``m.to_dict()`` on every message, i.e. read every field's value
    (what producing the data of our DataFrames costs in pymavlink); otherwise messages are
    unpacked but no value is accessed.
    """
    from pymavlink.DFReader import DFReader_binary

    t0, c0 = time.perf_counter(), time.process_time()
    count = 0
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        reader = DFReader_binary(str(path))
        if access_values:
            while (m := reader.recv_msg()) is not None:
                m.to_dict()
                count += 1
        else:
            while reader.recv_msg() is not None:
                count += 1
    return time.perf_counter() - t0, time.process_time() - c0, count


def tracemalloc_peak(path: Path) -> int:
    _, reader = our_reader()
    tracemalloc.start()
    result = reader(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    del result
    return peak


RSS_CHILD = """
import json, sys, time
sys.path.insert(0, {repo!r})
sys.path.insert(0, {bench!r})
t0 = time.perf_counter()
from parse import our_reader
_, reader = our_reader()
t1 = time.perf_counter()
reader({warm!r})
t2 = time.perf_counter()

def status(key):
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(key):
                return int(line.split()[1])

with open("/proc/self/clear_refs", "w") as f:  # reset the peak (VmHWM) to the current RSS
    f.write("5")
before = status("VmRSS:")
anon_before = status("RssAnon:")
print("ready", flush=True)
sys.stdin.readline()  # the parent starts polling RssAnon, then lets us read
result = reader({path!r})
print(json.dumps({{"before_kib": before, "peak_kib": status("VmHWM:"), "import_s": t1 - t0,
                  "first_read_s": t2 - t1, "anon_before_kib": anon_before}}), flush=True)
sys.stdin.readline()  # keep the result alive until the parent has taken its last sample
"""


def fresh_process(path: Path) -> dict | None:
    """In a fresh process: import time, first (small) read, peak RSS growth reading ``path``.

    Linux only (/proc); None elsewhere.
    """
    if not Path("/proc/self/clear_refs").exists():
        return None
    warm = str(WARMUP_LOG if WARMUP_LOG.exists() else path)
    code = RSS_CHILD.format(repo=str(REPO), bench=str(REPO / "bench"), warm=warm, path=str(path))
    child = subprocess.Popen([sys.executable, "-c", code], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, cwd=str(REPO))
    if child.stdout.readline().strip() != "ready":
        print(child.communicate()[1], file=sys.stderr)
        return None
    status_file = Path(f"/proc/{child.pid}/status")
    anon_peak = 0
    child.stdin.write("go\n")
    child.stdin.flush()
    # poll the child's anonymous resident memory (not the file's page-cache pages) from outside,
    # so the sampling also sees the compiled kernels, which hold the GIL
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(child.stdout, selectors.EVENT_READ)
    line = ""
    while not line:
        for text in status_file.read_text().splitlines():
            if text.startswith("RssAnon:"):
                anon_peak = max(anon_peak, int(text.split()[1]))
        if sel.select(timeout=0.0005):
            line = child.stdout.readline()
    for text in status_file.read_text().splitlines():
        if text.startswith("RssAnon:"):
            anon_peak = max(anon_peak, int(text.split()[1]))
    out, err = child.communicate("done\n")
    if child.returncode != 0 or not line.strip():
        print(err, file=sys.stderr)
        return None
    info = json.loads(line)
    info["anon_peak_kib"] = anon_peak
    return info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG)
    ap.add_argument("--mb", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-pymavlink", action="store_true")
    args = ap.parse_args(argv)
    if not args.log.exists():
        print(f"{args.log} not found (needs ../shared/real_logs)", file=sys.stderr)
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        path = build_big_log(args.log, args.mb, Path(tmp))
        size = path.stat().st_size
        mb = size / 1e6
        print(f"file: {path.name} ({mb:.1f} MB = copies of {args.log.name})")
        # every file is memory-mapped (reads of the map are SIGBUS-guarded, flightlog.fileio); a
        # file modified just now was read into memory before the guard: time both cases
        settle(path)
        label, cold, best, best_cpu, rows, median = time_ours(path, args.repeat)
        print(f"ours: {label}")
        print(f"  warm-up: one read of {WARMUP_LOG.name} first ({cold:.3f} s; kernels already loaded by "
              f"building the file)")
        print(f"  settled file (mapped), best of {args.repeat}: {best:.4f} s wall -> {mb / best:8.1f} MB/s; "
              f"{best_cpu:.4f} s CPU -> {mb / best_cpu:8.1f} MB/s  ({rows} rows); median {median:.4f} s wall")
        path.touch()
        _, _, live, live_cpu, _, live_median = time_ours(path, args.repeat)
        print(f"  live file (modified just now; mapped too), best of {args.repeat}: {live:.4f} s wall; "
              f"{live_cpu:.4f} s CPU; median {live_median:.4f} s wall")
        settle(path)
        tables_label, _, tables, tables_cpu, _, tables_median = time_ours(path, args.repeat, frames=False)
        print(f"  {tables_label}, best of {args.repeat}: {tables:.4f} s wall; {tables_cpu:.4f} s CPU; "
              f"median {tables_median:.4f} s wall")
        if not args.skip_pymavlink:
            baselines = (("(a) pymavlink DFReader_binary + recv_msg loop (messages unpacked, values not accessed)", False),
                         ("(b) pymavlink DFReader_binary + recv_msg + m.to_dict() (every field's value accessed)", True))
            for title, access in baselines:
                pm_s, pm_cpu, pm_count = time_pymavlink(path, access)
                print(f"{title}, whole file once:")
                print(f"  {pm_s:.2f} s wall -> {mb / pm_s:8.2f} MB/s; {pm_cpu:.2f} s CPU -> {mb / pm_cpu:8.2f} MB/s "
                      f"({pm_count} messages)")
                print(f"  ratio ours vs {title[:3]}: {pm_s / best:.0f}x wall, {pm_cpu / best_cpu:.0f}x CPU time "
                      f"(CPU time is the fairer figure on a shared machine); {pm_s / median:.0f}x against our median;"
                      f" live file {pm_s / live:.0f}x wall, {pm_cpu / live_cpu:.0f}x CPU;"
                      f" read without frames {pm_s / tables:.0f}x wall, {pm_cpu / tables_cpu:.0f}x CPU")
        peak = tracemalloc_peak(path)
        print(f"memory: tracemalloc peak {peak / 1e6:.1f} MB = {peak / size:.2f} x file size")
        info = fresh_process(path)
        if info is not None:
            growth = (info["peak_kib"] - info["before_kib"]) * 1024
            print(f"        peak RSS growth in a fresh process {growth / 1e6:.1f} MB = {growth / size:.2f} x file size "
                  f"(includes the mmapped file's pages)")
            anon = (info["anon_peak_kib"] - info["anon_before_kib"]) * 1024
            print(f"        peak anonymous RSS growth (sampled from outside every ~0.5 ms) {anon / 1e6:.1f} MB = "
                  f"{anon / size:.2f} x file size (the memory the read allocates; the file's pages are page cache)")
            print(f"fresh process: import {info['import_s']:.2f} s, first read of {WARMUP_LOG.name} "
                  f"{info['first_read_s']:.2f} s (first calls: the rest of the imports, the C kernels' library)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
