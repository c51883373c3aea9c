"""ParseIssues for what the DataFlash walk skipped or could not finish."""

from __future__ import annotations

import numpy as np

from flightlog.formats.df_walk import byte_range
from flightlog.formats.dfformat import HEAD1, HEAD2
from flightlog.log import (
    ISSUE_CORRUPT,
    ISSUE_NOTE,
    ISSUE_TRUNCATED,
    ISSUE_UNKNOWN_TYPE,
    ISSUE_ZERO_BLOCK,
    ParseIssue,
)

#: pymavlink stays quiet about bad bytes this close to the end (block logs pad their last page);
#: we still report such trailing bytes, as notes (bytes followed by records are real damage)
TAIL_BYTES = 528


def span_issue(buf: np.ndarray, start: int, end: int, known_at_start: bool | None) -> ParseIssue:
    """One issue for the skipped bytes ``buf[start:end]``.

    ``known_at_start`` tells whether a header at ``start`` had a type with a usable FMT at
    that point of the walk (None when ``start`` is no header).
    """
    n = len(buf)
    length = end - start
    span = np.frombuffer(byte_range(buf, start, end), dtype=np.uint8)  # guarded: buf may be a map
    header = length >= 3 and span[0] == HEAD1 and span[1] == HEAD2
    if end == n and length < 3 and span[0] == HEAD1:
        return ParseIssue(ISSUE_TRUNCATED, start, length,
                          f"the log ends inside a record header: {length} byte(s) at offset {start}")
    if not np.any(span):
        kind, what = ISSUE_ZERO_BLOCK, f"{length} zero bytes"
    elif header and known_at_start is False:
        kind, what = ISSUE_UNKNOWN_TYPE, (
            f"{length} bytes starting with a record of type {int(span[2])}, which has no usable FMT")
    else:
        kind, what = ISSUE_CORRUPT, f"{length} bytes that are no valid record"
    if end == n and start >= n - TAIL_BYTES:
        return ParseIssue(ISSUE_NOTE, start, length,
                          f"skipped {what} at offset {start} after the last record, to the end of the "
                          f"log (padding or an unfinished page)")
    return ParseIssue(kind, start, length, f"skipped {what} at offset {start}")


def truncated_issue(offset: int, type_id: int, name: str, record_length: int, available: int) -> ParseIssue:
    """The last record starts at ``offset`` but only ``available`` of its bytes are there."""
    missing = record_length - available
    return ParseIssue(
        ISSUE_TRUNCATED, offset, available,
        f"the last record ({name}, type {type_id}) at offset {offset} is cut short: "
        f"{missing} of its {record_length} bytes are missing",
    )
