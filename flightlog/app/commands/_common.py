"""Helpers shared by the subcommands."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from flightlog.errors import FlightLogError, UsageError


def parse_message_list(text: str | None) -> list[str] | None:
    """``"ATT,RATE"`` -> ``["ATT", "RATE"]``; None or empty -> None (all messages)."""
    if not text:
        return None
    names = [t.strip() for t in text.split(",") if t.strip()]
    if not names:
        raise UsageError(f"--messages: no message names in {text!r}")
    return names


def write_text(text: str, output: str | Path | None, command: str | None = None) -> None:
    """Write ``text`` to ``output`` (a path) or to stdout when ``output`` is None or ``-``;
    with ``command``, a file written is named on stderr (``flightlog metrics: wrote m.json``)."""
    if output is None or str(output) == "-":
        sys.stdout.write(text)
        if not text.endswith("\n"):
            sys.stdout.write("\n")
        return
    path = Path(output)
    if path.parent and not path.parent.exists():
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    if command is not None:
        say_written(command, path)


def _existing_ancestor(path: Path) -> Path:
    """The nearest folder above ``path`` that exists (``path`` itself excluded)."""
    parent = path.absolute().parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    return parent


def _probe_folder(folder: Path, flag: str, target: Path) -> None:
    """Raise unless a new file can be created in ``folder`` (tried with a temporary file)."""
    import tempfile  # here, not at import: every command's start-up would pay for it (and shutil's)

    if not folder.is_dir():
        raise FlightLogError(f"{flag} {target}: {folder} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=".flightlog-probe-")
    except OSError as exc:
        raise FlightLogError(f"{flag} {target}: cannot create files in {folder} ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_output_file(output: str | Path | None, flag: str = "-o") -> Path | None:
    """Refuse, before any work, an output file that cannot be written; None or ``-`` is stdout.

    An existing file must be writable (it is opened for appending, nothing is changed); a new
    one must be creatable in its folder (or the nearest existing folder above it, where the
    missing folders will be made). Devices and pipes (``/dev/null``) are accepted as they are.

    Raises
    ------
    flightlog.errors.FlightLogError
        Naming the flag, the output path and the problem (the CLI exits with 1).
    """
    if output is None or str(output) == "-":
        return None
    path = Path(output)
    if path.is_dir():
        raise FlightLogError(f"{flag} {path}: is a folder; give a file name")
    if path.exists():
        if path.is_file():
            try:
                with open(path, "ab"):
                    pass
            except OSError as exc:
                raise FlightLogError(f"{flag} {path}: cannot be written ({exc.strerror or exc})") from None
        return path
    _probe_folder(path.parent if path.parent.exists() else _existing_ancestor(path), flag, path)
    return path


def check_output_folder(output: str | Path, flag: str = "-o") -> Path:
    """Refuse, before any work, an output folder that cannot be made or written into."""
    path = Path(output)
    if path.exists() and not path.is_dir():
        raise FlightLogError(f"{flag} {path}: exists and is not a folder")
    _probe_folder(path if path.exists() else _existing_ancestor(path), flag, path)
    return path


def say_written(command: str, *paths: str | Path) -> None:
    """One line on stderr naming what a command wrote."""
    print(f"flightlog {command}: wrote {' and '.join(str(p) for p in paths)}", file=sys.stderr)
