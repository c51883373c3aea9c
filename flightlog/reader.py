"""The front door: :func:`read` picks a reader by content and assembles a FlightLog."""

from __future__ import annotations

import contextlib
import dataclasses
import gc
import math
import numbers
import os
from pathlib import Path
from typing import Iterable

from flightlog.assemble import assemble
from flightlog.errors import UnreadableLogError, UsageError
from flightlog.formats import detect_format
from flightlog.log import ISSUE_NOTE, FlightLog, ParseIssue, SourceInfo


def _parse(path: Path, fmt: str, wanted: set[str] | None):
    # the readers are imported on first use, not to dodge a cycle: they load numba and its
    # compiled kernels, which ``import flightlog`` need not pay for
    if fmt == "dataflash":
        from flightlog.formats.dataflash import read_dataflash

        return read_dataflash(path, messages=wanted)
    if fmt == "text":
        from flightlog.formats.textlog import read_textlog

        return read_textlog(path, messages=wanted)
    from flightlog.formats.tlog import read_tlog

    return read_tlog(path, messages=wanted)


def read(
    path: str | os.PathLike,
    *,
    messages: str | Iterable[str] | None = None,
    time_range: tuple[float | None, float | None] | None = None,
) -> FlightLog:
    """Read an ArduPilot log (DataFlash ``.bin``, text ``.log`` or MAVLink ``.tlog``).

    Parameters
    ----------
    path : path-like
        The log file (a regular file). Its format is chosen from its first bytes, not its name.
    messages : str or iterable of str, optional
        Only these message types end up in ``log.messages`` (a single string is one name).
        Metadata such as PARM, MODE, EV, ARM, MSG and VER is always read for the model. Names
        the log does not hold are listed in a ``note`` issue. Default: every message.
    time_range : (start_s, end_s), optional
        Keep only rows with ``start_s <= time_s < end_s`` (seconds since boot). Either end may
        be ``None`` for an open end; rows without a time (``time_s`` NaN) are dropped. A window
        that holds no row is a ``note`` issue.

    Returns
    -------
    FlightLog

    Raises
    ------
    flightlog.errors.UnreadableLogError
        Missing, not a regular file (a directory, FIFO, device or socket), empty, changed while
        it was read; :class:`~flightlog.errors.UnknownFormatError` when it is no log and
        :class:`~flightlog.errors.CorruptLogError` when not one record can be read. Damage that
        can be recovered never raises: it is listed in ``log.issues``.
    flightlog.errors.UsageError
        ``messages`` or ``time_range`` malformed.
    """
    wanted = message_names(messages)
    window = time_window(time_range)
    p = Path(path)
    fmt = detect_format(p)
    with _collector_paused():
        parsed = _parse(p, fmt, wanted)
        try:
            size = p.stat().st_size
        except OSError as exc:
            raise UnreadableLogError(p, f"vanished while it was read ({exc.strerror or exc})") from exc
        source = SourceInfo(path=str(p), format=fmt, size_bytes=size)
        log = assemble(parsed, source, messages=wanted, time_range=window)
    notes = _request_notes(log, set(parsed.messages), wanted, window)
    return dataclasses.replace(log, issues=log.issues + tuple(notes)) if notes else log


def message_names(messages: str | Iterable[str] | None) -> set[str] | None:
    """``read``'s ``messages`` as a set of names (a string is one name), or None for all.

    Raises
    ------
    flightlog.errors.UsageError
        Something that is not a name or an iterable of names.
    """
    if messages is None:
        return None
    if isinstance(messages, str):
        return {messages}
    if isinstance(messages, (bytes, bytearray)):
        raise UsageError(f"messages: give message names as str, not {type(messages).__name__}")
    try:
        names = list(messages)
    except TypeError:
        raise UsageError(f"messages: expected a message name or an iterable of names, "
                         f"got {type(messages).__name__}") from None
    bad = [n for n in names if not isinstance(n, str)]
    if bad:
        raise UsageError(f"messages: every name must be a str, got {bad[0]!r}")
    return set(names)


def time_window(time_range) -> tuple[float, float] | None:
    """``read``'s ``time_range`` as ``(start_s, end_s)`` with open ends as infinities, or None.

    Raises
    ------
    flightlog.errors.UsageError
        Not a pair, an end that is not a finite number (or None), both ends None, or a start that
        is not before the end.
    """
    if time_range is None:
        return None
    if isinstance(time_range, (str, bytes)) or not isinstance(time_range, (tuple, list)) or len(time_range) != 2:
        raise UsageError(f"time_range: expected a (start_s, end_s) pair, got {time_range!r}")
    ends = []
    for which, value in zip(("start", "end"), time_range):
        if value is None:
            ends.append(None)
            continue
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            raise UsageError(f"time_range: the {which} must be a finite number of seconds or None, got {value!r}")
        ends.append(float(value))
    start, end = ends
    if start is None and end is None:
        raise UsageError("time_range: (None, None) selects nothing; give a start, an end or both, "
                         "or leave time_range out")
    if start is not None and end is not None and not start < end:
        raise UsageError(f"time_range: the start {start:g} s is not before the end {end:g} s")
    return (-math.inf if start is None else start, math.inf if end is None else end)


def _request_notes(log: FlightLog, present: set[str], wanted: set[str] | None,
                   window: tuple[float, float] | None) -> list[ParseIssue]:
    """Notes for what a read asked for and did not get."""
    notes = []
    if wanted is not None:
        missing = sorted(wanted - present)
        if missing:
            notes.append(ParseIssue(ISSUE_NOTE, None, 0, f"asked for message(s) this log does not hold: "
                                                         f"{', '.join(missing)}"))
    if window is not None and log.messages and not any(len(t) for t in log.tables.values()):
        notes.append(ParseIssue(ISSUE_NOTE, None, 0, f"no record lies in the time range "
                                                     f"[{window[0]:g}, {window[1]:g}) s"))
    return notes


@contextlib.contextmanager
def _collector_paused():
    """Pause Python's cyclic garbage collector while a log is read.

    A read allocates many acyclic objects (frames, arrays, parameter changes); they trip the
    collector's thresholds, and a full collection of everything the process holds (30-60 ms,
    measured) then lands inside the read. Nothing a read creates needs the cycle collector, so it
    is paused and restored as it was (reference counting frees memory as usual).
    """
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()
