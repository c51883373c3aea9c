"""Reader of binary DataFlash logs (``.bin``): exact as pymavlink 2.4.50, without a Python object
per message.

Pipeline (compiled kernels in :mod:`df_walk`): walk every record sequentially (offsets and type
ids only; pymavlink's FMT pre-scan is added only when the walk had to skip bytes, the one case
where it can matter), group the records per message definition with a counting sort, then copy
every field of every record into one buffer of contiguous column runs (file processed in
cache-sized chunks) and view those runs as numpy columns (:mod:`df_decode`); strings are decoded
once per distinct value. Definitions and units come from :mod:`df_meta`.
Damage never raises: skipped spans, unusable FMTs and a truncated tail become
:class:`~flightlog.log.ParseIssue` entries (:mod:`df_issues`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.errors import CorruptLogError, UnreadableLogError
from flightlog.formats import ALWAYS_READ, df_meta
from flightlog.formats.df_decode import Columns, RecordPlan, columns_from_rows, plan_record
from flightlog.formats.df_issues import span_issue, truncated_issue
from flightlog.formats.df_meta import FMT_DEFINITION, Definition
from flightlog.formats.df_walk import (
    Walk,
    byte_range,
    copy_records,
    inherit_time,
    order_by_type,
    prescan_fmt_offsets,
    timed_records,
    timed_times,
    walk_records,
)
from flightlog.formats.dfformat import FMT_LENGTH, FMT_TYPE, TimeColumn, time_column
from flightlog.formats.opening import read_parsed
from flightlog.formats.timecheck import check_times, time_issues
from flightlog.table import Messages, Table
from flightlog.log import (
    ISSUE_BAD_FORMAT,
    ISSUE_CORRUPT,
    ISSUE_NOTE,
    ISSUE_SUSPECT,
    ISSUE_TIME,
    ISSUE_ZERO_BLOCK,
    MessageFormat,
    ParsedLog,
    ParseIssue,
)


@dataclass(frozen=True)
class _Segment:
    """Records of one type id from ``start`` (an FMT offset; -1 = file start) use ``definition``."""

    start: int
    definition: Definition | None


def parse_dataflash(buffer, *, messages: set[str] | None = None, name: str = "<buffer>") -> ParsedLog:
    """Parse a DataFlash log held in memory.

    Parameters
    ----------
    buffer : bytes, bytearray, memoryview, mmap or numpy uint8 array
        The whole log.
    messages : set of str, optional
        Decode only these message names plus ``flightlog.formats.ALWAYS_READ["dataflash"]``;
        default all.
    name : str
        How to name the input in an error message (a path for :func:`read_dataflash`).

    Returns
    -------
    ParsedLog
        One DataFrame per message name (rows in file order, the FMT column labels plus a float64
        ``time_s`` in seconds since boot), the formats and the issues found.

    Raises
    ------
    flightlog.errors.UnreadableLogError
        When not a single record can be read.
    """
    buf = _as_uint8(buffer)
    if buf.size == 0:
        raise UnreadableLogError(name, "is empty (0 bytes)")
    issues: list[ParseIssue] = []
    walk, segments = _walk_log(buf)
    rec_off, rec_type = walk.rec_off, walk.rec_type
    if len(rec_off) == 0:
        raise CorruptLogError(name, "contains no readable DataFlash record", offset=0)
    _add_walk_segments(buf, rec_off, rec_type, segments, issues)
    spans = _span_issues(buf, walk.skip_start, walk.skip_end, segments)
    issues.extend(spans)
    issues.extend(_suspect_issues(buf, rec_off, rec_type, segments, spans))
    if walk.truncated:
        type_id = byte_range(buf, walk.end_offset + 2, walk.end_offset + 3)[0]
        d = _definition_at(segments, type_id, walk.end_offset)
        issues.append(truncated_issue(walk.end_offset, type_id, d.name, d.length, len(buf) - walk.end_offset))
    groups, type_counts = _group_records(rec_off, rec_type, segments)
    wanted = None if messages is None else set(messages) | ALWAYS_READ["dataflash"]
    messages, formats = _decode(buf, rec_off, rec_type, type_counts, groups, wanted, issues)
    return ParsedLog(messages=messages, formats=df_meta.with_units(formats, messages.tables), issues=issues,
                     format="dataflash")


def read_dataflash(path, *, messages: set[str] | None = None) -> ParsedLog:
    """Read a DataFlash ``.bin`` file (memory-mapped when that is safe, see
    :mod:`flightlog.fileio`) with :func:`parse_dataflash`."""
    return read_parsed(path, lambda buf, name: parse_dataflash(buf, messages=messages, name=name), mapped=True)


def record_index(buffer) -> tuple[np.ndarray, np.ndarray]:
    """Offsets (int64) and type ids (uint8) of the records :func:`parse_dataflash` reads, in order.

    For tools and tests that need to map rows back to bytes.
    """
    buf = _as_uint8(buffer)
    walk, _ = _walk_log(buf)
    return walk.rec_off, walk.rec_type


def _walk_log(buf: np.ndarray) -> tuple[Walk, dict[int, list[_Segment]]]:
    """The sequential walk, with pymavlink's pre-scanned formats when they can matter."""
    # Fast path: walk knowing only FMT. If nothing is skipped, every record's type was defined
    # by an FMT met earlier on the walk, and pymavlink's pre-scanned formats (which matter only
    # for records met *before* their type's FMT) cannot change the result.
    segments: dict[int, list[_Segment]] = {}
    walk = walk_records(buf, np.zeros(256, dtype=np.int64), True)
    if len(walk.skip_start):
        segments = _initial_segments(buf)
        initial_lengths = np.zeros(256, dtype=np.int64)
        for type_id, segs in segments.items():
            d = segs[0].definition
            if d is not None and d.usable:
                initial_lengths[type_id] = d.length
        walk = walk_records(buf, initial_lengths, True)
    return walk, segments


# --------------------------------------------------------------------------- steps
def _as_uint8(buffer) -> np.ndarray:
    if isinstance(buffer, np.ndarray):
        if buffer.dtype != np.uint8 or buffer.ndim != 1:
            raise TypeError(f"expected a 1-D uint8 array, got {buffer.dtype} with shape {buffer.shape}")
        return buffer
    return np.frombuffer(buffer, dtype=np.uint8)


def _initial_segments(buf: np.ndarray) -> dict[int, list[_Segment]]:
    """Per type id the definition pymavlink starts its walk with (the last pre-scanned FMT)."""
    offsets = prescan_fmt_offsets(buf)
    cut = np.flatnonzero(offsets + FMT_LENGTH > len(buf))
    if len(cut):  # pymavlink stops reading FMTs at the first cut-short one
        offsets = offsets[: cut[0]]
    segments: dict[int, list[_Segment]] = {}
    for d in df_meta.parse_fmt_records(buf, offsets):
        if d.type_id != FMT_TYPE:
            segments[d.type_id] = [_Segment(-1, d)]
    return segments


def _add_walk_segments(buf, rec_off, rec_type, segments, issues) -> None:
    """FMT records met by the walk redefine their type from that offset on."""
    fmt_offsets = rec_off[rec_type == FMT_TYPE]
    reported: set[tuple] = set()
    definitions, codes = df_meta.distinct_fmt_records(buf, fmt_offsets)
    last_code: dict[int, int] = {}
    for off, code in zip(fmt_offsets.tolist(), codes.tolist()):
        d = definitions[code]
        if last_code.get(d.type_id) == code:
            continue  # the very bytes of its type's previous FMT: nothing new
        last_code[d.type_id] = code
        if d.problem and (d.type_id, d.name, d.format, d.length) not in reported:
            reported.add((d.type_id, d.name, d.format, d.length))
            issues.append(ParseIssue(ISSUE_BAD_FORMAT, off, FMT_LENGTH,
                                     f"FMT for type {d.type_id} ({d.name!r}) at offset {off}: {d.problem}; "
                                     f"its records are skipped as unknown"))
        if d.type_id == FMT_TYPE:
            if d.columns != FMT_DEFINITION.columns and ("FMT-labels",) not in reported:
                reported.add(("FMT-labels",))
                issues.append(ParseIssue(ISSUE_NOTE, off, 0,  # about a record, not skipped bytes
                                         f"the log's FMT for FMT labels its fields {','.join(d.columns)!r}; "
                                         f"FMT records are read with the standard labels "
                                         f"{','.join(FMT_DEFINITION.columns)!r}"))
            continue
        segs = segments.setdefault(d.type_id, [_Segment(-1, None)])
        if segs[-1].definition != d:
            segs.append(_Segment(off, d))


def _definition_at(segments, type_id: int, offset: int) -> Definition | None:
    if type_id == FMT_TYPE:
        return FMT_DEFINITION
    current = None
    for seg in segments.get(type_id, ()):
        if seg.start < offset:
            current = seg.definition
    return current


def _span_issues(buf, skip_start, skip_end, segments) -> list[ParseIssue]:
    out = []
    for s, e in zip(skip_start.tolist(), skip_end.tolist()):
        known = None
        if e - s >= 3:
            d = _definition_at(segments, byte_range(buf, s + 2, s + 3)[0], s)
            known = d is not None and d.usable
        out.append(span_issue(buf, s, e, known))
    return out


def _suspect_issues(buf, rec_off, rec_type, segments, spans: list[ParseIssue]) -> list[ParseIssue]:
    """A ``suspect_record`` issue for each record that ends where damage (corrupt bytes or a zero
    block) begins: the damage may have begun inside it. It stays data (pymavlink reads it too);
    a stamp it carries out of line is caught by the time check."""
    damaged = [i for i in spans if i.kind in (ISSUE_CORRUPT, ISSUE_ZERO_BLOCK) and i.offset]
    out: list[ParseIssue] = []
    starts = np.array([i.offset for i in damaged], dtype=np.int64)
    before = np.searchsorted(rec_off, starts, side="left") - 1
    for issue, k in zip(damaged, before.tolist()):
        if k < 0:
            continue
        off = int(rec_off[k])
        type_id = int(rec_type[k])
        d = _definition_at(segments, type_id, off)
        if d is None or off + d.length != issue.offset:
            continue
        if len(out) == MAX_SUSPECT_ISSUES:
            out.append(ParseIssue(ISSUE_SUSPECT, off, 0, f"{len(damaged) - MAX_SUSPECT_ISSUES} more record(s) "
                                                         f"end where damage begins"))
            break
        record = byte_range(buf, off, off + d.length)
        zeros = d.length - len(record.rstrip(b"\x00"))
        tail = (f"; its last {zeros} byte(s) are zero like the damage" if issue.kind == ISSUE_ZERO_BLOCK and zeros
                else "")
        out.append(ParseIssue(ISSUE_SUSPECT, off, 0,
                              f"the {d.name} record at offset {off} ({d.length} bytes) ends where damaged bytes "
                              f"begin (offset {issue.offset}){tail}: the damage may begin inside it, so its values "
                              f"may be wrong"))
    return out


#: at most this many single suspect-record issues per log
MAX_SUSPECT_ISSUES = 200


def _group_records(rec_off, rec_type, segments) -> tuple[dict[str, list[tuple[Definition, np.ndarray]]], np.ndarray]:
    """Record indices (into the walk's arrays) per message name and definition, file order; and
    the number of records per type id."""
    order, counts = order_by_type(rec_type)
    bounds = np.concatenate(([0], np.cumsum(counts)))
    groups: dict[str, list[tuple[Definition, np.ndarray]]] = {}
    for type_id in np.flatnonzero(counts).tolist():
        idx = order[bounds[type_id]:bounds[type_id + 1]]
        if type_id == FMT_TYPE:
            groups.setdefault("FMT", []).append((FMT_DEFINITION, idx))
            continue
        segs = [s for s in segments[type_id] if s.definition is not None]
        if len(segs) == 1:
            parts = [(segs[0].definition, idx)]
        else:
            starts = np.array([s.start for s in segs], dtype=np.int64)
            which = np.searchsorted(starts, rec_off[idx], side="right") - 1
            by_def: dict[Definition, list[np.ndarray]] = {}
            for k in np.unique(which).tolist():
                by_def.setdefault(segs[k].definition, []).append(idx[which == k])
            parts = [(d, np.sort(np.concatenate(chunks))) for d, chunks in by_def.items()]
        for d, part in parts:
            groups.setdefault(d.name, []).append((d, part))
    return groups, counts


@dataclass(frozen=True)
class _Group:
    """One (message name, definition) group to decode: its records, plan and place in the buffer."""

    name: str
    definition: Definition
    idx: np.ndarray
    plan: RecordPlan
    timing: TimeColumn | None
    full: bool
    start: int


def _decode(buf, rec_off, rec_type, type_counts, groups, wanted, issues):
    """Messages (columns and lazy frames, one per message name) and formats of the grouped records."""
    plans, total = _plan_groups(groups, wanted)
    data, rec_group = _copy_rows(buf, rec_off, rec_type, type_counts, plans, total)
    decoded = _decode_groups(data, plans, rec_group, rec_off, issues)
    tables, builders = {}, {}
    for msg_name, parts in decoded.items():
        if len(parts) == 1:
            tables[msg_name], builders[msg_name] = parts[0][1].table(), parts[0][1].frame
        else:  # rare: the union frame is built now (pandas), its table from it
            frame = _frame_of(msg_name, parts, issues)
            tables[msg_name], builders[msg_name] = Table.from_frame(frame), (lambda f: lambda: f)(frame)
    return Messages(tables, builders), _formats(groups, rec_off)


def _plan_groups(groups, wanted) -> tuple[list[_Group], int]:
    """Every wanted (name, definition) group gets a row-major run of its records in one buffer;
    and that buffer's size."""
    plans: list[_Group] = []
    base = 0
    for msg_name, parts in groups.items():
        full = wanted is None or msg_name in wanted
        for d, idx in parts:
            timing = time_column(d.name, d.columns, d.format)
            plan = plan_record(d, None if full else {timing.label} if timing else set())
            if not plan.pairs and not full:
                continue
            plans.append(_Group(msg_name, d, idx, plan, timing, full, base))
            base += plan.size * len(idx)
            base += -base % ALIGN
    return plans, base


def _decode_groups(data, plans: list[_Group], rec_group, rec_off, issues) -> dict[str, list[tuple[np.ndarray, Columns]]]:
    """Columns of every full group (with ``time_s``; every planned record's time in one array)."""
    counts = np.array([len(p.idx) for p in plans], dtype=np.int64)
    time_base = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
    times = np.empty(int(counts.sum()), dtype=np.float64)
    has_time = np.zeros(len(plans), dtype=np.bool_)
    decoded: dict[str, list[tuple[np.ndarray, Columns]]] = {}
    for g, group in enumerate(plans):
        d, n = group.definition, len(group.idx)
        cols = columns_from_rows(data, group.plan, group.start, n)
        t = times[time_base[g]:time_base[g] + n]
        if group.timing is not None:
            np.divide(cols[group.timing.label], group.timing.per_second, out=t, dtype=np.float64)
            has_time[g] = True
        if group.full:
            cols.set("time_s", t)
            decoded.setdefault(group.name, []).append((group.idx, cols))
            for note in group.plan.notes:
                issues.append(ParseIssue(ISSUE_NOTE, None, 0, f"{d.name} (type {d.type_id}): {note}"))
    _check_times(rec_group, has_time, time_base, times, counts, rec_off, issues)
    if not inherit_time(rec_group, has_time, time_base, times):
        issues.append(ParseIssue(ISSUE_TIME, None, 0,
                                 "no record has a TimeUS / TimeMS (or GPS T) column: time_s is NaN"))
    return decoded


def _check_times(rec_group, has_time, time_base, times, counts, rec_off, issues) -> None:
    """Stamps out of line get time_s NaN and, with time running backwards, ``time`` issues
    (:mod:`flightlog.formats.timecheck`); done before untimed records inherit their time."""
    own = timed_times(rec_group, has_time, time_base, times, int(counts[has_time].sum()))
    check = check_times(own)
    if not (check.outliers.any() or check.restarts.size):
        return
    marked = np.flatnonzero(check.outliers)
    positions = np.unique(np.concatenate([marked, check.restarts]))
    rec, slot = timed_records(rec_group, has_time, time_base, positions)
    times[slot[np.isin(positions, marked)]] = np.nan
    offsets = np.zeros(own.size, dtype=np.int64)  # only the positions issues name are needed
    offsets[positions] = rec_off[rec]
    issues.extend(time_issues(own, check, offsets))


def _frame_of(msg_name: str, parts: list[tuple[np.ndarray, Columns]], issues):
    """The frame of a message defined several ways: the union of its definitions' columns, rows
    in file order."""
    import pandas as pd

    issues.append(ParseIssue(ISSUE_NOTE, None, 0,
                             f"{msg_name} is defined {len(parts)} different ways in this log; "
                             f"its frame holds the union of their columns"))
    position = np.concatenate([idx for idx, _ in parts])
    frame = pd.concat([cols.frame() for _, cols in parts], ignore_index=True)
    frame = frame.iloc[np.argsort(position, kind="stable")].reset_index(drop=True)
    return frame[[c for c in frame.columns if c != "time_s"] + ["time_s"]]


def _formats(groups, rec_off) -> dict[str, MessageFormat]:
    """Each message's format: its definition that covers the last record."""
    formats: dict[str, MessageFormat] = {}
    for msg_name, parts in groups.items():
        last = max(parts, key=lambda p: int(rec_off[p[1][-1]]))[0]
        formats[msg_name] = MessageFormat(last.name, last.type_id, last.format, tuple(last.columns), last.length)
    return formats


#: each group's run starts at a multiple of this many bytes
ALIGN = 64


def _copy_rows(buf, rec_off, rec_type, type_counts, plans, total):
    """Every planned group's rows in one buffer (see ``df_walk.copy_records``), and each
    record's group (-1: not planned)."""
    # by type id where a type is one planned group (the rule); record by record where it is not
    per_type: dict[int, list[int]] = {}
    for g, p in enumerate(plans):
        per_type.setdefault(p.definition.type_id, []).append(g)
    type_group = np.full(256, -1, dtype=np.int32)
    for type_id, gs in per_type.items():
        if len(gs) == 1 and len(plans[gs[0]].idx) == type_counts[type_id]:
            type_group[type_id] = gs[0]
    rec_group = type_group[rec_type]
    for type_id, gs in per_type.items():
        if type_group[type_id] < 0:
            for g in gs:
                rec_group[plans[g].idx] = g
    src = np.array([p.plan.src for p in plans], dtype=np.int64)
    size = np.array([p.plan.size for p in plans], dtype=np.int64)
    start = np.array([p.start for p in plans], dtype=np.int64)
    return copy_records(buf, rec_off, rec_group, src, size, start, total), rec_group
