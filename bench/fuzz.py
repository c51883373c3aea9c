"""Fuzz campaign: damaged variants of the real logs through every stage, counted per stage and kind.

Each variant is (log, kind, seed): one of the 37 kinds of damage of ``tests/mutate.py``, seeded,
applied to a real log of ``../shared/real_logs`` (or ``--logs DIR``) or a sample log. Variants
run in worker processes with an address-space limit (``resource.setrlimit(RLIMIT_AS)``, default
4 GiB) and a wall-time limit per stage (a worker past it is killed and restarted), through:

* ``read``      ``flightlog.read``
* ``evaluate``  ``flightlog.evaluation.evaluate``
* ``metrics``   the ``flightlog.metrics/1`` document as JSON
* ``replay``    ``flightlog.replay.log_replay.replay_log`` (both controllers)
* ``report``    ``flightlog.app.report.write_report`` (HTML + JSON)
* ``batch``     ``flightlog batch FILE --db DB --jobs 1`` (the CLI's ``main``)
* ``compare``   ``flightlog compare --db DB -o OUT.html``

``read``/``evaluate``/``metrics`` run for every variant; the four slow stages for every
``--heavy-every``-th. An outcome is ``ok``, ``error`` (a documented FlightLogError, or for the
CLI stages a one-line error without "internal error"), ``exception`` (anything else: a bug),
``memory`` (MemoryError), ``timeout`` or ``died`` (the worker process ended: a signal, the memory
limit) -- or ``skipped`` when an earlier stage gave nothing to work on. The last lines list each
distinct failure once, with the command that makes it again::

    python bench/fuzz.py [--variants 400] [--jobs 2] [--stages read,evaluate,...] [--heavy-every 25]
    python bench/fuzz.py --reproduce LOG KIND SEED        # one variant, traceback shown
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import resource
import select
import subprocess
import sys
import tempfile
import time
import traceback
from collections import Counter, defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

STAGES = ("read", "evaluate", "metrics", "replay", "report", "batch", "compare")
HEAVY = frozenset({"replay", "report", "batch", "compare"})
#: wall-time limit per stage (s); a worker still busy after it is killed
LIMITS_S = {"read": 60, "evaluate": 120, "metrics": 60, "replay": 300, "report": 300, "batch": 300, "compare": 120}
SUFFIX = {"dataflash": ".bin", "text": ".log", "tlog": ".tlog"}


def log_files(folder: Path) -> list[Path]:
    logs = sorted(p for p in folder.iterdir() if p.suffix.lower() in (".bin", ".log", ".tlog")) if folder.is_dir() else []
    return logs + sorted((REPO / "sample_logs").glob("*.bin"))


def format_of(path: Path) -> str:
    from flightlog.formats import detect_format

    return detect_format(path)


def plan(logs: list[Path], n: int, seed: int, kinds: list[str] | None) -> list[tuple[str, str, int]]:
    """(log path, kind, seed) round-robin over every (log, applicable kind) pair, the pairs in a
    seeded order (so a short campaign still spans the logs and the kinds)."""
    import numpy as np

    from mutate import kinds_for

    pairs = []
    for path in logs:
        fmt = format_of(path)
        pairs += [(str(path), kind) for kind in kinds_for(fmt) if kinds is None or kind in kinds]
    pairs = [pairs[k] for k in np.random.default_rng(seed).permutation(len(pairs))]
    out = []
    k = 0
    while len(out) < n and pairs:
        path, kind = pairs[k % len(pairs)]
        out.append((path, kind, seed + k // len(pairs)))
        k += 1
    return out


# --------------------------------------------------------------------------- the worker
def _other_log(path: Path, fmt: str) -> bytes:
    """Another clean log of the same format (for the kinds that join logs)."""
    same = [p for p in log_files(path.parent) if p != path and p.suffix.lower() == path.suffix.lower()]
    return same[0].read_bytes() if same else path.read_bytes()


def _signature(exc: BaseException) -> str:
    """Exception type and the innermost flightlog frame: one failure, however often it is met."""
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if "/flightlog/" in f.filename
              or "/evaluation/" in f.filename or "/replay/" in f.filename]
    where = f"{Path(frames[-1].filename).name}:{frames[-1].lineno} {frames[-1].name}" if frames else "?"
    return f"{type(exc).__name__} at {where}"


def _cli(argv: list[str]) -> tuple[str, str]:
    from flightlog.app.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(argv)
    text = err.getvalue().strip()
    if "internal error" in text:
        return "exception", text.splitlines()[-1][:200]
    return ("ok" if code in (0, 3) else "error"), text.splitlines()[-1][:200] if text else f"exit {code}"


def run_stage(stage: str, state: dict, show: bool = False) -> tuple[str, str]:
    """(outcome, detail) of one stage; ``state`` carries the log and results between stages."""
    import flightlog
    from flightlog.errors import FlightLogError

    try:
        if stage == "read":
            state["log"] = flightlog.read(state["path"])
        elif stage == "batch":
            return _cli(["batch", state["path"], "--db", state["db"], "--jobs", "1"])
        elif stage == "compare":
            return _cli(["compare", "--db", state["db"], "-o", str(Path(state["tmp"]) / "compare.html")])
        elif "log" not in state:
            return "skipped", "no log"
        elif stage == "evaluate":
            from flightlog.evaluation import evaluate

            state["evaluation"] = evaluate(state["log"])
        elif stage == "metrics":
            from flightlog.jsonout import dumps

            if "evaluation" not in state:
                return "skipped", "no evaluation"
            dumps(state["evaluation"].to_dict())
        elif stage == "replay":
            from flightlog.replay.log_replay import replay_log

            replay_log(state["log"])
        elif stage == "report":
            from flightlog.app.report import write_report

            write_report(state["log"], Path(state["tmp"]) / "report.html")
        return "ok", ""
    except FlightLogError as exc:
        return "error", f"{type(exc).__name__}: {str(exc)[:160]}"
    except MemoryError as exc:
        return "memory", _signature(exc)
    except Exception as exc:  # noqa: BLE001 - what the campaign counts
        if show:
            traceback.print_exc()
        return "exception", f"{_signature(exc)}: {str(exc)[:160]}"


def make_variant(path: str, kind: str, seed: int, out_dir: Path) -> Path:
    from mutate import variant

    source = Path(path)
    fmt = format_of(source)
    data = variant(source.read_bytes(), kind, seed, _other_log(source, fmt) if kind.startswith("concat") else b"")
    target = out_dir / f"{source.stem}.{kind}.{seed}{SUFFIX[fmt]}"
    target.write_bytes(data)
    return target


def worker(mem_gib: float) -> int:
    """Read tasks (JSON lines) from stdin; write one JSON line per finished stage to stdout."""
    limit = int(mem_gib * 2**30)
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    import warnings

    warnings.simplefilter("ignore")
    import flightlog  # noqa: F401 - load the package before the limit bites
    for line in sys.stdin:
        task = json.loads(line)
        with tempfile.TemporaryDirectory() as tmp:
            try:
                path = make_variant(task["path"], task["kind"], task["seed"], Path(tmp))
            except Exception as exc:  # noqa: BLE001 - a mutator bug is the bench's, not the product's
                print(json.dumps({"stage": "make", "outcome": "exception", "detail": _signature(exc)}), flush=True)
                print(json.dumps({"done": True}), flush=True)
                continue
            state = {"path": str(path), "tmp": tmp, "db": str(Path(tmp) / "results.sqlite")}
            for stage in task["stages"]:
                print(json.dumps({"stage": stage, "started": True}), flush=True)
                outcome, detail = run_stage(stage, state)
                print(json.dumps({"stage": stage, "outcome": outcome, "detail": detail}), flush=True)
        print(json.dumps({"done": True}), flush=True)
    return 0


# --------------------------------------------------------------------------- the parent
class Worker:
    def __init__(self, mem_gib: float):
        self.mem_gib = mem_gib
        self.start()

    def start(self) -> None:
        self.proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()), "--worker",
                                      "--mem-gib", str(self.mem_gib)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True, cwd=str(REPO))
        self.pending = b""  # bytes read from the worker's stdout, not yet a whole line
        self.task = None
        self.stage = None
        self.deadline = None

    def send(self, task: dict) -> None:
        self.task = task
        self.stage = None
        self.deadline = time.monotonic() + 120  # making the variant
        self.proc.stdin.write(json.dumps(task) + "\n")
        self.proc.stdin.flush()

    def lines(self) -> list[str] | None:
        """The whole lines the worker has written (unbuffered: select() sees every byte); None
        when it has ended."""
        chunk = os.read(self.proc.stdout.fileno(), 65536)
        if not chunk:
            return None
        self.pending += chunk
        *whole, self.pending = self.pending.split(b"\n")
        return [line.decode() for line in whole]

    def kill(self) -> None:
        self.proc.kill()
        self.proc.wait()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.proc.stdin.close()
        self.proc.wait(timeout=30)


def campaign(tasks, jobs: int, mem_gib: float, report, progress=None) -> None:
    workers = [Worker(mem_gib) for _ in range(max(1, jobs))]
    pending = list(tasks)
    busy: dict[int, Worker] = {}
    finished = 0
    try:
        while pending or busy:
            for w in workers:
                if w.task is None and pending:
                    w.send(pending.pop(0))
                    busy[w.proc.stdout.fileno()] = w
            ready, _, _ = select.select(list(busy), [], [], 0.5)
            for fd in ready:
                w = busy[fd]
                lines = w.lines()
                if lines is None:  # the worker died (signal, memory limit)
                    code = w.proc.wait()
                    report(w.task, w.stage or "make", "died", f"worker ended ({code})")
                    del busy[fd]
                    w.start()
                    finished += 1
                    continue
                for line in lines:
                    msg = json.loads(line)
                    if msg.get("done"):
                        del busy[fd]
                        w.task = None
                        finished += 1
                        if progress is not None:
                            progress(finished)
                    elif msg.get("started"):
                        w.stage = msg["stage"]
                        w.deadline = time.monotonic() + LIMITS_S[msg["stage"]]
                    else:
                        report(w.task, msg["stage"], msg["outcome"], msg["detail"])
            now = time.monotonic()
            for fd, w in list(busy.items()):
                if w.deadline is not None and now > w.deadline:
                    report(w.task, w.stage or "make", "timeout", f"over {LIMITS_S.get(w.stage, 120)} s")
                    w.kill()
                    del busy[fd]
                    w.start()
                    finished += 1
    finally:
        for w in workers:
            with contextlib.suppress(Exception):
                w.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", type=int, default=400)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--stages", default=",".join(STAGES))
    ap.add_argument("--heavy-every", type=int, default=25)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--kinds", default=None, help="comma-separated kinds (default: all 37)")
    ap.add_argument("--mem-gib", type=float, default=4.0)
    ap.add_argument("--logs", type=Path, default=(REPO.parent / "shared" / "real_logs").resolve())
    ap.add_argument("--reproduce", nargs=3, metavar=("LOG", "KIND", "SEED"))
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args.mem_gib)
    stages = [s for s in args.stages.split(",") if s]
    if args.reproduce:
        return reproduce(*args.reproduce, stages)
    logs = log_files(args.logs)
    if not logs:
        print(f"no logs under {args.logs}", file=sys.stderr)
        return 1
    tasks = []
    for k, (path, kind, seed) in enumerate(plan(logs, args.variants, args.seed,
                                                 args.kinds.split(",") if args.kinds else None)):
        heavy = args.heavy_every > 0 and k % args.heavy_every == 0
        tasks.append({"path": path, "kind": kind, "seed": seed,
                      "stages": [s for s in stages if heavy or s not in HEAVY]})
    counts: dict[str, Counter] = defaultdict(Counter)
    by_kind: dict[tuple[str, str], Counter] = defaultdict(Counter)
    failures: dict[tuple[str, str], tuple[dict, int]] = {}
    started = time.monotonic()

    def report(task, stage, outcome, detail):
        counts[stage][outcome] += 1
        by_kind[(task["kind"], stage)][outcome] += 1
        if outcome in ("exception", "memory", "timeout", "died"):
            key = (stage, detail.split(": ")[0] if outcome == "exception" else outcome)
            seen = failures.get(key)
            failures[key] = (seen[0] if seen else {**task, "detail": detail}, (seen[1] if seen else 0) + 1)

    print(f"{len(tasks)} variants of {len(logs)} logs, {len({t['kind'] for t in tasks})} kinds, "
          f"{args.jobs} worker(s), {args.mem_gib:g} GiB each; slow stages for every {args.heavy_every}th", flush=True)
    def progress(done: int) -> None:
        if done % 100 == 0:
            bad = sum(c["exception"] + c["memory"] + c["timeout"] + c["died"] for c in counts.values())
            print(f"  {done}/{len(tasks)} variants, {bad} stage failures so far, "
                  f"{time.monotonic() - started:.0f} s", flush=True)

    campaign(tasks, args.jobs, args.mem_gib, report, progress)
    outcomes = ("ok", "error", "exception", "memory", "timeout", "died", "skipped")
    print(f"\n{'stage':9s} " + " ".join(f"{o:>9s}" for o in outcomes))
    for stage in stages:
        print(f"{stage:9s} " + " ".join(f"{counts[stage][o]:9d}" for o in outcomes))
    bad = [(kind, stage, c) for (kind, stage), c in sorted(by_kind.items())
           if c["exception"] + c["memory"] + c["timeout"] + c["died"]]
    if bad:
        print("\nfailures per kind and stage (exception / memory / timeout / died of n):")
        for kind, stage, c in bad:
            print(f"  {kind:20s} {stage:9s} {c['exception']} / {c['memory']} / {c['timeout']} / {c['died']} "
                  f"of {sum(c.values())}")
    if failures:
        print("\ndistinct failures (first variant that showed each):")
        for (stage, _), (task, times) in sorted(failures.items()):
            print(f"  [{stage}] x{times}: {task['detail']}")
            print(f"      python bench/fuzz.py --reproduce {task['path']} {task['kind']} {task['seed']}")
    print(f"\n{time.monotonic() - started:.0f} s")
    return 0


def reproduce(path: str, kind: str, seed: str, stages: list[str]) -> int:
    """Run one variant in this process, tracebacks shown."""
    import flightlog  # noqa: F401

    with tempfile.TemporaryDirectory() as tmp:
        target = make_variant(path, kind, int(seed), Path(tmp))
        print(f"variant: {target.name} ({target.stat().st_size} bytes)")
        state = {"path": str(target), "tmp": tmp, "db": str(Path(tmp) / "results.sqlite")}
        for stage in stages:
            outcome, detail = run_stage(stage, state, show=True)
            print(f"{stage:9s} {outcome:9s} {detail}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
