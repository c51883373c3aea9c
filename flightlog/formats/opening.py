"""How a reader gets a file's bytes: :func:`read_parsed` opens it (regular files only), hands the
bytes to the reader's parse function and adds the issues about the file itself (a blank tail
left unread, a file that grew while it was read). See :mod:`flightlog.fileio`."""

from __future__ import annotations

import logging
import os
from typing import Callable

from flightlog.fileio import LogFile
from flightlog.formats.df_walk import BytesVanished
from flightlog.log import ISSUE_BLANK_TAIL, ISSUE_NOTE, ParsedLog, ParseIssue

_log = logging.getLogger(__name__)


def read_parsed(path: str | os.PathLike, parse: Callable[..., ParsedLog], *, mapped: bool) -> ParsedLog:
    """``parse(buffer, name)`` of the file at ``path`` plus the file-level issues.

    Parameters
    ----------
    path : path-like
        The file.
    parse : callable
        ``parse(buffer, name) -> ParsedLog``; ``buffer`` is the file up to its blank tail.
    mapped : bool
        Give ``parse`` a (memory-mapped when safe) uint8 buffer instead of ``bytes``.

    Raises
    ------
    flightlog.errors.UnreadableLogError
        Not a regular file, unreadable, empty, or shrunk while it was read.
    """
    with LogFile(path) as f:
        buffer = f.buffer() if mapped else f.read_bytes()
        try:
            parsed = parse(buffer, str(f.path))
        except BytesVanished as exc:  # the mapped file was cut under the reader's kernels
            raise f.changed_now() from exc
        finally:
            if not f.release(buffer):
                # a view of the map is still referenced (e.g. by a traceback being raised);
                # the map is released when that view is collected
                _log.debug("mmap of %s left to the garbage collector", f.path)
        grew = f.check_unchanged()
        tail = f.blank_tail_note()
    extra = []
    if tail is not None:
        extra.append(ParseIssue(ISSUE_BLANK_TAIL, *tail))
    if grew is not None:
        extra.append(ParseIssue(ISSUE_NOTE, None, 0, grew))
    if not extra:
        return parsed
    return ParsedLog(messages=parsed.messages, formats=parsed.formats, issues=[*parsed.issues, *extra],
                     format=parsed.format)
