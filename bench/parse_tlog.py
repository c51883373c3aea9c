"""Benchmark: flightlog's tlog and text-log readers against pymavlink on the same files, warm.

Usage: ``python bench/parse_tlog.py [--rounds N] [FILES...]``. Without files: every .tlog / .log
in ../shared/real_logs, plus two files of tens of MB made from them in a temporary folder (the
text log's lines repeated to 20 MB; the largest tlog repeated to 20 MB, entries whole).

pymavlink is timed the way users read a log: a ``recv_msg()`` loop touching every field of every
message (``to_dict()``), since pymavlink's text reader converts values only on access. Ours is
``flightlog.formats`` ``parse_textlog`` / ``parse_tlog`` on the file's bytes, then every
message's DataFrame built (frames are built on first access), warm (kernels loaded, dialect tables built). Each round times pymavlink once and
ours three times (best of three) back to back, so both see the same machine load; the ratio
per round is pymavlink / ours, and the median and range over the rounds are printed. Times are
CPU seconds of this process (``time.process_time``).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flightlog.formats.textlog import parse_textlog  # noqa: E402
from flightlog.formats.tlog import parse_tlog  # noqa: E402

#: size of the large files made from the real ones
BIG_MB = 20


def _is_tlog(path: Path) -> bool:
    return path.suffix.lower() == ".tlog"


def _pymavlink_seconds(path: Path) -> float:
    from pymavlink import DFReader, mavutil

    start = time.process_time()
    reader = mavutil.mavlink_connection(str(path)) if _is_tlog(path) else DFReader.DFReader_text(str(path))
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        m.to_dict()
    return time.process_time() - start


def _ours_seconds(path: Path, data: bytes) -> float:
    parse = parse_tlog if _is_tlog(path) else parse_textlog
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        parsed = parse(data)
        for name in parsed.messages:  # every message's DataFrame (built on first access)
            parsed.messages[name]  # noqa: B018
        best = min(best, time.process_time() - start)
    return best


def _big_text_log(directory: Path, source: Path, size_mb: float = BIG_MB) -> Path:
    """The FMT lines of ``source`` once, then its other lines (from the first FMT on) repeated."""
    lines = source.read_bytes().splitlines(keepends=True)
    first = next(k for k, line in enumerate(lines) if line.startswith(b"FMT"))
    fmts = b"".join(line for line in lines[first:] if line.startswith(b"FMT"))
    body = b"".join(line for line in lines[first:] if not line.startswith(b"FMT"))
    path = directory / f"big_text_{size_mb:.0f}mb.log"
    path.write_bytes(fmts + body * max(1, round(size_mb * 1e6 / len(body))))
    return path


def _big_tlog(directory: Path, source: Path, size_mb: float = BIG_MB) -> Path:
    """``source`` repeated: every entry whole; time runs back at each join (minutes, well inside
    the readers' three-day resynchronisation window)."""
    data = source.read_bytes()
    path = directory / f"big_{source.stem[:12]}_{size_mb:.0f}mb.tlog"
    path.write_bytes(data * max(1, round(size_mb * 1e6 / len(data))))
    return path


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="*", type=Path)
    ap.add_argument("--rounds", type=int, default=3, help="paired rounds per file (default 3)")
    args = ap.parse_args(argv)
    files = list(args.files) or sorted(
        p for p in (ROOT.parent / "shared" / "real_logs").glob("*") if p.suffix.lower() in {".tlog", ".log"})
    big_dir = None
    if not args.files and files:
        big_dir = Path(tempfile.mkdtemp(prefix="flightlog_bench_"))
        texts = [p for p in files if not _is_tlog(p)]
        tlogs = sorted((p for p in files if _is_tlog(p)), key=lambda p: p.stat().st_size)
        files += [_big_text_log(big_dir, texts[0])] if texts else []
        files += [_big_tlog(big_dir, tlogs[-1])] if tlogs else []
    print(f"{'file':<44}{'MB':>7}{'flightlog ms':>14}{'MB/s':>8}{'pymavlink ms':>14}{'MB/s':>7}   "
          f"ratio median [min..max] over {args.rounds} rounds")
    try:
        for path in files:
            size_mb = path.stat().st_size / 1e6
            data = path.read_bytes()
            (parse_tlog if _is_tlog(path) else parse_textlog)(data)  # warm up (kernels, dialect tables)
            ours, theirs = [], []
            for _ in range(args.rounds):
                ours.append(_ours_seconds(path, data))
                theirs.append(_pymavlink_seconds(path))
            ratios = [t / o for t, o in zip(theirs, ours)]
            o, t = statistics.median(ours), statistics.median(theirs)
            print(f"{path.name[:43]:<44}{size_mb:>7.2f}{o * 1e3:>14.1f}{size_mb / o:>8.1f}{t * 1e3:>14.0f}"
                  f"{size_mb / t:>7.2f}   {statistics.median(ratios):.0f}x [{min(ratios):.0f}..{max(ratios):.0f}]",
                  flush=True)
    finally:
        if big_dir is not None:
            shutil.rmtree(big_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
