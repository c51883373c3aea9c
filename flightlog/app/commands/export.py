"""``flightlog export LOG --format csv|parquet -o DIR [--messages ATT,RATE]``."""

from __future__ import annotations

import argparse
import sys

from flightlog.app.choices import EXPORT_FORMATS
from flightlog.app.commands._common import check_output_folder, parse_message_list


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write message frames as CSV or Parquet files",
                       description="Write one CSV or Parquet file per message type into DIR.")
    p.add_argument("log", help="a .bin, .log or .tlog file")
    p.add_argument("--format", choices=EXPORT_FORMATS, default="csv", help="file format (default csv)")
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="output folder (created if needed)")
    p.add_argument("--messages", metavar="NAMES", help="comma-separated message names (default: all)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import flightlog
    from flightlog.app.export import export_frames

    names = parse_message_list(args.messages)
    check_output_folder(args.output)
    log = flightlog.read(args.log, messages=names)
    paths = export_frames(log, args.output, args.format, names)
    rows = sum(len(log.messages[n]) for n in (names or log.messages))
    print(f"wrote {len(paths)} {args.format} files ({rows:,} rows) to {args.output}", file=sys.stderr)
    for issue in log.issues:
        print(f"flightlog: warning: {args.log}: {issue.kind} at {issue.offset}: {issue.message}", file=sys.stderr)
    return 0
