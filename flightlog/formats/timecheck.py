"""Time stamps that run backwards or are out of line, found in file order (DataFlash and text).

Records of one log carry their own time (``TimeUS``, ``TimeMS``, GPS ``T``) in file order; across
message types it may step back a little (RATE holds the gyro's sample time, ANG the loop's
start), never by more than a fraction of a second on the real logs. So, in file order over every
record with its own time:

* a short run of stamps out of line with the records on both sides of it (a damaged stamp:
  jumping ahead by more than the tolerance and back, or down and back up) is an *outlier*: its
  ``time_s`` is not believed (NaN; the raw column keeps the value) and records after it inherit
  the time before it;
* a stamp below zero or beyond :data:`MAX_BOOT_S` is an outlier too (no autopilot runs for years);
* a drop by more than :data:`BACKWARDS_TOLERANCE_S` that the log then carries on from is a
  *restart*: another boot (logs joined end to end, a reboot without a new file) or spliced data.

Both become ``time`` issues; nothing here reorders or changes a row. The eval layer's own
checks (gaps, resampling) work on the ``time_s`` this leaves.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.log import ISSUE_TIME, ParseIssue

#: steps back smaller than this are normal between message types (seconds)
BACKWARDS_TOLERANCE_S = 1.0
#: an out-of-line run is at most this many records long (longer: a restart, not damage)
MAX_OUTLIER_RUN = 16
#: no autopilot runs this long without a reboot (about 3 years): later stamps are damage
MAX_BOOT_S = 1.0e8
#: at most this many single time issues of each kind per log; the rest are summarised
MAX_TIME_ISSUES = 10


@dataclass(frozen=True)
class TimeCheck:
    """What :func:`check_times` found, as positions into the sequence it was given.

    Attributes
    ----------
    outliers : bool array
        Per record, its stamp is not believable.
    restarts : int array
        Positions where the time restarts lower (the record after the drop).
    """

    outliers: np.ndarray
    restarts: np.ndarray


def check_times(time_s: np.ndarray, tolerance_s: float = BACKWARDS_TOLERANCE_S,
                max_run: int = MAX_OUTLIER_RUN) -> TimeCheck:
    """Outliers and restarts in ``time_s``, the own times of records in file order.

    Vectorised over the stamps; only the (few) steps back are looked at one by one, so a clean
    log costs a few array passes. Plain numpy: the text and tlog readers, whose kernels are C,
    do not pay for numba here.

    Parameters
    ----------
    time_s : float array
        Seconds since boot per record, file order (NaN: no time, ignored).
    tolerance_s : float
        Steps back up to this size are normal.
    max_run : int
        Longest run of records that counts as out of line.

    Returns
    -------
    TimeCheck
    """
    t = np.asarray(time_s, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        out_of_range = (t < 0) | (t > MAX_BOOT_S)
    outliers = out_of_range.copy()
    if out_of_range.any() or not np.isfinite(t).all():
        valid = np.flatnonzero(np.isfinite(t) & ~out_of_range)
        v = t[valid]
    else:
        valid, v = None, t
    drops = np.flatnonzero(np.diff(v) < -tolerance_s) + 1
    restarts: list[int] = []
    if drops.size:
        bad = np.zeros(v.size, dtype=bool)
        for i in drops.tolist():
            if bad[i]:
                continue  # inside a run already marked
            run = _out_of_line(v, bad, i, tolerance_s, max_run)
            if run is None:
                restarts.append(i)
            else:
                bad[run[0]:run[1]] = True
        where = np.flatnonzero(bad) if valid is None else valid[bad]
        outliers[where] = True
        if valid is not None:
            restarts = valid[np.asarray(restarts, dtype=np.int64)].tolist()
    return TimeCheck(outliers=outliers, restarts=np.asarray(restarts, dtype=np.int64))


def _out_of_line(v: np.ndarray, bad: np.ndarray, i: int, tolerance_s: float, max_run: int) -> tuple[int, int] | None:
    """The run ``[start, stop)`` of positions out of line around the drop at ``i`` (``v[i]`` below
    ``v[i - 1]``), or None when the log carries on from the lower time (a restart)."""
    level, before = v[i], v[i - 1]
    # a spike: the run just before i jumped up from v[k] and comes back down at i
    k = i - 1
    while k >= max(0, i - 1 - max_run) and (bad[k] or v[k] > level + tolerance_s):
        k -= 1
    if k >= 0 and i - 1 - k <= max_run and v[k] <= level + tolerance_s and v[k + 1] > v[k] + tolerance_s:
        return k + 1, i
    # a dip: the run from i fell from v[i - 1] and jumps back up at m
    m = i
    while m < min(v.size, i + max_run) and v[m] < before - tolerance_s:
        m += 1
    if m < v.size and m - i <= max_run and v[m] >= before - tolerance_s and v[m] > v[m - 1] + tolerance_s:
        return i, m
    return None


def time_issues(time_s: np.ndarray, check: TimeCheck, offsets: np.ndarray, what: str = "record") -> list[ParseIssue]:
    """``time`` issues for what :func:`check_times` found.

    Parameters
    ----------
    time_s : float array
        The sequence given to :func:`check_times`.
    check : TimeCheck
    offsets : int array
        Byte offset of each record of the sequence.
    what : str
        What a sequence element is ("record", "line").
    """
    issues: list[ParseIssue] = []

    def previous(pos: int) -> float:
        """The last believable time before ``pos`` (NaN before the first)."""
        k = pos - 1
        while k >= 0 and (check.outliers[k] or not np.isfinite(time_s[k])):
            k -= 1
        return float(time_s[k]) if k >= 0 else float("nan")

    for pos in check.restarts[:MAX_TIME_ISSUES].tolist():
        issues.append(ParseIssue(ISSUE_TIME, int(offsets[pos]), 0,
                                 f"time goes back from {previous(pos):.3f} s to {time_s[pos]:.3f} s at the {what} at "
                                 f"offset {int(offsets[pos])}: the log holds more than one boot, or logs joined end "
                                 f"to end; time_s restarts there"))
    if check.restarts.size > MAX_TIME_ISSUES:
        issues.append(ParseIssue(ISSUE_TIME, int(offsets[check.restarts[MAX_TIME_ISSUES]]), 0,
                                 f"time goes back at {check.restarts.size - MAX_TIME_ISSUES} more place(s)"))
    runs = _runs(check.outliers & np.isfinite(time_s))
    for start, stop in runs[:MAX_TIME_ISSUES]:
        values = time_s[start:stop]
        before = previous(start)
        worst = values[np.argmax(np.abs(values - before))] if np.isfinite(before) else values[0]
        issues.append(ParseIssue(ISSUE_TIME, int(offsets[start]), 0,
                                 f"{stop - start} {what}(s) from offset {int(offsets[start])} carry time stamps out of "
                                 f"line with the records around them ({worst:.6g} s after {before:.3f} s); "
                                 f"their time_s is NaN"))
    if len(runs) > MAX_TIME_ISSUES:
        rest = runs[MAX_TIME_ISSUES:]
        issues.append(ParseIssue(ISSUE_TIME, int(offsets[rest[0][0]]), 0,
                                 f"{sum(b - a for a, b in rest)} more {what}(s) in {len(rest)} run(s) carry time "
                                 f"stamps out of line; their time_s is NaN"))
    return issues


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, stop)`` of each run of True in ``mask``."""
    if not mask.any():
        return []
    edges = np.flatnonzero(np.diff(np.r_[0, mask.astype(np.int8), 0]))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist()))
