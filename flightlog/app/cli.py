"""The ``flightlog`` command: ``main(argv) -> int``.

Each subcommand lives in ``flightlog/commands/<name>.py`` with two functions,
``add_parser(subparsers)`` and ``run(args) -> int``, and calls library functions only.
Errors become one line on stderr naming the file and the problem; ``--debug`` shows the
traceback. Exit codes: 0 ok, 1 unreadable input or failed analysis, 2 usage error,
3 a batch where some logs failed.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
import traceback

from flightlog import __version__
from flightlog.errors import FlightLogError, UsageError

#: subcommand name -> module under flightlog.app.commands (imported only when present)
COMMANDS = ("info", "export", "metrics", "simulate", "replay", "report", "batch", "compare", "tune", "robustness")

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """argparse that raises instead of exiting, so main() owns every exit code."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise UsageError(f"{self.prog}: {message}")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every subcommand, or (``command``, one of :data:`COMMANDS`) only
    that one, which is all a command line that runs it needs (argparse formats every argument
    it adds: building the other subcommands' parsers is a measurable share of a short command)."""
    parser = _Parser(prog="flightlog", description="ArduPilot flight logs into controller-tracking evidence.")
    parser.add_argument("--version", action="version", version=f"flightlog {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks and debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in (command,) if command in COMMANDS else COMMANDS:
        try:
            module = importlib.import_module(f"flightlog.app.commands.{name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"flightlog.app.commands.{name}":
                raise
            continue
        module.add_parser(sub)
    return parser


def _command(argv: list[str]) -> str | None:
    """The subcommand a command line runs: its first word, when no top-level option (``-h``,
    ``--version``, anything unknown) comes before it; else None (every subcommand is built)."""
    if argv and not argv[0].startswith("-") and argv[0] in COMMANDS:
        return argv[0]
    return None


#: environment the command sets for itself unless the user set it: numpy's OpenBLAS starts one
#: thread per core and sizes buffers for each when numpy is imported (~60 ms of a 0.3 s
#: ``flightlog info`` on 2 cores); the command does no large linear algebra, and batch workers
#: running side by side should not each spawn a BLAS pool
SINGLE_THREAD_BLAS = {"OPENBLAS_NUM_THREADS": "1"}


def _command_environment() -> None:
    """Apply :data:`SINGLE_THREAD_BLAS` before numpy is imported (a no-op once it is, or for a
    variable the user set)."""
    if "numpy" in sys.modules:
        return
    for name, value in SINGLE_THREAD_BLAS.items():
        os.environ.setdefault(name, value)


def main(argv: list[str] | None = None) -> int:
    _command_environment()
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]  # accepted anywhere on the line
    logging.basicConfig(level=logging.DEBUG if debug else logging.WARNING, format="flightlog: %(message)s")
    try:
        parser = build_parser(_command(argv))
        args = parser.parse_args(argv)
        if not getattr(args, "command", None):
            parser.print_help(sys.stderr)
            return EXIT_USAGE
        return int(args.run(args))
    except SystemExit as exc:  # --help / --version
        return int(exc.code or 0) if isinstance(exc.code, int) else 0
    except UsageError as exc:
        if debug:
            traceback.print_exc()
        print(f"flightlog: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except FlightLogError as exc:
        if debug:
            traceback.print_exc()
        print(f"flightlog: error: {exc}", file=sys.stderr)
        return EXIT_FAILURE
    except BrokenPipeError:
        return EXIT_OK
    except OSError as exc:  # an output (or input) path the system refuses: name it, no traceback
        if debug:
            traceback.print_exc()
        where = exc.filename if exc.filename is not None else "flightlog"
        print(f"flightlog: error: {where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILURE
    except KeyboardInterrupt:
        print("flightlog: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # the one place that turns an unexpected failure into one line
        if debug:
            traceback.print_exc()
        else:
            print(f"flightlog: internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)",
                  file=sys.stderr)
        return EXIT_FAILURE


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
