"""``flightlog metrics LOG [--phases SPEC] [--json | --csv] [-o FILE]``: tracking metrics per phase.

Without an option it prints tables laid out like the paper's Tables I-III (rows takeoff /
flight / land; per axis mean error, standard deviation, % error). ``--json`` writes the
``flightlog.metrics/1`` document, ``--csv`` one row per flight, phase and axis.
"""

from __future__ import annotations

import argparse

from flightlog.app.commands._common import check_output_file, write_text


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("metrics", help="tracking metrics per flight, phase and axis (paper Tables I-III)",
                       description="Find flights and their takeoff / flight / land phases, pair every setpoint "
                                   "with its actual value and report mean |error|, std and % error per phase.")
    p.add_argument("log", help="a .bin, .log or .tlog file")
    p.add_argument("--phases", metavar="SPEC",
                   help="explicit phases in seconds since boot, e.g. takeoff=0:200,flight=200:1250,land=1250:1500 "
                        "(the log is then evaluated as one flight with exactly these phases)")
    p.add_argument("--percent", choices=("flight", "phase"), default="flight",
                   help="denominator of the %% error: the mean |actual| over the whole flight, one for all its "
                        "phases (the paper's convention, default), or within each phase")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="write the flightlog.metrics/1 JSON document")
    out.add_argument("--csv", action="store_true", help="write one CSV row per flight, phase and axis")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import flightlog
    from flightlog.errors import UsageError
    from flightlog.evaluation.document import evaluate
    from flightlog.evaluation.phases import parse_phase_spec
    from flightlog.evaluation.tables import format_tables, to_csv
    from flightlog.jsonout import dumps

    try:
        phases = parse_phase_spec(args.phases) if args.phases is not None else None  # usage errors before reading
        check_output_file(args.output)
        log = flightlog.read(args.log)
        result = evaluate(log, overrides=phases, percent_basis=args.percent)
    except UsageError as exc:
        if args.phases is None or str(exc).startswith("--phases"):
            raise
        raise UsageError(f"--phases: {exc}") from exc
    if args.json:
        text = dumps(result.to_dict())
    elif args.csv:
        text = to_csv(result)
    else:
        text = format_tables(result)
    write_text(text, args.output, "metrics")
    return 0
