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

Implementation: one compiled pass (:mod:`flightlog.formats.text_kernels`) finds every line,
its right-stripped end (what ``bytes.rstrip()`` strips, as pymavlink does before decoding)
and its delimiters; lines are grouped by name with one sort; a second compiled pass over the
file converts every numeric value straight from the bytes, exactly as ``int`` / ``float``
would, and leaves the few spellings it cannot do exactly (spaces, underscores, ``nan``, very
long digit strings, non-ASCII digits, damage) to Python. Only text columns and FMT lines
become Python strings.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from flightlog.formats import ALWAYS_READ
from flightlog.formats.df_meta import with_units
from flightlog.formats.dfformat import (
    FMT_COLUMNS,
    FMT_FORMAT,
    FMT_LENGTH,
    FMT_TYPE,
    STORAGE,
    STRING_CHARS,
    time_column,
)
from flightlog.formats.frame_blocks import frame_of
from flightlog.formats.opening import read_parsed
from flightlog.formats.text_kernels import column_bounds, column_ok, group_keys, parse_numbers, scan_lines
from flightlog.formats.timecheck import check_times, time_issues
from flightlog.table import Messages, Table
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

_INT_CHARS = frozenset("bBhHiIqQ")
_INT64_MIN, _UINT64_MAX = -(2**63), 2**64 - 1
_FLOAT_CHARS = frozenset("fdgcCeEL")
_STR_CHARS = STRING_CHARS
_RAW_CHARS = frozenset("Ma")  # pymavlink leaves these as the text it read
_KNOWN_CHARS = frozenset(STORAGE)  # every format character (text: int, float, string or raw)
assert _KNOWN_CHARS == _INT_CHARS | _FLOAT_CHARS | _STR_CHARS | _RAW_CHARS

#: at most this many individual bad-line issues; the rest are summarised
MAX_LINE_ISSUES = 200

#: longer names are not grouped by their bytes (they never have an FMT)
_MAX_NAME = 64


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
    """Records of one (name, format version): data lines read from their bytes, or FMT rows.

    Parameters
    ----------
    fmt : _TextFormat
        The format the records follow.
    """

    __slots__ = ("fmt", "lines", "rows")

    def __init__(self, fmt: _TextFormat):
        self.fmt = fmt
        self.lines: np.ndarray | list[int] = []  # line numbers, ascending
        self.rows: list[list[str]] | None = None  # FMT records: their values, already split


class _Lines:
    """The line table of a text log and what is known about each line.

    Parameters
    ----------
    data : bytes
        The whole file.
    start : int
        Offset of the first record.
    delim : str
        The field delimiter, ``", "`` or ``","``.

    Attributes
    ----------
    starts, raw_ends, ends : int64 arrays
        Per line: first byte, end before the newline, end after right-stripping.
    table : int64 array
        The line table of :func:`~flightlog.formats.text_kernels.scan_lines`; its rows are
        also the attributes ``starts`` ... ``name_len``.
    first, delims, count : int64 arrays
        Per line: index in ``dpos`` of its first delimiter, how many delimiters it has, and
        how many values pymavlink sees (``delims`` plus one for ``lone`` lines).
    name_len, keys, high, lone, dpos
        See :func:`~flightlog.formats.text_kernels.scan_lines`.
    issues : list of ParseIssue
        Issues about single lines, in the order they are found.
    """

    def __init__(self, data: bytes, start: int, delim: str):
        self.data = data
        self.delim = delim
        self.buf = np.frombuffer(data, dtype=np.uint8)
        self.table, self.keys, self.high, self.lone, self.dpos = scan_lines(self.buf, start, delim == ", ")
        self.starts, self.raw_ends, self.ends, self.first, self.delims, self.name_len = self.table
        self.count = self.delims + self.lone
        self.issues: list[ParseIssue] = []

    def bad(self, line: int, why: str, kind: str = ISSUE_BAD_LINE) -> None:
        """Record an issue about line number ``line``."""
        self.issues.append(ParseIssue(kind, int(self.starts[line]), int(self.raw_ends[line] - self.starts[line]), why))

    def offset(self, line) -> int:
        """Byte offset of line number ``line``."""
        return int(self.starts[line])

    def elements(self, line: int) -> list[str]:
        """The line split on the delimiter, as pymavlink splits it (with its fix-up)."""
        elements = self.data[self.starts[line]:self.ends[line]].decode("utf-8").split(self.delim)
        if len(elements) == 5 and elements[-1] == ",":  # pymavlink: empty structure
            elements[-1] = ""
            elements.append("")
        return elements

    def bounds(self, lines: np.ndarray, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Start and end offsets of value ``j`` of ``lines``."""
        return column_bounds(self.dpos, self.table, self.lone, lines, len(self.delim), j)

    def strings(self, starts: np.ndarray, stops: np.ndarray) -> list[str]:
        """The byte ranges ``[starts, stops)`` decoded (each lies inside a valid UTF-8 line)."""
        if not starts.size:
            return []
        return _joined(self.data, starts, stops).decode("utf-8").split("\n")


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


def _fallback(values: np.ndarray, ok: np.ndarray, strings: list[str], char: str) -> tuple[object, int, int]:
    """Finish a numeric column: convert the fields ``ok`` marks False with Python itself.

    Parameters
    ----------
    values : ndarray
        int64 or float64 values, right where ``ok`` is True.
    ok : bool ndarray
        Which values are already right.
    strings : list of str
        The text of the other fields, in order.
    char : str
        The format character.

    Returns
    -------
    (array, number of failures, index of the first failure)
        Failures are NaN (an int column becomes float64). An int column with values beyond
        int64 is uint64 when they all fit; integers beyond 64 bits fit no DataFlash field and
        are failures too (pymavlink would give Python ints no later stage can use).
    """
    parse = int if char in _INT_CHARS else float
    where = np.flatnonzero(~ok).tolist()
    parsed: list[object] = []
    failed: list[int] = []
    for k, text in zip(where, strings):
        try:
            parsed.append(parse(text))
        except (ValueError, OverflowError):
            parsed.append(np.nan)
            failed.append(k)
    first = failed[0] if failed else -1
    if char in _FLOAT_CHARS:
        values[where] = parsed
        return values, len(failed), first
    out = values.tolist()
    for k, value in zip(where, parsed):
        if isinstance(value, int) and not _INT64_MIN <= value <= _UINT64_MAX:
            failed.append(k)
            value = np.nan
        out[k] = value
    if failed:
        failed.sort()
        return np.array(out, dtype=np.float64), len(failed), failed[0]
    try:
        return np.array(out, dtype=np.int64), 0, -1
    except OverflowError:  # beyond int64 (all fit uint64: checked above)
        if min(out) < 0:  # both signs beyond int64: no one integer dtype holds them
            return np.array(out, dtype=np.float64), 0, -1
        return np.array(out, dtype=np.uint64), 0, -1


def _text_values(strings: list[str], char: str, is_file: bool) -> np.ndarray:
    """A string column: ``n``/``N``/``Z`` cut at the first NUL (not in FILE records)."""
    if char in _STR_CHARS and not is_file:
        strings = [v.split("\0", 1)[0] if "\0" in v else v for v in strings]
    return np.array(strings, dtype=object)


def _convert(values: list[str], char: str, is_file: bool) -> tuple[object, int, int]:
    """Convert one column's strings; return (array, number of failures, index of first failure)."""
    if char in _STR_CHARS or char in _RAW_CHARS:
        return _text_values(values, char, is_file), 0, -1
    target = np.int64 if char in _INT_CHARS else np.float64
    return _fallback(np.zeros(len(values), dtype=target), np.zeros(len(values), dtype=bool), values, char)


def _usable_lines(lines: _Lines) -> np.ndarray:
    """Lines that can be records: ended, UTF-8 and delimited (issues for the others)."""
    data, starts = lines.data, lines.starts
    nlines = starts.size
    usable = np.ones(nlines, dtype=bool)
    if nlines and not data.endswith(b"\n"):
        # pymavlink drops a last line that has no line end; it may be cut short anyway
        usable[-1] = False
        lines.bad(nlines - 1, f"last line at offset {lines.offset(-1)} has no line end; dropped as cut short",
                  ISSUE_TRUNCATED)
    # lines with bytes >= 0x80 must be valid UTF-8 (pymavlink decodes each line)
    for line in np.flatnonzero(lines.high & usable).tolist():
        try:
            data[starts[line]:lines.raw_ends[line]].decode("utf-8")
        except UnicodeDecodeError as exc:
            usable[line] = False
            lines.bad(line, f"line at offset {lines.offset(line)} is not UTF-8 ({exc.reason} at byte {exc.start})")
    # lines without a delimiter: pymavlink skips them silently; blank ones are no issue
    for line in np.flatnonzero(usable & (lines.count == 0) & (lines.ends > starts)).tolist():
        lines.bad(line, f"line at offset {lines.offset(line)} has no delimited fields")
    return usable & (lines.count > 0)


def _name_keys(lines: _Lines, usable: np.ndarray):
    """Group the usable lines by name (the bytes before the first delimiter).

    Returns
    -------
    (line numbers, distinct names (bytes, ascending), per distinct name the positions of its
    lines in ``line numbers`` (ascending), whether each line's name is longer than 64 bytes)
    """
    idx = np.flatnonzero(usable)
    name_len = lines.name_len[idx]
    width = int(min(name_len.max(initial=0), _MAX_NAME))
    if width <= 8:  # the first 8 name bytes as big-endian numbers: their order is the bytes' order
        distinct, members = group_keys(lines.keys[idx])
        return idx, distinct.astype(">u8").view("S8").tolist(), members, name_len > _MAX_NAME
    cols = np.arange(width, dtype=np.int64)
    gather = lines.starts[idx, None] + cols[None, :]
    matrix = lines.buf[np.minimum(gather, lines.buf.size - 1)] * (cols[None, :] < name_len[:, None])
    keys = np.ascontiguousarray(matrix).view(f"S{width}").ravel()
    order = np.argsort(keys, kind="stable")
    ordered = keys[order]
    heads = np.flatnonzero(np.concatenate(([True], ordered[1:] != ordered[:-1])))[: ordered.size]
    bounds = np.append(heads, ordered.size)
    members = [order[a:b] for a, b in zip(bounds[:-1].tolist(), bounds[1:].tolist())]
    return idx, ordered[heads].view(f"S{width}").tolist(), members, name_len > _MAX_NAME


def _read_fmts(lines: _Lines, fmt_lines: list[int]):
    """Define the formats from the FMT lines, in order (they are records themselves too).

    Returns
    -------
    (latest format per name, per name (defining line numbers, formats), groups of FMT records)
    """
    fmt_fmt = _TextFormat(FMT_TYPE, "FMT", FMT_LENGTH, FMT_FORMAT, FMT_COLUMNS, 0)
    formats: dict[str, _TextFormat] = {"FMT": fmt_fmt}
    versions: dict[str, int] = {"FMT": 0}
    definitions: dict[str, tuple[list[int], list[_TextFormat]]] = {"FMT": ([-1], [fmt_fmt])}
    groups: dict[tuple[str, int], _Group] = {}
    for line in fmt_lines:
        elements = lines.elements(line)
        fmt = formats["FMT"]
        if len(elements) < len(fmt.format) + 1:
            lines.bad(line, f"FMT line at offset {lines.offset(line)} has {len(elements) - 1} value(s), "
                            f"its format needs {len(fmt.format)}")
            continue
        values = elements[1:]
        if lines.delim == ",":
            values = values[0:4] + [",".join(values[4:])]
        new = _define(values, versions, lines.offset(line), int(lines.raw_ends[line] - lines.starts[line]),
                      lines.issues)
        if new is None:
            continue
        formats[new.name] = new
        def_lines, def_fmts = definitions.setdefault(new.name, ([], []))
        def_lines.append(line)
        def_fmts.append(new)
        group = groups.setdefault((fmt.name, fmt.version), _Group(fmt))
        if group.rows is None:
            group.rows = []
        group.lines.append(line)
        group.rows.append(values[: len(fmt.format)])
    return formats, definitions, groups


def _group_data_lines(lines: _Lines, name: str, sel: np.ndarray, definition, groups, unknown, extra) -> None:
    """Put the data lines ``sel`` of type ``name`` into the groups of their format versions."""
    if definition is None:
        if sel.size:
            unknown[name] = [int(sel.size), lines.offset(sel[0])]
        return
    def_lines, def_fmts = definition
    # sel is ascending and never holds an FMT line: version v takes the lines between
    # its FMT line and the next one
    cuts = np.searchsorted(sel, def_lines).tolist() + [sel.size]
    if cuts[0] > 0:
        unknown[name] = [cuts[0], lines.offset(sel[0])]
    for fmt, a, b in zip(def_fmts, cuts[:-1], cuts[1:]):
        if a == b:
            continue
        vsel = sel[a:b]
        nfields = len(fmt.format)
        count = lines.count[vsel]
        short = count < nfields
        if short.any():
            for line in vsel[short].tolist():
                lines.bad(line, f"{name} line at offset {lines.offset(line)} has {int(lines.count[line])} "
                                f"value(s), its format needs {nfields}")
            vsel, count = vsel[~short], count[~short]
        more = count > nfields
        if more.any():
            extra[name] = [int(more.sum()), lines.offset(vsel[more][0])]
        groups.setdefault((fmt.name, fmt.version), _Group(fmt)).lines = vsel


def parse_textlog(data: bytes, *, messages: set[str] | None = None, name: str = "<buffer>") -> ParsedLog:
    """Parse the bytes of a text DataFlash log.

    Parameters
    ----------
    data : bytes
        The whole file.
    messages : set of str, optional
        Message names to keep (plus ``flightlog.formats.ALWAYS_READ["text"]``); ``None`` keeps
        every message.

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
    preamble: tuple[str, ...] = ()
    if start > 0:
        preamble = tuple(line.strip() for line in data[:start].decode("utf-8", errors="replace").splitlines()
                         if line.strip())
        issues.append(ParseIssue(ISSUE_NOTE, 0, start, f"{start} byte(s) before the first FMT line are no records "
                                                       f"(kept as the log's banner: {'; '.join(preamble)[:120]!r})"))
    wanted = None if messages is None else set(messages) | ALWAYS_READ["text"]
    lines = _Lines(data, start, delim)
    usable = _usable_lines(lines)
    idx, names, members, long_names = _name_keys(lines, usable)
    fmt_members = members[names.index(b"FMT")] if b"FMT" in names else np.zeros(0, dtype=np.int64)
    formats, definitions, groups = _read_fmts(lines, idx[fmt_members].tolist())
    unknown: dict[str, list[int]] = {}
    extra: dict[str, list[int]] = {}
    for key, member in zip(names, members):
        if key == b"FMT":
            continue
        name = key.decode("utf-8", errors="replace")
        sel = idx[member[~long_names[member]]]
        _group_data_lines(lines, name, sel, definitions.get(name), groups, unknown, extra)
    for line in idx[long_names].tolist():
        entry = unknown.setdefault(lines.elements(line)[0], [0, lines.offset(line)])
        entry[0] += 1
    parts, time_lines, time_values = _convert_groups(groups, wanted, issues, lines)
    time_lines, time_values, outlier_lines = _checked_times(time_lines, time_values, lines, issues)
    timed = _time_index(time_lines, time_values, lines.starts.size)
    if timed is not None:
        timed[outlier_lines] = np.nan  # their own stamps are not believed; later lines inherit
    if timed is None and parts:
        timed = _gps_time_base(parts.get("GPS"), lines.starts.size, issues, parts)
    if timed is None and parts:
        issues.append(ParseIssue(ISSUE_TIME, None, 0, "no record carries a time (TimeUS, TimeMS, GPS T or GPS Time); "
                                 "time_s is NaN"))
    frames = _frames(parts, timed)
    result_formats = _message_formats(formats, frames.tables)
    _summarise(issues, lines.issues, unknown, extra)
    return ParsedLog(messages=frames, formats=result_formats, issues=issues, format="text", preamble=preamble)


#: records that carry no flight data (metadata): not counted as "before the first GPS time"
_METADATA = frozenset({"PARM", "FMT", "FMTU", "UNIT", "MULT", "MSG"})


def _gps_time_base(pieces, nlines: int, issues: list[ParseIssue], parts=None):
    """Fallback time base for logs without boot time (ArduCopter 3.0.x text logs): the GPS
    records' time of week (``Time`` / ``TimeMS``, ms), as seconds since the first GPS record that
    has one; every other record takes the time of the GPS record before it (leading ones: the
    first). None when no GPS record has a time."""
    if not pieces:
        return None
    own = np.concatenate([o for o, _ in pieces])
    column = next((c for c in ("Time", "TimeMS") if all(c in v for _, v in pieces)), None)
    if column is None:
        return None
    ms = np.concatenate([np.asarray(v[column], dtype=np.float64) for _, v in pieces])
    order = np.argsort(own, kind="stable")
    own, ms = own[order], ms[order]
    ok = np.isfinite(ms) & (ms > 0)
    if not ok.any():
        return None
    first = ms[ok][0]
    ok &= ms >= first  # a week rollover or a bad fix would run time backwards: those rows inherit instead
    seconds = (ms[ok] - first) / 1e3
    first_line = int(own[ok][0])
    before = sum(int(np.count_nonzero(np.asarray(o) < first_line))
                 for name, group in (parts or {}).items() if name not in _METADATA and name != "GPS"
                 for o, _ in group)
    stacked = (f"; the {before} record(s) logged before the first GPS time (before the GPS fix: arming, "
               f"perhaps a takeoff) cannot be timed and are all placed at 0 s") if before else ""
    issues.append(ParseIssue(ISSUE_TIME, None, 0,
                             f"no record carries a boot time: time_s is seconds since the first GPS record's time "
                             f"(GPS.{column} {first / 1e3:.3f} s into the GPS week); records without a time take "
                             f"the time of the GPS record before them{stacked}"))
    return _time_index([own[ok]], [seconds], nlines)


def _plan(groups, wanted) -> list[tuple[str, _Group, list[int], tuple[str, float] | None, bool]]:
    """The groups to convert, in (name, version) order: (name, group, numbers of the columns
    needed, time column, whether the records are kept)."""
    plan = []
    for (name, _version), group in sorted(groups.items(), key=lambda kv: kv[0]):
        columns = group.fmt.columns[: len(group.fmt.format)]
        keep = wanted is None or name in wanted
        timing = time_column(name, columns, group.fmt.format, numeric=_INT_CHARS | _FLOAT_CHARS)
        if (not keep and timing is None) or not len(group.lines):
            continue
        plan.append((name, group, [k for k, label in enumerate(columns) if keep or label == timing.label],
                     timing, keep))
    return plan


def _parse_numbers(lines: _Lines, plan) -> dict[int, tuple[list[int], list, list[int]]]:
    """Numeric columns of every data group of ``plan``, in one compiled pass over the file.

    Returns
    -------
    dict
        ``id(group)`` -> (kind per value (0 text or not needed, 1 int, 2 float), values per
        value (None for kind 0), failed conversions per value).
    """
    data_groups = [(group, needed) for _, group, needed, _, _ in plan if group.rows is None]
    nlines = lines.starts.size
    group_of = np.full(nlines, -1, dtype=np.int64)
    row_of = np.zeros(nlines, dtype=np.int64)
    layout = np.zeros((len(data_groups), 2), dtype=np.int64)
    kinds: list[int] = []
    slots: list[int] = []
    size = [0, 0, 0]  # values of each kind so far
    for g, (group, needed) in enumerate(data_groups):
        own = np.asarray(group.lines, dtype=np.int64)
        fmt = group.fmt.format
        group_of[own] = g
        row_of[own] = np.arange(own.size)
        layout[g] = (len(kinds), len(fmt))
        wanted = set(needed)
        for k, char in enumerate(fmt):
            kind = (1 if char in _INT_CHARS else 2 if char in _FLOAT_CHARS else 0) if k in wanted else 0
            kinds.append(kind)
            slots.append(size[kind])
            size[kind] += own.size
    arrays = (None, np.empty(size[1], dtype=np.int64), np.empty(size[2], dtype=np.float64))
    failures = np.zeros(len(kinds), dtype=np.int64)
    parse_numbers(lines.buf, lines.dpos, lines.table, lines.lone, len(lines.delim), group_of, row_of, layout,
                  np.array(kinds, dtype=np.int8), np.array(slots, dtype=np.int64), arrays[1], arrays[2], failures)
    out: dict[int, tuple[list[int], list, list[int]]] = {}
    for g, (group, _) in enumerate(data_groups):
        base, nfields = layout[g].tolist()
        n = len(group.lines)
        own_kinds = kinds[base: base + nfields]
        values = [None if kind == 0 else arrays[kind][slot: slot + n]
                  for kind, slot in zip(own_kinds, slots[base: base + nfields])]
        out[id(group)] = (own_kinds, values, failures[base: base + nfields].tolist())
    return out


def _column_source(group: _Group, lines: _Lines, numbers):
    """A function giving column ``k`` of ``group`` converted, with the result of
    :func:`_convert`; ``numbers`` is what :func:`_parse_numbers` found for the group."""
    if group.rows is not None:
        texts = list(zip(*group.rows))
        return lambda k, char, is_file: _convert(list(texts[k]), char, is_file)
    own = np.asarray(group.lines, dtype=np.int64)
    kinds, values, failures = numbers

    def column(k: int, char: str, is_file: bool) -> tuple[object, int, int]:
        if not kinds[k]:
            return _text_values(lines.strings(*lines.bounds(own, k)), char, is_file), 0, -1
        if not failures[k]:
            return values[k], 0, -1
        ok = column_ok(lines.buf, lines.dpos, lines.table, lines.lone, own, len(lines.delim), k, kinds[k])
        return _fallback(values[k], ok, lines.strings(*lines.bounds(own[~ok], k)), char)

    return column


def _convert_groups(groups, wanted, issues, lines: _Lines):
    """Converted columns per name, plus (line number, time) of every timed record.

    Returns
    -------
    (per kept name a list of (line numbers, {label: values}) per format version, line numbers
    of timed records, their seconds since boot)
    """
    parts: dict[str, list[tuple[np.ndarray, dict[str, object]]]] = {}
    time_lines: list[np.ndarray] = []
    time_values: list[np.ndarray] = []
    plan = _plan(groups, wanted)
    numbers = _parse_numbers(lines, plan)
    for name, group, needed, timing, keep in plan:
        fmt = group.fmt
        own = np.asarray(group.lines, dtype=np.int64)
        column = _column_source(group, lines, numbers.get(id(group)))
        values_of: dict[str, object] = {}
        for k in needed:
            label = fmt.columns[k]
            values, nbad, first_bad = column(k, fmt.format[k], name == "FILE")
            if nbad:
                issues.append(ParseIssue(
                    ISSUE_BAD_LINE, lines.offset(own[first_bad]), 0,
                    f"{nbad} value(s) of {name}.{label} do not convert to "
                    f"{'a 64-bit int' if fmt.format[k] in _INT_CHARS else 'float'}; set to NaN"))
            values_of[label] = _stored_dtype(values, fmt.format[k])
        if timing is not None:
            # value / per_second, not value * 1e-6: text and binary logs give the same time_s
            seconds = np.asarray(values_of[timing.label], dtype=np.float64) / timing.per_second
            good = np.isfinite(seconds)
            time_lines.append(own[good])
            time_values.append(seconds[good])
        if keep:
            parts.setdefault(name, []).append((own, values_of))
    return parts, time_lines, time_values


def _stored_dtype(values, char: str):
    """An integer column in the dtype a binary log stores ``char`` in (``B`` uint8, ``h`` int16
    ...) when every value fits, so the same log read as text or binary gives the same dtypes
    and text -> binary -> read keeps them; otherwise unchanged."""
    if char not in _INT_CHARS or not isinstance(values, np.ndarray) or values.dtype.kind not in "iu":
        return values
    storage = STORAGE[char]
    if values.dtype == storage:
        return values
    if values.size:
        info = np.iinfo(storage)
        lo, hi = values.min(), values.max()
        if (lo < 0 and info.min == 0) or int(lo) < info.min or int(hi) > info.max:
            return values
    return values.astype(storage)


def _checked_times(time_lines: list[np.ndarray], time_values: list[np.ndarray], lines: _Lines,
                   issues: list[ParseIssue]) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
    """Own times with the out-of-line ones left out (:mod:`flightlog.formats.timecheck`), and the
    lines of those; ``time`` issues for them and for time running backwards."""
    if not time_lines:
        return time_lines, time_values, np.zeros(0, dtype=np.int64)
    line = np.concatenate(time_lines)
    seconds = np.concatenate(time_values)
    order = np.argsort(line, kind="stable")
    line, seconds = line[order], seconds[order]
    check = check_times(seconds)
    if check.outliers.any() or check.restarts.size:
        issues.extend(time_issues(seconds, check, lines.starts[line], "line"))
    keep = ~check.outliers
    return [line[keep]], [seconds[keep]], line[check.outliers]


def _time_index(time_lines: list[np.ndarray], time_values: list[np.ndarray], nlines: int):
    """Per line, the seconds of the last timed record at or before it (leading lines: of the
    first timed record), or None when no record is timed."""
    if not sum(t.size for t in time_lines):
        return None
    timed = np.concatenate(time_lines)
    at = np.full(nlines, -1, dtype=np.int64)
    at[timed] = timed
    np.maximum.accumulate(at, out=at)
    at[at < 0] = timed.min()
    seconds = np.empty(nlines)
    seconds[timed] = np.concatenate(time_values)
    return seconds[at]


def _time_of(own: np.ndarray, timed: np.ndarray | None) -> np.ndarray:
    """``time_s`` of the records at lines ``own`` (NaN when no record is timed); ``timed`` is
    from :func:`_time_index`."""
    return np.full(own.size, np.nan) if timed is None else timed[own]


def _same_layout(pieces) -> bool:
    """Whether every piece has the same labels with the same dtypes (then concatenating the
    columns gives what ``pd.concat`` of their frames gives)."""
    labels = [(tuple(v), tuple(np.asarray(a).dtype for a in v.values())) for _, v in pieces]
    return all(item == labels[0] for item in labels)


def _frames(parts, timed) -> Messages:
    """One message per name (format versions concatenated), ``time_s`` last: its numpy table,
    and its DataFrame built on first access."""
    tables, builders = {}, {}
    for name, pieces in parts.items():
        own = np.concatenate([o for o, _ in pieces]) if len(pieces) > 1 else pieces[0][0]
        if len(pieces) == 1 or _same_layout(pieces):
            values_of = {label: np.concatenate([v[label] for _, v in pieces]) if len(pieces) > 1 else values
                         for label, values in pieces[0][1].items()}
            columns = {**values_of, "time_s": _time_of(own, timed)}
            tables[name] = Table.like_frame(columns, own.size)
            builders[name] = (lambda c, n: lambda: frame_of(c, n))(columns, own.size)
        else:  # versions with different columns: pandas' concat decides the union's dtypes
            labels = list(dict.fromkeys(label for _, v in pieces for label in v if label != "time_s"))
            builder = (lambda p, t: lambda: _concat(p, t))(pieces, _time_of(own, timed))
            tables[name] = Table.from_builder([*labels, "time_s"], own.size, builder)
            builders[name] = builder
    return Messages(tables, builders)


def _concat(pieces, time_s: np.ndarray):
    import pandas as pd

    frame = pd.concat([pd.DataFrame(v, index=pd.RangeIndex(o.size)) for o, v in pieces], ignore_index=True)
    frame["time_s"] = time_s
    return frame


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


def _message_formats(formats: dict[str, _TextFormat], frames) -> dict[str, MessageFormat]:
    """MessageFormat per name, with units, multipliers and instance column from FMTU/UNIT/MULT."""
    plain = {name: MessageFormat(name=name, type_id=fmt.type_id, format=fmt.format, columns=fmt.columns,
                                 length=fmt.length)
             for name, fmt in formats.items()}
    return with_units(plain, frames)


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
    return read_parsed(path, lambda data, name: parse_textlog(data, messages=messages, name=name), mapped=False)
