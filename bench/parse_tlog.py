"""Benchmark: flightlog's tlog and text-log readers against pymavlink on the same files.

Usage: ``python bench/parse_tlog.py [FILES...]`` (default: every .tlog / .log in
../shared/real_logs). Prints MB/s and the speed ratio. pymavlink is timed the way users read
a log: a ``recv_msg()`` loop touching every field of every message (``to_dict()``), since
pymavlink's text reader converts values only on access. Ours is timed warm (numba compiled,
dialect tables built), best of 3. Times are CPU seconds of this process
(`time.process_time`), so other load on the machine does not skew the ratio.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flightlog.formats.textlog import parse_textlog  # noqa: E402
from flightlog.formats.tlog import parse_tlog  # noqa: E402


def _pymavlink_seconds(path: Path) -> float:
    from pymavlink import DFReader, mavutil

    start = time.process_time()
    if path.suffix.lower() == ".tlog":
        reader = mavutil.mavlink_connection(str(path))
    else:
        reader = DFReader.DFReader_text(str(path))
    while True:
        m = reader.recv_msg()
        if m is None:
            break
        m.to_dict()
    return time.process_time() - start


def _ours_seconds(path: Path) -> float:
    data = path.read_bytes()
    parse = parse_tlog if path.suffix.lower() == ".tlog" else parse_textlog
    parse(data)  # warm up (numba, dialect tables)
    best = float("inf")
    for _ in range(3):
        start = time.process_time()
        parse(path.read_bytes())
        best = min(best, time.process_time() - start)
    return best


#: size of the text log made by repeating the real one's records (there is no text writer)
BIG_TEXT_MB = 20


def _big_text_log(directory: Path, source: Path, size_mb: float = BIG_TEXT_MB) -> Path:
    """A text log of about ``size_mb`` MB: the FMT lines of ``source`` once, then its other
    lines (from the first FMT on) repeated."""
    lines = source.read_bytes().splitlines(keepends=True)
    first = next(k for k, line in enumerate(lines) if line.startswith(b"FMT"))
    fmts = b"".join(line for line in lines[first:] if line.startswith(b"FMT"))
    body = b"".join(line for line in lines[first:] if not line.startswith(b"FMT"))
    path = directory / f"big_text_{size_mb:.0f}mb.log"
    path.write_bytes(fmts + body * max(1, round(size_mb * 1e6 / len(body))))
    return path


def main(argv: list[str]) -> int:
    files = [Path(a) for a in argv] or sorted(
        p for p in (ROOT.parent / "shared" / "real_logs").glob("*") if p.suffix.lower() in {".tlog", ".log"}
    )
    texts = [p for p in files if p.suffix.lower() == ".log"]
    big_dir = Path(tempfile.mkdtemp(prefix="flightlog_bench_")) if texts and not argv else None
    if big_dir is not None:
        files.append(_big_text_log(big_dir, texts[0]))
    for path in files:
        size_mb = path.stat().st_size / 1e6
        ours = _ours_seconds(path)
        theirs = _pymavlink_seconds(path)
        sys.stdout.write(
            f"{path.name}: {size_mb:.2f} MB  flightlog {ours * 1e3:.1f} ms ({size_mb / ours:.1f} MB/s)  "
            f"pymavlink {theirs * 1e3:.0f} ms ({size_mb / theirs:.2f} MB/s)  ratio {theirs / ours:.0f}x\n"
        )
    if big_dir is not None:
        shutil.rmtree(big_dir)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
