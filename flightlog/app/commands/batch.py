"""``flightlog batch PATHS... --db results.sqlite``: evaluate many logs into a SQLite store."""

from __future__ import annotations

import argparse
import os
import sys

from flightlog.app.commands._common import check_output_file
from flightlog.errors import UsageError

EXIT_SOME_FAILED = 3
MAX_LISTED = 40


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "batch", help="evaluate many logs (metrics, optional replay) into a SQLite database",
        description="Find logs under PATHS by their content, evaluate each (per flight, phase and axis "
                    "tracking metrics; replay runs with --replay) and store the results in a SQLite "
                    "database. Logs already stored (same sha256 and flightlog version) are skipped; each "
                    "log is committed when it finishes; a bad log is recorded with its error and the batch "
                    "goes on. Exit code 3 when some logs failed.")
    p.add_argument("paths", nargs="+", metavar="PATH", help="log files or directories (searched recursively)")
    p.add_argument("--db", required=True, help="SQLite result database (created when missing)")
    p.add_argument("--jobs", "-j", type=int, default=None,
                   help="worker processes of the local pool (default: number of cores; 0 = in this process)")
    p.add_argument("--label", default=None,
                   help="a label stored with every log this batch evaluates (a log keeps the label of its first "
                        "evaluation; logs already stored are skipped)")
    p.add_argument("--replay", default=None, metavar="RUNS",
                   help="replay runs to add, comma separated: as-flown,hybrid,cascade-pid (include "
                        "as-flown to store the self-replay that says whether the model explains each flight; "
                        "compare notes counterfactual metrics without it)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help="run on an existing Dask distributed scheduler instead of the local pool")
    p.add_argument("--no-progress", action="store_true",
                   help="no progress bar on stderr (it is drawn only when stderr is a terminal)")
    p.set_defaults(run=run)


def parse_replay(text: str | None) -> tuple[str, ...]:
    """``"hybrid,cascade-pid"`` -> ``("hybrid", "cascade_pid")``."""
    from flightlog.app.report.analysis import parse_replay_list

    return parse_replay_list(text)


def check_paths_exist(paths) -> None:
    """A named path that does not exist is a usage error (a typo), found before anything is created."""
    missing = [str(p) for p in paths if not os.path.lexists(p)]
    if missing:
        raise UsageError(f"{', '.join(missing)}: no such file or directory")


def progress_bar(total: int, disabled: bool):
    """A tqdm bar on stderr, drawn only when stderr is a terminal (never into a file or pipe)."""
    from tqdm import tqdm

    return tqdm(total=total, unit="log", file=sys.stderr, disable=disabled or not sys.stderr.isatty(),
                dynamic_ncols=True)


def summary_lines(discovery, summary, counts: dict, db: str) -> list[str]:
    """What a batch prints: counts of logs (failed logs counted once) and, apart, failed replay runs."""
    failed_runs = summary.run_failures
    lines = [
        f"{len(discovery.logs)} log(s) found ({discovery.ignored} other file(s) ignored); "
        f"{summary.evaluated} evaluated, {summary.skipped} skipped, {len(summary.failures)} log(s) failed"
        + (f", {len(failed_runs)} replay run(s) failed on {len({path for path, _, _ in failed_runs})} log(s)"
           if failed_runs else "")
        + f" in {summary.elapsed_s:.1f} s on {summary.workers}",
        f"database {db}: {counts['logs']} logs, {counts['runs']} runs, {counts['metrics']} metric rows, "
        f"{counts['failures']} failures",
    ]
    listed = [(path, error) for path, error in summary.failures] + [(path, error) for path, _, error in failed_runs]
    if listed:
        lines.append("failed:")
        for path, error in listed[:MAX_LISTED]:
            lines.append(f"  {error}" if error.startswith(path) else f"  {path}: {error}")
        if len(listed) > MAX_LISTED:
            lines.append(f"  ... and {len(listed) - MAX_LISTED} more (table 'failures' in the database)")
    return lines


def run(args: argparse.Namespace) -> int:
    from flightlog.app.batch import ResultStore, discover_logs, run_batch

    if args.jobs is not None and args.jobs < 0:
        raise UsageError("--jobs must be 0 or more")
    replay = parse_replay(args.replay)
    check_paths_exist(args.paths)
    check_output_file(args.db, "--db")
    discovery = discover_logs(args.paths)
    bar: list = []

    def planned(total: int, skipped: int) -> None:
        if skipped:
            print(f"flightlog batch: {skipped} log(s) already stored, skipped", file=sys.stderr)
        bar.append(progress_bar(total, args.no_progress))

    def done(outcome, n: int, total: int) -> None:
        bar[0].set_postfix_str(outcome.task.path.rsplit("/", 1)[-1][-30:], refresh=False)
        bar[0].update(1)

    with ResultStore(args.db) as store:
        try:
            summary = run_batch(discovery, store, jobs=args.jobs, label=args.label, replay=replay,
                                scheduler=args.scheduler, on_result=done, on_planned=planned)
        finally:
            if bar:
                bar[0].close()
        counts = store.counts()
    sys.stdout.write("\n".join(summary_lines(discovery, summary, counts, args.db)) + "\n")
    return 0 if summary.ok else EXIT_SOME_FAILED
