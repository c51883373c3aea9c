"""``flightlog compare (--db DB | LOGS...)``: compare groups of flights (firmware, gains, params, label,
dir, run, tuning, robustness)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flightlog.app.choices import FIDELITY_STATISTICS, GROUP_BY, STATISTICS
from flightlog.app.commands._common import check_output_file, write_text
from flightlog.errors import UsageError

#: flightlog.evaluation.ranktests.ADJUSTMENTS, spelled here so building the parser imports no scipy
ADJUST_CHOICES = ("holm", "bh")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "compare", help="compare groups of stored flights: per-log medians with exact CIs, paired or unpaired "
                        "rank tests, effect sizes",
        description="Group the flights of a result database (or of LOGS, evaluated now into a temporary "
                    "database) and compare them per phase and axis against a baseline group. Flights are "
                    "summarised per replicate (a log, or a simulated scenario and seed); groups that fly the "
                    "same flights (replays, the same seeds) get a Wilcoxon signed-rank test on the paired "
                    "differences, others a Mann-Whitney U test; medians and differences get distribution-free "
                    "confidence intervals (none where n is too small); every test of the comparison is "
                    "adjusted as one family. Also: box plots, effect sizes and the parameter differences "
                    "between groups. Replay runs are groups of their own.")
    p.add_argument("logs", nargs="*", metavar="LOG", help="logs or directories (instead of --db)")
    p.add_argument("--db", help="result database written by 'flightlog batch'")
    p.add_argument("--by", choices=GROUP_BY, default="firmware", help="what makes a group (default: firmware)")
    p.add_argument("--baseline", metavar="KEY",
                   help="group the others are tested against (default: the largest group)")
    p.add_argument("--metric", choices=STATISTICS + FIDELITY_STATISTICS, default="mean_abs_error",
                   help="per-flight statistic compared (default: mean_abs_error); ratio: the replay's fidelity "
                        "per flight and axis (rmse simulated vs recorded / rmse setpoint vs recorded; with "
                        "--runs as_flown: how well the model explains the flights of each group)")
    p.add_argument("--axes", metavar="LIST", help="compare only these axes (comma separated, e.g. roll,pitch,yaw,alt)")
    p.add_argument("--phases", metavar="LIST", help="compare only these phases (comma separated: takeoff,flight,land)")
    p.add_argument("--runs", metavar="LIST", help="compare only these runs (recorded,hybrid,cascade_pid)")
    p.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    p.add_argument("--confidence", type=float, default=0.95, help="confidence level of the intervals (default 0.95)")
    p.add_argument("--adjust", choices=ADJUST_CHOICES, default="holm",
                   help="adjustment over all tests of the comparison: holm (family-wise error, default) or "
                        "bh (Benjamini-Hochberg false discovery rate)")
    # the bootstrap is gone (the intervals are exact): accepted so old command lines still run, with a warning
    p.add_argument("--seed", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--resamples", type=int, default=None, help=argparse.SUPPRESS)
    p.add_argument("--replay", default=None, metavar="RUNS", help="with LOGS: replay runs to add (hybrid,cascade-pid)")
    p.add_argument("--jobs", "-j", type=int, default=None, help="with LOGS: worker processes")
    p.add_argument("--label", default=None, help="with LOGS: label stored with the logs")
    p.add_argument("--json", action="store_true", help="print the comparison as JSON")
    p.add_argument("-o", "--output", help="write an HTML page (or JSON with --json) to this file")
    p.set_defaults(run=run)


def _evaluate_logs(args: argparse.Namespace, store) -> None:
    from flightlog.app.batch import discover_logs, run_batch
    from flightlog.app.commands.batch import parse_replay

    discovery = discover_logs(args.logs)
    summary = run_batch(discovery, store, jobs=args.jobs, label=args.label, replay=parse_replay(args.replay))
    skipped = list(summary.failures) + [(path, error) for path, _, error in summary.run_failures]
    for path, error in skipped:
        print(f"flightlog compare: skipped {error if error.startswith(path) else path + ': ' + error}",
              file=sys.stderr)


def _names(text: str | None) -> list[str] | None:
    return [t.strip() for t in text.split(",") if t.strip()] if text else None


def run(args: argparse.Namespace) -> int:
    from flightlog.app.batch import ResultStore
    from flightlog.app.commands.batch import check_paths_exist
    from flightlog.app.batch.compare_text import render_text
    from flightlog.app.batch.comparison import compare_store
    from flightlog.jsonout import dumps

    if bool(args.db) == bool(args.logs):
        raise UsageError("compare needs either --db DB or LOG paths (not both)")
    for option in ("seed", "resamples"):
        if getattr(args, option) is not None:
            print(f"flightlog compare: --{option} is ignored: the intervals are exact order-statistic and "
                  "Hodges-Lehmann intervals, no bootstrap", file=sys.stderr)
    if not 0.0 < args.alpha < 1.0:
        raise UsageError(f"--alpha must be between 0 and 1, not {args.alpha}")
    if not 0.5 <= args.confidence <= 0.999:
        raise UsageError(f"--confidence must be between 0.5 and 0.999, not {args.confidence}")
    if args.db and not Path(args.db).is_file():
        raise UsageError(f"--db {args.db}: no such database (run 'flightlog batch ... --db {args.db}' first)")
    if args.logs:
        check_paths_exist(args.logs)
    check_output_file(args.output)
    with ResultStore(args.db or ":memory:") as store:
        if args.logs:
            _evaluate_logs(args, store)
        document = compare_store(store, by=args.by, statistic=args.metric, baseline=args.baseline,
                                 alpha=args.alpha, confidence=args.confidence, adjustment=args.adjust,
                                 axes=_names(args.axes), phases=_names(args.phases),
                                 runs=[r.replace("-", "_") for r in _names(args.runs) or []] or None)
    if args.json:
        write_text(dumps(document), args.output, "compare")
    elif args.output:
        from flightlog.app.batch.compare_html import build_context, render

        write_text(render(build_context(document)), args.output, "compare")
    else:
        write_text(render_text(document), None)
    return 0
