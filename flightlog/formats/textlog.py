"""Text DataFlash log (``.log``, Mission Planner export / old APM) reader (LOGFORMAT.md 1.7).

One record per line, ``NAME, v1, v2, ...``; ``FMT`` lines define the formats. The behaviour
follows pymavlink's ``DFReader_text`` record for record:

* reading starts at the first ``"FMT, "``; without one at the first ``"FMT,"``, and then the
  delimiter is a bare ``","`` (the FMT Columns field is re-joined);
* each line is right-stripped and split on the delimiter; lines with fewer than two fields,
  of a type without FMT, or with fewer values than the format has characters are skipped
  (here: listed as issues); extra values are ignored, as pymavlink does;
* values are already scaled (pymavlink ``apply_multiplier=False``): integer format characters
  are converted with Python ``int`` semantics, float ones with ``float``, strings are cut at
  the first NUL, and ``M`` (mode) and ``a`` (array) values stay the raw strings;
* a last line without a line end is dropped (pymavlink drops it too; it may be cut short).

Unlike pymavlink, nothing here raises on damage: lines that are not UTF-8, too short, or have
an unusable FMT become :class:`~flightlog.log.ParseIssue` records; a value that does not
convert becomes NaN, with one issue per (type, column) giving the count.

Lines are located, counted and grouped by type with numpy on the raw bytes; each type's
lines are then split in one ``str.split`` of the joined block and converted per column.
ASCII whitespace is right-stripped (``str.rstrip`` would also strip rare Unicode spaces).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from flightlog.formats.df_meta import column_multipliers, column_units, instance_column, round_multiplier
from flightlog.formats.dfformat import FMT_COLUMNS, FMT_FORMAT, FMT_LENGTH, FMT_TYPE
from flightlog.log import (
    ISSUE_BAD_FORMAT,
    ISSUE_BAD_LINE,
    ISSUE_NOTE,
    ISSUE_TIME,
    ISSUE_TRUNCATED,
    ISSUE_UNKNOWN_TYPE,
    MessageFormat,
    ParsedLog,
    ParseIssue,
)

logger = logging.getLogger(__name__)

#: message types always read, whatever ``messages`` asks for (the model needs them)
TEXT_METADATA = frozenset({"FMT", "FMTU", "UNIT", "MULT", "PARM", "MODE", "EV", "ARM", "MSG", "VER", "ERR", "GPS"})

_INT_CHARS = frozenset("bBhHiIqQ")
_FLOAT_CHARS = frozenset("fdgcCeEL")
_STR_CHARS = frozenset("nNZ")
_RAW_CHARS = frozenset("Ma")  # pymavlink leaves these as the text it read
_KNOWN_CHARS = _INT_CHARS | _FLOAT_CHARS | _STR_CHARS | _RAW_CHARS

#: at most this many individual bad-line issues; the rest are summarised
MAX_LINE_ISSUES = 200


@dataclass(frozen=True)
class _TextFormat:
    """A format as defined by one FMT line (``version`` counts redefinitions of the name)."""

    type_id: int
    name: str
    length: int
    format: str
    columns: tuple[str, ...]
    version: int


class _Group:
    """Lines of one (name, format version): a vectorised part and a per-line part."""

    __slots__ = ("fmt", "fast_lines", "slow_lines", "slow_rows")

    def __init__(self, fmt: _TextFormat):
        self.fmt = fmt
        self.fast_lines: list[np.ndarray] = []  # line numbers with exactly the format's field count
        self.slow_lines: list[int] = []  # line numbers split one by one
        self.slow_rows: list[list[str]] = []


def _find_start(data: bytes) -> tuple[int, str]:
    """Offset of the first record and the delimiter, as pymavlink ``DFReader_text._rewind``."""
    start = data.find(b"FMT, ")
    if start != -1:
        return start, ", "
    start = data.find(b"FMT,")
    if start != -1:
        return start, ","
    return -1, ", "


def _columns_of(text: str) -> tuple[str, ...]:
    cols = text.split(",")
    return () if cols == [""] else tuple(cols)


def _convert(values: list[str], char: str, is_file: bool) -> tuple[object, int, int]:
    """Convert one column's strings; return (array, number of failures, index of first failure)."""
    if char in _INT_CHARS or char in _FLOAT_CHARS:
        target = np.int64 if char in _INT_CHARS else np.float64
        parse = int if char in _INT_CHARS else float
        try:
            return np.fromiter(map(parse, values), dtype=target, count=len(values)), 0, -1
        except (ValueError, OverflowError):
            pass
        out: list[object] = []
        bad = 0
        first = -1
        for k, v in enumerate(values):
            try:
                out.append(parse(v))
            except (ValueError, OverflowError):
                out.append(np.nan)
                bad += 1
                if first < 0:
                    first = k
        if char in _INT_CHARS:
            if bad:
                return np.array(out, dtype=np.float64), bad, first
            try:  # only overflowed int64: keep the Python ints
                return np.array(out, dtype=np.int64), 0, -1
            except OverflowError:
                return np.array(out, dtype=object), 0, -1
        return np.array(out, dtype=np.float64), bad, first
    if char in _STR_CHARS and not is_file:
        cut = [v.split("\0", 1)[0] if "\0" in v else v for v in values]
        return np.array(cut, dtype=object), 0, -1
    return np.array(values, dtype=object), 0, -1


def _time_column(name: str, columns: tuple[str, ...]) -> tuple[str, float] | None:
    """Which column gives seconds since boot for message ``name``, and its divisor.

    Seconds are ``value / divisor`` (not ``value * 1e-6``) so text and binary logs give the
    same float64 ``time_s`` for the same stamp."""
    if "TimeUS" in columns:
        return "TimeUS", 1e6
    if name.startswith("GPS"):
        # old GPS: TimeMS is GPS time of week, T is ms since boot
        return ("T", 1e3) if "T" in columns else None
    if "TimeMS" in columns:
        return "TimeMS", 1e3
    return None


def _line_table(buf: np.ndarray, start: int, delim: str):
    """Per line from ``start``: start offset, right-stripped end, delimiter count, first delimiter.

    The right strip removes ASCII whitespace (what ``str.rstrip`` removes in practice).
    """
    n = buf.size
    newlines = np.flatnonzero(buf[start:] == 10) + start
    starts = np.concatenate(([start], newlines + 1)).astype(np.int64)
    raw_ends = np.concatenate((newlines, [n])).astype(np.int64)
    if starts[-1] >= n:  # the file ends with a newline: no last line
        starts, raw_ends = starts[:-1], raw_ends[:-1]
    ends = raw_ends.copy()
    space = np.zeros(256, dtype=bool)
    space[[9, 10, 11, 12, 13, 28, 29, 30, 31, 32]] = True
    while True:
        more = ends > starts
        more[more] = space[buf[ends[more] - 1]]
        if not more.any():
            break
        ends[more] -= 1
    if delim == ", ":
        dpos = np.flatnonzero((buf[:-1] == 44) & (buf[1:] == 32)) if n > 1 else np.zeros(0, dtype=np.int64)
        last_ok = ends - 1  # a ", " must start before end - 1
    else:
        dpos = np.flatnonzero(buf == 44)
        last_ok = ends
    lo = np.searchsorted(dpos, starts)
    hi = np.searchsorted(dpos, last_ok)
    count = np.maximum(hi - lo, 0)
    first = np.where(count > 0, dpos[np.minimum(lo, max(dpos.size - 1, 0))] if dpos.size else starts, ends)
    return starts, raw_ends, ends, count, first


def parse_textlog(data: bytes, *, messages: set[str] | None = None) -> ParsedLog:
    """Parse the bytes of a text DataFlash log.

    Parameters
    ----------
    data : bytes
        The whole file.
    messages : set of str, optional
        Message names to keep (plus :data:`TEXT_METADATA`); ``None`` keeps every message.

    Returns
    -------
    ParsedLog
        ``messages[NAME]``: columns are the FMT labels in order, rows in file order, plus a
        float64 ``time_s`` (seconds since boot from ``TimeUS`` / 1e6 or ``TimeMS`` / 1e3, the
        ``T`` column for old GPS records; records without a time take the time of the timed
        record before them, leading ones the first time in the log).
    """
    issues: list[ParseIssue] = []
    start, delim = _find_start(data)
    if start < 0:
        issues.append(ParseIssue(ISSUE_BAD_LINE, 0, len(data), "no FMT line found; nothing read"))
        return ParsedLog(messages={}, formats={}, issues=issues, format="text")
    if start > 0:
        issues.append(ParseIssue(ISSUE_NOTE, 0, start, f"{start} byte(s) before the first FMT line ignored"))
    wanted = None if messages is None else set(messages) | TEXT_METADATA
    buf = np.frombuffer(data, dtype=np.uint8)
    starts, raw_ends, ends, count, first = _line_table(buf, start, delim)
    nlines = starts.size
    last_truncated = nlines > 0 and not data.endswith(b"\n")
    bad_lines: list[ParseIssue] = []

    def bad(line: int, why: str, kind: str = ISSUE_BAD_LINE) -> None:
        offset = int(starts[line])
        bad_lines.append(ParseIssue(kind, offset, int(raw_ends[line] - starts[line]), why))

    usable = np.ones(nlines, dtype=bool)
    if last_truncated:
        # pymavlink drops a last line that has no line end; it may be cut short anyway
        usable[-1] = False
        bad(nlines - 1, f"last line at offset {int(starts[-1])} has no line end; dropped as cut short",
            ISSUE_TRUNCATED)
    # lines with bytes >= 0x80 must be valid UTF-8 (pymavlink decodes each line)
    high_lines = np.unique(np.searchsorted(starts, np.flatnonzero(buf[start:] >= 0x80) + start, side="right") - 1)
    for line in high_lines[(high_lines >= 0) & usable[np.maximum(high_lines, 0)]].tolist():
        try:
            data[starts[line]:raw_ends[line]].decode("utf-8")
        except UnicodeDecodeError as exc:
            usable[line] = False
            bad(line, f"line at offset {int(starts[line])} is not UTF-8 ({exc.reason} at byte {exc.start})")
    # lines without a delimiter: pymavlink skips them silently; blank ones are no issue
    no_fields = usable & (count == 0)
    for line in np.flatnonzero(no_fields & (ends > starts)).tolist():
        bad(line, f"line at offset {int(starts[line])} has no delimited fields")
    usable &= count > 0
    if delim == ", ":
        # pymavlink's "empty structure" fix-up: 5 elements, the last one a lone "," -> 6 elements
        tail = np.stack([buf[np.maximum(ends - k, 0)] for k in (3, 2, 1)], axis=1)
        lone_comma = (count == 4) & (ends - starts >= 3) & (tail == [44, 32, 44]).all(axis=1)
        count = count + lone_comma

    # message name of every line (bytes before the first delimiter)
    name_len = first - starts
    lines_idx = np.flatnonzero(usable)
    width = int(min(max(name_len[lines_idx].max(initial=1), 1), 64))
    cols = np.arange(width, dtype=np.int64)
    gather = starts[lines_idx, None] + cols[None, :]
    mask = cols[None, :] < name_len[lines_idx, None]
    matrix = buf[np.minimum(gather, buf.size - 1)] * mask
    keys = np.ascontiguousarray(matrix).view(f"S{width}").ravel()
    long_names = name_len[lines_idx] > width
    uniq, inverse = np.unique(keys, return_inverse=True)
    inverse = inverse.ravel()

    def text_of(line: int) -> list[str]:
        elements = data[starts[line]:ends[line]].decode("utf-8").split(delim)
        if len(elements) == 5 and elements[-1] == ",":  # pymavlink: empty structure
            elements[-1] = ""
            elements.append("")
        return elements

    # FMT lines, in order: they define the formats (and are records themselves)
    fmt_fmt = _TextFormat(FMT_TYPE, "FMT", FMT_LENGTH, FMT_FORMAT, FMT_COLUMNS, 0)
    formats: dict[str, _TextFormat] = {"FMT": fmt_fmt}
    versions: dict[str, int] = {"FMT": 0}
    definitions: dict[str, tuple[list[int], list[_TextFormat]]] = {"FMT": ([-1], [fmt_fmt])}
    groups: dict[tuple[str, int], _Group] = {}
    fmt_key = np.searchsorted(uniq, np.bytes_(b"FMT"))
    fmt_lines = lines_idx[inverse == fmt_key] if fmt_key < uniq.size and uniq[fmt_key] == b"FMT" else []
    for line in np.asarray(fmt_lines).tolist():
        elements = text_of(line)
        fmt = formats["FMT"]
        if len(elements) < len(fmt.format) + 1:
            bad(line, f"FMT line at offset {int(starts[line])} has {len(elements) - 1} value(s), "
                      f"its format needs {len(fmt.format)}")
            continue
        values = elements[1:]
        if delim == ",":
            values = values[0:4] + [",".join(values[4:])]
        new = _define(values, versions, int(starts[line]), int(raw_ends[line] - starts[line]), bad_lines)
        if new is None:
            continue
        formats[new.name] = new
        lst = definitions.setdefault(new.name, ([], []))
        lst[0].append(line)
        lst[1].append(new)
        key = (fmt.name, fmt.version)
        group = groups.setdefault(key, _Group(fmt))
        group.slow_lines.append(line)
        group.slow_rows.append(values[: len(fmt.format)])

    unknown: dict[str, list[int]] = {}
    extra: dict[str, list[int]] = {}
    for k, key in enumerate(uniq.tolist()):
        if key == b"FMT":
            continue
        sel = lines_idx[inverse == k]
        if long_names.any():
            sel = sel[~long_names[inverse == k]]
        name = key.decode("utf-8", errors="replace")
        if name not in definitions:
            if sel.size:
                unknown[name] = [int(sel.size), int(starts[sel[0]])]
            continue
        def_lines, def_fmts = definitions[name]
        version = np.searchsorted(np.asarray(def_lines), sel) - 1
        if (version < 0).any():
            early = sel[version < 0]
            unknown[name] = [int(early.size), int(starts[early[0]])]
        for v in np.unique(version[version >= 0]).tolist():
            fmt = def_fmts[v]
            vsel = sel[version == v]
            nfields = len(fmt.format)
            short = count[vsel] < nfields
            for line in vsel[short].tolist():
                bad(line, f"{name} line at offset {int(starts[line])} has {int(count[line])} value(s), "
                          f"its format needs {nfields}")
            vsel = vsel[~short]
            group = groups.setdefault((fmt.name, fmt.version), _Group(fmt))
            slow = (count[vsel] > nfields) | (buf[np.maximum(ends[vsel] - 1, 0)] == 44)
            if slow.any():
                if (count[vsel] > nfields).any():
                    extra[name] = [int((count[vsel] > nfields).sum()), int(starts[vsel[count[vsel] > nfields][0]])]
                for line in vsel[slow].tolist():
                    group.slow_lines.append(line)
                    group.slow_rows.append(text_of(line)[1: nfields + 1])
            group.fast_lines.append(vsel[~slow])
    for line in long_names.nonzero()[0].tolist():
        name = text_of(int(lines_idx[line]))[0]
        entry = unknown.setdefault(name, [0, int(starts[lines_idx[line]])])
        entry[0] += 1

    frames, time_lines, time_values = _build_frames(groups, wanted, issues, data, starts, ends, delim)
    _fill_time(frames, time_lines, time_values, issues)
    result_formats = _message_formats(formats, frames)
    _summarise(issues, bad_lines, unknown, extra)
    return ParsedLog(messages=frames, formats=result_formats, issues=issues, format="text")


def _define(values: list[str], versions: dict[str, int], offset: int, length: int,
            issues: list[ParseIssue]) -> _TextFormat | None:
    """A new format from the values of an FMT line (None, with an issue, when unusable)."""

    def bad(offset: int, length: int, why: str, kind: str) -> None:
        issues.append(ParseIssue(kind, offset, length, why))

    try:
        type_id = int(values[0])
        flen = int(values[1])
    except ValueError:
        bad(offset, length, f"FMT line at offset {offset} has a non-integer type or length", ISSUE_BAD_FORMAT)
        return None
    name = values[2].split("\0", 1)[0]
    fmt = values[3]
    unknown = sorted(set(fmt) - _KNOWN_CHARS)
    if unknown:
        bad(offset, length, f"FMT for {name!r} at offset {offset} uses unknown format character(s) "
                            f"{''.join(unknown)!r}; its records are skipped", ISSUE_BAD_FORMAT)
        return None
    columns_text = values[4]
    if name == "FMT" and columns_text == "Type,Length,Name,Format":
        columns_text = "Type,Length,Name,Format,Columns"  # pymavlink's fix-up
    columns = _columns_of(columns_text)
    if len(columns) < len(fmt):
        # pymavlink would fail on access; name the missing labels positionally
        columns = columns + tuple(f"_{k}" for k in range(len(columns), len(fmt)))
        bad(offset, length, f"FMT for {name!r} at offset {offset} has fewer labels than format characters",
            ISSUE_BAD_FORMAT)
    version = versions.get(name, -1) + 1
    versions[name] = version
    return _TextFormat(type_id, name, flen, fmt, columns[: len(fmt)], version)


def _joined(data: bytes, starts: np.ndarray, ends: np.ndarray) -> bytes:
    """The byte ranges ``[starts, ends)`` of ``data`` joined with ``b"\\n"`` (no trailing one)."""
    buf = np.frombuffer(data, dtype=np.uint8)
    seg = ends - starts + 1  # each range plus one separator byte
    first_out = np.cumsum(seg) - seg
    index = np.arange(int(seg.sum()), dtype=np.int64) + np.repeat(starts - first_out, seg)
    out = buf[np.minimum(index, buf.size - 1)]
    out[first_out + seg - 1] = 10
    return out[:-1].tobytes()


def _group_columns(group: _Group, data: bytes, starts, ends, delim: str):
    """(line numbers in file order, one list of strings per format field) of a group."""
    nfields = len(group.fmt.format)
    fast = np.concatenate(group.fast_lines) if group.fast_lines else np.zeros(0, dtype=np.int64)
    slow_lines = list(group.slow_lines)
    slow_rows = list(group.slow_rows)
    columns: list[list[str]] = [[] for _ in range(nfields)]
    if fast.size:
        flat = _joined(data, starts[fast], ends[fast]).decode("utf-8").replace("\n", delim).split(delim)
        if len(flat) == fast.size * (nfields + 1):
            columns = [flat[j::nfields + 1] for j in range(1, nfields + 1)]
        else:  # cannot happen for well-counted lines; split them one by one
            for line in fast.tolist():
                slow_lines.append(line)
                slow_rows.append(data[starts[line]:ends[line]].decode("utf-8").split(delim)[1: nfields + 1])
            fast = np.zeros(0, dtype=np.int64)
    if not slow_lines:
        return fast, columns
    lines = np.concatenate((fast, np.asarray(slow_lines, dtype=np.int64)))
    order = np.argsort(lines, kind="stable").tolist()
    slow_cols = list(zip(*slow_rows)) if nfields else []
    merged = []
    for j in range(nfields):
        both = columns[j] + list(slow_cols[j])
        merged.append([both[i] for i in order])
    return lines[order], merged


def _build_frames(groups, wanted, issues, data, starts, ends, delim):
    """DataFrames per name, plus (line number, time) of every timed record for time filling."""
    per_name: dict[str, list[pd.DataFrame]] = {}
    time_lines: list[np.ndarray] = []
    time_values: list[np.ndarray] = []
    for (name, _version), group in sorted(groups.items(), key=lambda kv: kv[0]):
        fmt = group.fmt
        columns = fmt.columns[: len(fmt.format)]
        keep = wanted is None or name in wanted
        timing = _time_column(name, columns)
        if not keep and timing is None:
            continue
        lines, strings = _group_columns(group, data, starts, ends, delim)
        if not lines.size:
            continue
        values_of: dict[str, object] = {}
        for k, label in enumerate(columns):
            if not keep and label != timing[0]:
                continue
            values, nbad, first_bad = _convert(strings[k], fmt.format[k], name == "FILE")
            if nbad:
                issues.append(ParseIssue(
                    ISSUE_BAD_LINE, int(starts[lines[first_bad]]), 0,
                    f"{nbad} value(s) of {name}.{label} do not convert to "
                    f"{'int' if fmt.format[k] in _INT_CHARS else 'float'}; set to NaN"))
            values_of[label] = values
        if timing is not None:
            seconds = np.asarray(values_of[timing[0]], dtype=np.float64) / timing[1]
            good = np.isfinite(seconds)
            time_lines.append(lines[good])
            time_values.append(seconds[good])
        if keep:
            frame = pd.DataFrame(values_of, index=pd.RangeIndex(lines.size))
            frame["_line"] = lines
            per_name.setdefault(name, []).append(frame)
    frames: dict[str, pd.DataFrame] = {}
    for name, parts in per_name.items():
        frames[name] = parts[0] if len(parts) == 1 else pd.concat(parts, ignore_index=True)
    return frames, time_lines, time_values


def _fill_time(frames, time_lines, time_values, issues) -> None:
    """``time_s`` per record: own time, else the previous timed record's, else the first one."""
    if time_lines:
        lines = np.concatenate(time_lines)
        seconds = np.concatenate(time_values)
        order = np.argsort(lines, kind="stable")
        lines = lines[order]
        seconds = seconds[order]
    else:
        lines = np.zeros(0, dtype=np.int64)
        seconds = np.zeros(0)
    if not lines.size and frames:
        issues.append(ParseIssue(ISSUE_TIME, None, 0, "no record carries a time (TimeUS, TimeMS or GPS T); "
                                 "time_s is NaN"))
    for name, frame in frames.items():
        own = frame.pop("_line").to_numpy()
        if lines.size:
            idx = np.searchsorted(lines, own, side="right") - 1
            time_s = seconds[np.maximum(idx, 0)]
        else:
            time_s = np.full(own.size, np.nan)
        frame["time_s"] = time_s.astype(np.float64)


def _message_formats(formats: dict[str, _TextFormat], frames) -> dict[str, MessageFormat]:
    """MessageFormat per name, with units, multipliers and instance column from FMTU/UNIT/MULT."""
    units: dict[str, str] = {}
    mults: dict[str, float] = {}
    if "UNIT" in frames and {"Id", "Label"} <= set(frames["UNIT"].columns):
        for uid, label in zip(frames["UNIT"]["Id"].tolist(), frames["UNIT"]["Label"].tolist()):
            if isinstance(uid, (int, np.integer)) and 0 <= uid < 0x110000:
                units[chr(uid)] = str(label)
    if "MULT" in frames and {"Id", "Mult"} <= set(frames["MULT"].columns):
        for mid, value in zip(frames["MULT"]["Id"].tolist(), frames["MULT"]["Mult"].tolist()):
            if isinstance(mid, (int, np.integer)) and 0 <= mid < 0x110000 and np.isfinite(value):
                mults[chr(mid)] = round_multiplier(value)
    fmtu: dict[int, tuple[str, str]] = {}
    if "FMTU" in frames and {"FmtType", "UnitIds", "MultIds"} <= set(frames["FMTU"].columns):
        f = frames["FMTU"]
        for tid, uids, mids in zip(f["FmtType"].tolist(), f["UnitIds"].tolist(), f["MultIds"].tolist()):
            if isinstance(tid, (int, np.integer)):
                fmtu[int(tid)] = (str(uids), str(mids))
    out: dict[str, MessageFormat] = {}
    for name, fmt in formats.items():
        unit_t: tuple[str, ...] = ()
        mult_t: tuple[float | None, ...] = ()
        instance = None
        if fmt.type_id in fmtu:
            uids, mids = fmtu[fmt.type_id]
            unit_t = column_units(uids, len(fmt.columns), units)
            mult_t = column_multipliers(mids, len(fmt.columns), mults)
            instance = instance_column(uids, fmt.columns)
        out[name] = MessageFormat(name=name, type_id=fmt.type_id, format=fmt.format, columns=fmt.columns,
                                  length=fmt.length, units=unit_t, multipliers=mult_t, instance_column=instance)
    return out


def _summarise(issues, bad_lines, unknown, extra) -> None:
    issues.extend(bad_lines[:MAX_LINE_ISSUES])
    if len(bad_lines) > MAX_LINE_ISSUES:
        rest = bad_lines[MAX_LINE_ISSUES:]
        issues.append(ParseIssue(ISSUE_BAD_LINE, rest[0].offset, sum(i.length for i in rest),
                                 f"{len(rest)} more unreadable line(s) skipped"))
    for name, (count, first) in unknown.items():
        issues.append(ParseIssue(ISSUE_UNKNOWN_TYPE, first, 0,
                                 f"{count} line(s) of type {name!r} without an FMT skipped"))
    for name, (count, first) in extra.items():
        issues.append(ParseIssue(ISSUE_NOTE, first, 0,
                                 f"{count} {name} line(s) have more values than the format; extra values "
                                 "ignored (as pymavlink does)"))


def read_textlog(path, *, messages: set[str] | None = None) -> ParsedLog:
    """Read a text ``.log`` file; see :func:`parse_textlog`."""
    return parse_textlog(Path(path).read_bytes(), messages=messages)
