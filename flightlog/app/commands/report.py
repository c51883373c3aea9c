"""``flightlog report LOG [-o FILE.html] [--replay hybrid,cascade-pid] [--phases SPEC] [--vehicle FILE.toml] [--thresholds FILE.toml]``.

Writes one self-contained HTML page and, beside it, ``FILE.json`` with every number (the
``flightlog.metrics/1`` document, plus the replay document under ``"replay"`` when asked).
The default output is ``<log name>.html`` in the current folder. Stage lines with the elapsed
time go to stderr when it is a terminal.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from flightlog.app.commands._common import check_output_file
from flightlog.errors import UsageError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="self-contained HTML report (tables, figures, replay) plus its JSON",
                       description="Evaluate a log and write an offline HTML report and a JSON file beside it.")
    p.add_argument("log", help="a .bin, .log or .tlog file")
    p.add_argument("-o", "--output", metavar="FILE.html",
                   help="the HTML file to write (default: <log name>.html in the current folder); "
                        "FILE.json is written beside it")
    p.add_argument("--replay", metavar="RUNS",
                   help="also replay the setpoints through these controllers: hybrid, cascade-pid, as-flown "
                        "(comma-separated); as-flown (ArduPilot with the log's gains: the self-replay that says "
                        "whether the model explains the flight) always runs first, as in 'flightlog replay'")
    p.add_argument("--phases", metavar="SPEC",
                   help="explicit phases in seconds since boot, e.g. takeoff=0:200,flight=200:1250,land=1250:1500")
    p.add_argument("--vehicle", metavar="FILE.toml", help="vehicle parameters for the replay (TOML)")
    p.add_argument("--disturbance", metavar="SPEC",
                   help="disturbances for the replay runs, as in 'flightlog replay --disturbance' "
                        "(e.g. chimney:6.5,torque:0.05)")
    p.add_argument("--thresholds", metavar="FILE.toml",
                   help="verdict thresholds (keys of flightlog.evaluation.verdict.VerdictThresholds, flat or in a "
                        "[verdict] table), e.g. vibration_warn_mps2 = 20")
    p.add_argument("--steps-against", metavar="OTHER_LOG",
                   help="another log (e.g. before a retune) whose rate-loop step responses are drawn dashed on "
                        "the same plots and compared metric by metric with this log's")
    p.add_argument("--no-figures", action="store_true", help="tables only (faster, smaller)")
    p.add_argument("--quiet", action="store_true", help="nothing on stderr but errors")
    p.set_defaults(run=run)


def _progress(enabled: bool):
    start = time.perf_counter()

    def say(stage: str) -> None:
        if enabled:
            print(f"flightlog report: {time.perf_counter() - start:6.1f} s  {stage}", file=sys.stderr, flush=True)

    return say


def _thresholds(path: str | None):
    """The verdict thresholds of ``--thresholds FILE.toml`` (the defaults without it)."""
    from flightlog.evaluation.verdict import DEFAULT_THRESHOLDS, VerdictThresholds

    if path is None:
        return DEFAULT_THRESHOLDS
    try:
        text = Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"--thresholds: {path}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        return VerdictThresholds.from_toml(text)
    except UsageError as exc:
        raise UsageError(f"--thresholds: {path}: {exc}") from None


def run(args: argparse.Namespace) -> int:
    import flightlog
    from flightlog.app.report import json_path_for, parse_replay_list, write_report

    replay = parse_replay_list(args.replay)
    if args.phases is not None:
        from flightlog.evaluation.phases import parse_phase_spec

        parse_phase_spec(args.phases)  # usage errors before the (long) read
    if args.vehicle is not None and not Path(args.vehicle).is_file():
        raise UsageError(f"--vehicle: {args.vehicle}: no such file")
    if args.vehicle is not None and not replay:
        raise UsageError("--vehicle is only used with --replay")
    if args.disturbance is not None:
        if not replay:
            raise UsageError("--disturbance is only used with --replay")
        from flightlog.replay.disturbances import parse_spec

        parse_spec(args.disturbance)  # usage errors before the (long) read
    thresholds = _thresholds(args.thresholds)
    output = Path(args.output) if args.output else Path.cwd() / (Path(args.log).stem + ".html")
    if output.suffix.lower() != ".html":
        raise UsageError(f"-o: {output}: the report file must end in .html (the JSON goes beside it)")
    check_output_file(output)  # before the (long) analysis
    check_output_file(json_path_for(output), "-o (its JSON)")
    say = _progress(not args.quiet and sys.stderr.isatty())
    say(f"reading {args.log}")
    log = flightlog.read(args.log)
    other = None
    if args.steps_against is not None:
        say(f"reading {args.steps_against}")
        other = flightlog.read(args.steps_against)
    html_path, json_path = write_report(log, output, phases_spec=args.phases, replay=replay,
                                        vehicle_file=args.vehicle, disturbance=args.disturbance,
                                        figures=not args.no_figures, thresholds=thresholds, progress=say,
                                        steps_against=other)
    say("done")
    if not args.quiet:
        print(f"wrote {html_path} and {json_path}", file=sys.stderr)
    return 0
