"""Start-up cost as a test of *what is imported*, never of seconds (those are in bench/startup.py).

``flightlog --help``, a usage error and ``import flightlog`` must not load numpy, pandas, numba,
scipy, matplotlib or pymavlink: each subcommand imports what it needs when it runs.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "pandas", "numba", "scipy", "matplotlib", "pymavlink", "jinja2", "pyarrow", "llvmlite")

PROBE = """
import json, sys
{body}
print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))
"""


def _loaded_after(body: str) -> list[str]:
    code = PROBE.format(body=body, heavy=HEAVY)
    out = subprocess.run([sys.executable, "-c", code], cwd=str(REPO), capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_import_flightlog_is_light():
    assert _loaded_after("import flightlog") == []


def test_lazy_names_resolve_to_their_modules():
    # the public names load their modules on first access; `from flightlog import read` works
    body = ("from flightlog import read, FlightLog, ParseIssue\n"
            "import flightlog.reader, flightlog.log\n"
            "assert read is flightlog.reader.read and FlightLog is flightlog.log.FlightLog\n"
            "assert ParseIssue is flightlog.log.ParseIssue")
    assert "numpy" in _loaded_after(body)


@pytest.mark.parametrize("argv", [["--help"], ["info", "--help"], ["compare", "--help"], ["replay", "--help"],
                                  ["simulate", "--help"], ["batch", "--help"], ["export", "--help"],
                                  ["metrics", "--bogus"], []])
def test_parsing_the_command_line_loads_nothing_heavy(argv):
    body = ("import contextlib, io\nfrom flightlog.app.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
            f"    main({argv!r})")
    assert _loaded_after(body) == []


def test_unknown_attribute_is_an_attribute_error():
    import flightlog

    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        flightlog.nope  # noqa: B018
    assert {"read", "FlightLog", "ParseIssue", "UsageError"} <= set(dir(flightlog))


def test_a_subcommand_builds_only_its_own_parser():
    # `flightlog info ...` needs the info parser alone; `flightlog --help` lists every command
    probe = ("import contextlib, io, json, sys\nfrom flightlog.app.cli import main\n"
             "with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):\n"
             "    main({argv!r})\n"
             "print(json.dumps(sorted(m.rsplit('.', 1)[1] for m in sys.modules "
             "if m.startswith('flightlog.app.commands.') and m != 'flightlog.app.commands._common')))")

    def loaded(argv):
        out = subprocess.run([sys.executable, "-c", probe.format(argv=argv)], cwd=str(REPO), capture_output=True,
                             text=True, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    assert loaded(["info", "--help"]) == ["info"]
    assert loaded(["report", "--help"]) == ["report"]
    everything = loaded(["--help"])
    assert {"info", "metrics", "report", "replay", "batch"} <= set(everything)
    assert loaded(["nope"]) == everything  # an unknown command: the full parser says what exists


def test_the_top_level_help_still_lists_every_command(capsys):
    from flightlog.app.cli import COMMANDS, main

    assert main(["--help"]) == 0
    shown = capsys.readouterr().out
    assert all(name in shown for name in COMMANDS)


def test_command_runs_blas_single_threaded_unless_the_user_says_otherwise():
    """The command sets OPENBLAS_NUM_THREADS=1 before numpy loads (start-up: OpenBLAS's thread pool
    is a large share of a short command); a value the user set is kept."""
    import os
    import subprocess
    import sys

    code = ("import flightlog.app.cli as c; c._command_environment(); import os, numpy; "
            "print(os.environ.get('OPENBLAS_NUM_THREADS'))")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)
    assert out.stdout.strip() == "1", out.stderr
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**env, "OPENBLAS_NUM_THREADS": "3"}, timeout=120)
    assert out.stdout.strip() == "3", out.stderr
