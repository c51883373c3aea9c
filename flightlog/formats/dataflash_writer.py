"""Write frames back to a binary DataFlash (``.bin``) log that pymavlink and our reader read.

Layout of a written file. When the frames bring their own ``FMT`` frame (a log read from a
``.bin`` or ``.log``) and it defines every type exactly as it is written, its rows are written as
they are, each where its time puts it (but before the first record of the type it defines), and
so are the ``UNIT``/``MULT``/``FMTU`` frames: read -> write -> read gives every frame back,
``FMT`` included. Otherwise (frames made by hand, or changed since they were read; a warning
says so when an FMT frame is set aside): ``FMT`` for every type (FMT's own first), then the
records that inherit their time from before the first timed record, then ``UNIT``/``MULT``/
``FMTU`` (only where units or multipliers are known), then every record interleaved by
``time_s``. The one thing a round trip does not keep exactly: records are ordered by time, so
where time runs back across types around an FMT row (a few milliseconds at a log's start, in
some logs) its inherited ``time_s`` comes back as a neighbour's.

Frames the format cannot hold are refused with a :class:`~flightlog.errors.WriteError` before
anything is written: a MAVLink (tlog) source, names longer than 4 characters, a name logged with
several layouts, values out of range for their format characters. A text log converts with its
values stored in its format's types (an ``f`` field's decimal text becomes the float32 it came
from; ``MODE.Mode`` names become mode numbers).

The encoding is vectorised: each message type becomes one structured numpy array (header +
payload, packed little-endian), the records of all types are ordered by one ``lexsort`` and
copied into one output buffer by a small compiled (numba) loop.

Ordering rules (so a re-read gives the same frames, ``time_s`` included):

* rows of one frame keep their order (the sort key is the running maximum of ``time_s``);
* at equal time, records whose own time column (``TimeUS``/``TimeMS``/``T``) gives their
  ``time_s`` come before records that inherit the time of the record before them;
* ties otherwise keep frame order, then row order.

Scaled format characters (``c C e E L``): ``stored = rint(value * (1 / scale))`` where
``1 / scale`` is the very divisor pymavlink divides by, so ``stored / (1 / scale)`` gives back
the value exactly for every value that came from a log.
"""

from __future__ import annotations

import logging
import os
import string
import warnings
from dataclasses import dataclass
from typing import Mapping

import numpy as np
import pandas as pd
from flightlog.jit import njit

from flightlog.ardupilot import mode_number
from flightlog.errors import WriteError
from flightlog.formats import is_mavlink
from flightlog.formats.df_meta import unit_tables
from flightlog.formats.dfformat import (
    FMT_TYPE,
    HEAD1,
    HEAD2,
    NAME_CHARS,
    SCALE,
    STORAGE,
    STRING_CHARS,
    TimeColumn,
    payload_size,
    time_column,
)
from flightlog.formats.standard_formats import (
    FMT_MESSAGE,
    MULTIPLIER_VALUES,
    STANDARD_FMTU,
    STANDARD_FORMATS,
    UNIT_LABELS,
)
from flightlog.log import FlightLog, MessageFormat, ParsedLog

logger = logging.getLogger(__name__)

#: messages the writer generates itself (frames of these names in the source are not copied)
GENERATED = frozenset({"FMT", "UNIT", "MULT", "FMTU"})

_MAX_FIELDS = 16

_INT_DTYPES: dict[str, str] = {
    "int8": "b", "uint8": "B", "int16": "h", "uint16": "H", "int32": "i", "uint32": "I",
    "int64": "q", "uint64": "Q", "bool": "B",
}


@dataclass(frozen=True)
class _Encoded:
    """One message type ready to write: its format and its records as a (n, length) byte matrix."""

    fmt: MessageFormat
    records: np.ndarray  # uint8, shape (n, fmt.length)
    key: np.ndarray  # float64 sort key per record
    rank: np.ndarray  # int8: 0 own time, 1 inherited


def write_dataflash(path: str | os.PathLike, source: FlightLog | Mapping[str, pd.DataFrame],
                    formats: Mapping[str, MessageFormat] | None = None) -> int:
    """Write frames as a binary DataFlash log.

    Parameters
    ----------
    path : path-like
        File to create (overwritten).
    source : FlightLog, ParsedLog or mapping of str to DataFrame
        Frames by message name: the log's own columns plus ``time_s`` (s since boot). Extra
        columns (``time_s``, ``instance``, ...) that the format does not name are not written;
        a missing ``TimeUS``/``TimeMS`` is made from ``time_s``. ``FMT``/``UNIT``/``MULT``/
        ``FMTU`` frames are not copied: the writer generates those records.
    formats : mapping of str to MessageFormat, optional
        Layouts to use. Otherwise the FlightLog's own formats, else
        :data:`~flightlog.formats.standard_formats.STANDARD_FORMATS` (when the frame has every
        column), else a layout inferred from the dtypes (float32 ``f``, float64 ``d``, intN
        ``b h i q``, uintN ``B H I Q``, str ``N`` up to 16 bytes else ``Z``, bytes ``Z``,
        32-element arrays ``a``). Type ids of given formats are kept when unique.

    Returns
    -------
    int
        Bytes written.

    Raises
    ------
    flightlog.errors.WriteError
        A value does not fit its format character (out of range, NaN in an integer field, a
        string too long), a column is missing, or a layout is invalid; the message names the
        message type and column.
    """
    if isinstance(source, (FlightLog, ParsedLog)):
        kind = source.source.format if isinstance(source, FlightLog) else source.format
        if kind == "tlog":
            where = f" ({source.source.path})" if isinstance(source, FlightLog) else ""
            raise WriteError(f"a MAVLink telemetry log{where} cannot be written as a DataFlash log: its "
                             f"messages have MAVLink names and no DataFlash layout; nothing was written")
        frames: Mapping[str, pd.DataFrame] = source.messages
        own_formats: Mapping[str, MessageFormat] = source.formats
    else:
        frames, own_formats = source, {}
    given = dict(formats or {})

    layouts: dict[str, MessageFormat] = {}
    for name, frame in frames.items():
        if name in GENERATED:
            continue
        layouts[name] = _choose_format(name, frame, given, own_formats)
    layouts = _assign_type_ids(layouts, given, own_formats)

    kept = _own_metadata(frames, own_formats, layouts, given)
    vehicle = source.vehicle if isinstance(source, FlightLog) else "copter"
    encoded = [_encode_frame(layouts[name], frames[name], vehicle) for name in layouts]
    if kept is not None:
        # the log's own FMT, UNIT, MULT and FMTU rows, where they were: a re-read gives them back
        fmt_block = b""
        meta = [_encode_frame(fmt, frames[name]) for name, fmt in kept.items() if name != "FMT"]
        body = _interleave([*encoded, *meta, _placed_fmt_rows(frames["FMT"], [*encoded, *meta])])
    else:
        unit_labels, mult_values = unit_tables(frames)
        meta = _unit_records(layouts, unit_labels, mult_values, given, own_formats,
                             first_time_us=_first_time_us(encoded))
        fmt_block = _fmt_records([FMT_MESSAGE, *(e.fmt for e in meta), *layouts.values()])
        body = _interleave([*encoded, *meta])
    with open(path, "wb") as handle:
        handle.write(fmt_block)
        handle.write(memoryview(body))
    return len(fmt_block) + int(body.size)


# --------------------------------------------------------------------------- the log's own FMT rows
def _own_metadata(frames: Mapping[str, pd.DataFrame], own: Mapping[str, MessageFormat],
                  layouts: Mapping[str, MessageFormat],
                  given: Mapping[str, MessageFormat]) -> dict[str, MessageFormat] | None:
    """The layouts of the source's own FMT, UNIT, MULT and FMTU frames when they can be written
    as they are: the FMT rows define every written type exactly as it is written (and no type
    two ways). None when the writer must define the types itself (no FMT frame, or layouts that
    differ from the frame's: frames or formats changed since they were read); a warning says so
    when an FMT frame is set aside.

    Raises
    ------
    WriteError
        A name written that the FMT rows define with more than one layout (its frame holds rows
        of each, which one layout cannot hold).
    """
    fmt_frame = frames.get("FMT")
    if fmt_frame is None or not set(FMT_MESSAGE.columns) <= set(fmt_frame.columns):
        return None
    known = {**own, **given}
    meta = {name: known[name] for name in ("UNIT", "MULT", "FMTU") if name in frames and _usable(known.get(name))}
    written = {**layouts, **meta}
    defined: dict[int, set[tuple]] = {}
    layouts_of: dict[str, set[tuple]] = {}
    for type_id, length, name, fmt, columns in zip(*(fmt_frame[c].tolist() for c in FMT_MESSAGE.columns)):
        defined.setdefault(int(type_id), set()).add((name, fmt, columns, int(length)))
        layouts_of.setdefault(name, set()).add((fmt, columns))
    several = sorted(name for name in written if len(layouts_of.get(name, ())) > 1)
    if several:
        raise WriteError(f"{', '.join(several)}: logged with {len(layouts_of[several[0]])} different layouts (logs "
                         f"joined end to end?); a DataFlash log holds one layout per message written here, so the "
                         f"frame's rows cannot all be written; nothing was written")
    for name, fmt in written.items():
        want = (fmt.name, fmt.format, ",".join(fmt.columns), fmt.length)
        if defined.get(fmt.type_id) != {want}:
            how = sorted(defined.get(fmt.type_id, ()))
            warnings.warn(f"the FMT frame does not define {name} (type {fmt.type_id}) as it is written "
                          f"({'defined as ' + repr(how) if how else 'not defined'}); the writer writes its own "
                          f"FMT, UNIT, MULT and FMTU records instead of the frame's", UserWarning, stacklevel=3)
            return None
    return {"FMT": FMT_MESSAGE, **{name: _validated(fmt) for name, fmt in meta.items()}}


def _placed_fmt_rows(fmt_frame: pd.DataFrame, encoded: list[_Encoded]) -> _Encoded:
    """The FMT frame's rows in their order, each where its time puts it but never after the
    first record of the type it defines (it moves just before that record)."""
    rows = _encode_frame(FMT_MESSAGE, fmt_frame)
    first_key = {int(e.fmt.type_id): float(e.key[0]) for e in encoded if len(e.key)}
    key, rank = rows.key.copy(), rows.rank.copy()
    for k, type_id in enumerate(fmt_frame["Type"].tolist()):
        first = first_key.get(int(type_id))
        if first is not None and key[k] >= first:
            key[k], rank[k] = first, -1
    for k in range(len(key) - 2, -1, -1):  # rows keep their order: none may sort after the next one
        if (key[k], rank[k]) > (key[k + 1], rank[k + 1]):
            key[k], rank[k] = key[k + 1], rank[k + 1]
    return _Encoded(fmt=FMT_MESSAGE, records=rows.records, key=key, rank=rank)


# --------------------------------------------------------------------------- layouts
def _usable(fmt: MessageFormat | None) -> bool:
    return fmt is not None and bool(fmt.format)


def _choose_format(name: str, frame: pd.DataFrame, given: Mapping[str, MessageFormat],
                   own: Mapping[str, MessageFormat]) -> MessageFormat:
    for candidates in (given, own):
        fmt = candidates.get(name)
        if _usable(fmt):
            return _validated(fmt)
    standard = STANDARD_FORMATS.get(name)
    if standard is not None and all(_column_available(standard, frame, c) for c in standard.columns):
        logger.debug("%s: written with the standard ArduCopter 4.6 layout", name)
        return standard
    inferred = _validated(_infer_format(name, frame))
    logger.debug("%s: layout %r inferred from the dtypes", name, inferred.format)
    return inferred


def _column_available(fmt: MessageFormat, frame: pd.DataFrame, column: str) -> bool:
    if column in frame.columns:
        return True
    return column == _own_time_label(fmt) and "time_s" in frame.columns


def _time_of(fmt: MessageFormat) -> TimeColumn | None:
    """The column a reader takes this format's records' time from (the one rule, in dfformat)."""
    return time_column(fmt.name, fmt.columns, fmt.format)


def _own_time_label(fmt: MessageFormat) -> str | None:
    timing = _time_of(fmt)
    return None if timing is None else timing.label


def _validated(fmt: MessageFormat) -> MessageFormat:
    name = fmt.name
    try:
        name_bytes = name.encode("ascii")
    except UnicodeEncodeError:
        raise WriteError(f"message name {name!r} is not ASCII") from None
    if not 0 < len(name_bytes) <= NAME_CHARS:
        what = " (a MAVLink message name)" if is_mavlink(name) else ""
        raise WriteError(f"message name {name!r}{what} must have 1 to {NAME_CHARS} characters to be written "
                         f"as DataFlash; nothing was written")
    unknown = sorted(set(fmt.format) - set(STORAGE))
    if unknown:
        raise WriteError(f"{name}: unknown format character(s) {''.join(unknown)!r} in {fmt.format!r}")
    if len(fmt.format) > _MAX_FIELDS:
        raise WriteError(f"{name}: {len(fmt.format)} fields, DataFlash allows at most {_MAX_FIELDS}")
    if len(fmt.columns) != len(fmt.format):
        raise WriteError(f"{name}: format {fmt.format!r} has {len(fmt.format)} fields but "
                         f"{len(fmt.columns)} column labels")
    if len(",".join(fmt.columns).encode("ascii", "replace")) > 64:
        raise WriteError(f"{name}: column labels exceed 64 characters")
    length = 3 + payload_size(fmt.format)
    if length > 255:
        raise WriteError(f"{name}: record length {length} exceeds 255 bytes")
    if fmt.length != length:
        fmt = MessageFormat(name=fmt.name, type_id=fmt.type_id, format=fmt.format, columns=tuple(fmt.columns),
                            length=length, units=fmt.units, multipliers=fmt.multipliers,
                            instance_column=fmt.instance_column)
    return fmt


def _infer_format(name: str, frame: pd.DataFrame) -> MessageFormat:
    columns = [c for c in frame.columns if c != "time_s"]
    chars: list[str] = []
    for column in columns:
        chars.append("Q" if column == "TimeUS" else _infer_char(name, column, frame[column]))
    if "TimeUS" not in columns and "time_s" in frame.columns:
        columns.insert(0, "TimeUS")
        chars.insert(0, "Q")
    return MessageFormat(name=name, type_id=-1, format="".join(chars), columns=tuple(str(c) for c in columns))


def _infer_char(name: str, column: str, series: pd.Series) -> str:
    dtype = series.dtype
    if dtype == np.float32:
        return "f"
    if dtype == np.float16:
        return "g"
    if pd.api.types.is_float_dtype(dtype):
        return "d"
    if pd.api.types.is_bool_dtype(dtype):
        return "B"
    if pd.api.types.is_integer_dtype(dtype):
        return _INT_DTYPES[np.dtype(dtype).name]
    sample = next((v for v in series if v is not None and not (isinstance(v, float) and np.isnan(v))), "")
    if isinstance(sample, (bytes, bytearray)):
        return "Z"
    if isinstance(sample, str) or pd.api.types.is_string_dtype(dtype):
        longest = max((len(str(v).encode("utf-8")) for v in series if isinstance(v, str)), default=0)
        return "N" if longest <= 16 else "Z"
    if np.ndim(sample) == 1 and len(sample) == 32:
        return "a"
    raise WriteError(f"{name}.{column}: cannot infer a DataFlash type for dtype {dtype}")


def _assign_type_ids(layouts: dict[str, MessageFormat], given: Mapping[str, MessageFormat],
                     own: Mapping[str, MessageFormat]) -> dict[str, MessageFormat]:
    """Keep each layout's id when valid and unique; give the others free ids (255 downwards)."""
    taken = {FMT_TYPE}
    for name in GENERATED - {"FMT"}:  # reserve the meta ids the source used
        for table in (given, own):
            fmt = table.get(name)
            if fmt is not None and 0 <= fmt.type_id <= 255:
                taken.add(fmt.type_id)
    result: dict[str, MessageFormat] = {}
    pending: list[str] = []
    for name, fmt in layouts.items():
        if 0 <= fmt.type_id <= 255 and fmt.type_id not in taken:
            taken.add(fmt.type_id)
            result[name] = fmt
        else:
            pending.append(name)
    free = [i for i in range(255, -1, -1) if i not in taken]
    if len(free) < len(pending):
        raise WriteError(f"{len(taken) + len(pending)} message types do not fit 256 DataFlash type ids")
    for name, type_id in zip(pending, free):
        fmt = layouts[name]
        taken.add(type_id)
        result[name] = _with_id(fmt, type_id)
    return {name: result[name] for name in layouts}


def _with_id(fmt: MessageFormat, type_id: int) -> MessageFormat:
    return MessageFormat(name=fmt.name, type_id=type_id, format=fmt.format, columns=fmt.columns,
                         length=fmt.length, units=fmt.units, multipliers=fmt.multipliers,
                         instance_column=fmt.instance_column)


# --------------------------------------------------------------------------- encoding
def _record_dtype(fmt: str) -> np.dtype:
    names = ["_h1", "_h2", "_id"] + [f"f{k}" for k in range(len(fmt))]
    formats = [np.uint8, np.uint8, np.uint8] + [STORAGE[c] for c in fmt]
    return np.dtype({"names": names, "formats": formats})


def _structured(fmt: MessageFormat, n: int) -> np.ndarray:
    rec = np.zeros(n, dtype=_record_dtype(fmt.format))
    rec["_h1"] = HEAD1
    rec["_h2"] = HEAD2
    rec["_id"] = fmt.type_id
    return rec


def _column_values(fmt: MessageFormat, frame: pd.DataFrame, column: str) -> np.ndarray:
    if column in frame.columns:
        return frame[column].to_numpy()
    timing = _time_of(fmt)
    if timing is not None and column == timing.label and "time_s" in frame.columns:
        return np.rint(frame["time_s"].to_numpy(dtype=np.float64) / timing.seconds_per_unit)
    raise WriteError(f"{fmt.name}: frame has no column {column!r} (format wants {', '.join(fmt.columns)})")


def _encode_frame(fmt: MessageFormat, frame: pd.DataFrame, vehicle: str = "copter") -> _Encoded:
    n = len(frame)
    rec = _structured(fmt, n)
    for k, (char, column) in enumerate(zip(fmt.format, fmt.columns)):
        values = _column_values(fmt, frame, column)
        if char == "M" and values.dtype.kind in "OUT":
            values = _mode_numbers(values, vehicle, f"{fmt.name}.{column}")
        rec[f"f{k}"] = _encode_values(values, char, fmt.name, column)
    key, rank = _time_keys(frame, _time_of(fmt))
    return _Encoded(fmt=fmt, records=rec.view(np.uint8).reshape(n, fmt.length), key=key, rank=rank)


def _mode_numbers(values: np.ndarray, vehicle: str, where: str) -> np.ndarray:
    """Mode names (text logs log MODE.Mode as a name) -> mode numbers for ``vehicle``."""
    numbers = []
    for value in values:
        if isinstance(value, str):
            number = mode_number(vehicle, value)
            if number is None:
                raise WriteError(f"{where}: unknown {vehicle} mode name {value!r}")
            numbers.append(number)
        else:
            numbers.append(value)
    return np.asarray(numbers, dtype=np.int64)


def _encode_values(values: np.ndarray, char: str, name: str, column: str) -> np.ndarray:
    where = f"{name}.{column}"
    storage = STORAGE[char]
    if char in STRING_CHARS:
        return _encode_strings(values, storage.itemsize, where)
    if char == "a":
        return _encode_arrays(values, where)
    if char in SCALE:
        floats = _as_float(values, where)
        if not np.all(np.isfinite(floats)):
            raise WriteError(f"{where}: NaN or infinite value cannot be stored in a scaled integer ({char!r}) field")
        divisor = 1 / SCALE[char]  # the divisor pymavlink uses when reading
        stored = np.rint(floats * divisor)
        info = np.iinfo(storage)
        bad = (stored < info.min) | (stored > info.max)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise WriteError(f"{where}: value {float(floats[k])!r} (stored {int(stored[k])}) out of range "
                             f"[{info.min}, {info.max}] for {char!r}")
        return stored.astype(storage)
    if char in "fdg":
        floats = _as_float(values, where)
        if char != "d":
            limit = float(np.finfo(storage).max)
            with np.errstate(invalid="ignore"):
                over = np.isfinite(floats) & (np.abs(floats) > limit)
            if over.any():
                raise WriteError(f"{where}: value {float(floats[over][0])!r} out of range for {char!r} ({storage})")
        return floats.astype(storage)
    if char == "M":  # mode byte: pymavlink reads it signed; accept 0..255 and -128..127
        ints = np.asarray(_as_int(values, where), dtype=np.int64)
        bad = (ints < -128) | (ints > 255)
        if bad.any():
            raise WriteError(f"{where}: value {ints[bad][0]} out of range for a mode byte ('M')")
        return np.where(ints > 127, ints - 256, ints).astype(storage)
    return _checked_int(_as_int(values, where), storage, where)


def _as_float(values: np.ndarray, where: str) -> np.ndarray:
    try:
        return np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise WriteError(f"{where}: values are not numbers ({exc})") from None


def _as_int(values: np.ndarray, where: str) -> np.ndarray:
    if values.dtype.kind in "iub":
        return values
    floats = _as_float(values, where)
    if not np.all(np.isfinite(floats)):
        raise WriteError(f"{where}: NaN or infinite value cannot be stored in an integer field")
    if not np.all(floats == np.rint(floats)):
        bad = float(floats[floats != np.rint(floats)][0])
        raise WriteError(f"{where}: value {bad!r} is not an integer")
    if values.dtype.kind == "O":
        try:  # keep full 64-bit precision for Python ints
            return np.asarray(values, dtype=np.int64)
        except (OverflowError, TypeError, ValueError):
            return np.asarray(values, dtype=np.uint64)
    return floats


def _checked_int(ints: np.ndarray, storage: np.dtype, where: str) -> np.ndarray:
    info = np.iinfo(storage)
    if ints.size:
        if ints.dtype.kind == "f":
            lo, hi = float(ints.min()), float(ints.max())
        else:
            lo, hi = int(ints.min()), int(ints.max())
        if lo < info.min or hi > info.max:
            bad = lo if lo < info.min else hi
            bad = int(bad) if float(bad).is_integer() else bad
            raise WriteError(f"{where}: value {bad} out of range [{info.min}, {info.max}] for {storage}")
    return ints.astype(storage)


def _encode_strings(values: np.ndarray, width: int, where: str) -> np.ndarray:
    """Strings as UTF-8 (Latin-1 when that fits the field and UTF-8 does not); bytes as they are."""
    encoded: list[bytes] = []
    for value in values:
        if isinstance(value, (bytes, bytearray)):
            data = bytes(value)
        elif value is None or (isinstance(value, float) and np.isnan(value)):
            data = b""
        else:
            text = str(value)
            data = text.encode("utf-8", "surrogateescape")
            if len(data) > width:
                try:
                    data = text.encode("latin-1")
                except UnicodeEncodeError:
                    pass
        if len(data) > width:
            raise WriteError(f"{where}: string {value!r} is {len(data)} bytes, the field holds {width}")
        encoded.append(data)
    return np.array(encoded, dtype=f"S{width}") if encoded else np.zeros(0, dtype=f"S{width}")


def _encode_arrays(values: np.ndarray, where: str) -> np.ndarray:
    if len(values) == 0:
        return np.zeros((0, 32), dtype="<i2")
    try:
        matrix = np.array([np.asarray(v) for v in values])
    except ValueError as exc:
        raise WriteError(f"{where}: array values of unequal length ({exc})") from None
    if matrix.ndim != 2 or matrix.shape[1] != 32:
        raise WriteError(f"{where}: 'a' fields hold 32 int16 values, got shape {matrix.shape[1:]}")
    return _checked_int(_as_int(matrix, where), np.dtype("<i2"), where)


# --------------------------------------------------------------------------- time ordering
def _time_keys(frame: pd.DataFrame, timing: TimeColumn | None) -> tuple[np.ndarray, np.ndarray]:
    """Sort key (running max of time_s) and rank (0 own time, 1 inherited) per row; ``timing`` is
    the column a reader will take the rows' own time from."""
    n = len(frame)
    own_column = timing is not None and timing.label in frame.columns and frame[timing.label].dtype.kind in "iuf"
    if "time_s" in frame.columns:
        time_s = frame["time_s"].to_numpy(dtype=np.float64)
    elif own_column:  # frames made by hand may carry only their own time column
        time_s = frame[timing.label].to_numpy(dtype=np.float64) * timing.seconds_per_unit
    else:
        return np.full(n, -np.inf), np.ones(n, dtype=np.int8)
    own = np.zeros(n, dtype=bool)
    if own_column:
        stamp = frame[timing.label].to_numpy(dtype=np.float64)
        own = np.abs(stamp * timing.seconds_per_unit - time_s) <= 1e-9 * np.maximum(1.0, np.abs(time_s))
    rank = np.where(own, 0, 1).astype(np.int8)
    key = np.maximum.accumulate(np.where(np.isnan(time_s), -np.inf, time_s)) if n else time_s
    if n > 1 and rank.min() != rank.max():  # in a run of equal keys the rank may only grow
        group = np.cumsum(np.r_[True, key[1:] != key[:-1]])
        rank = pd.Series(rank).groupby(group).cummax().to_numpy(dtype=np.int8)
    return key, rank


def _first_time_us(encoded: list[_Encoded]) -> int:
    """TimeUS for the UNIT/MULT/FMTU records: the earliest own time of any record (µs)."""
    firsts = [float(e.key[e.rank == 0].min()) for e in encoded if np.any(e.rank == 0)]
    finite = [t for t in firsts if np.isfinite(t)]
    return max(0, int(round(min(finite) * 1e6))) if finite else 0


def _interleave(encoded: list[_Encoded]) -> np.ndarray:
    """All records in time order as one uint8 buffer (see the module docstring)."""
    encoded = [e for e in encoded if len(e.records)]
    if not encoded:
        return np.zeros(0, dtype=np.uint8)
    timed = [e.key[e.rank == 0] for e in encoded]
    timed = [t for t in timed if t.size]
    first_timed = min(float(t.min()) for t in timed) if timed else np.inf
    keys, ranks, types, rows = [], [], [], []
    for index, e in enumerate(encoded):
        key = e.key.copy()
        lead = (e.rank >= 1) & (key < first_timed)
        key[lead] = -np.inf
        keys.append(key)
        ranks.append(e.rank)
        types.append(np.full(len(key), index, dtype=np.int32))
        rows.append(np.arange(len(key), dtype=np.int64))
    key_all = np.concatenate(keys)
    type_all = np.concatenate(types)
    order = np.lexsort((np.concatenate(rows), type_all, np.concatenate(ranks), key_all))
    lengths = np.array([e.records.shape[1] for e in encoded], dtype=np.int64)
    sizes_sorted = lengths[type_all[order]]
    starts_sorted = np.concatenate(([0], np.cumsum(sizes_sorted)[:-1]))
    start_of_record = np.empty_like(starts_sorted)
    start_of_record[order] = starts_sorted
    out = np.empty(int(sizes_sorted.sum()), dtype=np.uint8)
    first = 0
    for e in encoded:
        n = e.records.shape[0]
        _place_records(out, np.ascontiguousarray(e.records), start_of_record[first:first + n])
        first += n
    return out


@njit(cache=True)
def _place_records(out: np.ndarray, records: np.ndarray, starts: np.ndarray) -> None:  # pragma: no cover
    """Copy record ``i`` (a row of ``records``) to ``out[starts[i]:starts[i] + length]``."""
    n, length = records.shape
    for i in range(n):
        base = starts[i]
        for j in range(length):
            out[base + j] = records[i, j]


# --------------------------------------------------------------------------- FMT / units
def _fmt_records(formats: list[MessageFormat]) -> bytes:
    rec = _structured(FMT_MESSAGE, len(formats))
    rec["_id"] = FMT_TYPE
    columns = [",".join(f.columns) for f in formats]
    rec["f0"] = [f.type_id for f in formats]
    rec["f1"] = [f.length for f in formats]
    rec["f2"] = _encode_strings(np.array([f.name for f in formats], dtype=object), 4, "FMT.Name")
    rec["f3"] = _encode_strings(np.array([f.format for f in formats], dtype=object), 16, "FMT.Format")
    rec["f4"] = _encode_strings(np.array(columns, dtype=object), 64, "FMT.Columns")
    return rec.tobytes()


_FREE_ID_CHARS = string.ascii_letters + string.digits + "!$&*+/<=>@^_~"


def _unit_records(layouts: Mapping[str, MessageFormat], source_labels: dict[str, str],
                  source_mults: dict[str, float], given: Mapping[str, MessageFormat],
                  own: Mapping[str, MessageFormat], first_time_us: int) -> list[_Encoded]:
    """UNIT, MULT and FMTU records for every layout with units or multipliers."""
    label_to_id: dict[str, str] = {}
    for table in (UNIT_LABELS, source_labels):  # the log's own ids win
        for ident, label in table.items():
            if ident != "#":
                label_to_id[label] = ident
    label_to_id[""] = "-"
    id_labels = {**UNIT_LABELS, **source_labels}
    id_mults: dict[str, float | None] = {**MULTIPLIER_VALUES, **{k: (None if v == 0 else v)
                                                                 for k, v in source_mults.items()}}
    used_units: dict[str, str] = {}
    used_mults: dict[str, float | None] = {}
    fmtu_rows: list[tuple[int, str, str]] = []
    for name, fmt in layouts.items():
        if not fmt.units and not fmt.multipliers:
            continue
        ids = _standard_ids(name, fmt) or (_unit_ids(fmt, label_to_id, id_labels),
                                           _mult_ids(fmt, id_mults))
        unit_ids, mult_ids = ids
        for ident in unit_ids:
            used_units[ident] = id_labels.get(ident, "")
        for ident in mult_ids:
            used_mults[ident] = id_mults.get(ident)
        fmtu_rows.append((fmt.type_id, unit_ids, mult_ids))
    if not fmtu_rows:
        return []
    layouts_meta = _meta_formats(layouts, given, own)
    stamp = np.full(1, first_time_us, dtype=np.uint64)
    unit_frame = pd.DataFrame({"TimeUS": np.repeat(stamp, len(used_units)),
                               "Id": [ord(c) - 256 if ord(c) > 127 else ord(c) for c in used_units],
                               "Label": list(used_units.values())})
    mult_frame = pd.DataFrame({"TimeUS": np.repeat(stamp, len(used_mults)),
                               "Id": [ord(c) for c in used_mults],
                               "Mult": [0.0 if v is None else float(v) for v in used_mults.values()]})
    fmtu_frame = pd.DataFrame({"TimeUS": np.repeat(stamp, len(fmtu_rows)),
                               "FmtType": [r[0] for r in fmtu_rows],
                               "UnitIds": [r[1] for r in fmtu_rows],
                               "MultIds": [r[2] for r in fmtu_rows]})
    result = []
    for frame, fmt in ((unit_frame, layouts_meta["UNIT"]), (mult_frame, layouts_meta["MULT"]),
                       (fmtu_frame, layouts_meta["FMTU"])):
        enc = _encode_frame(fmt, frame)
        n = len(frame)  # after the leading inherited rows, before everything timed
        result.append(_Encoded(fmt=fmt, records=enc.records, key=np.full(n, -np.inf),
                               rank=np.full(n, 2, dtype=np.int8)))
    return result


def _standard_ids(name: str, fmt: MessageFormat) -> tuple[str, str] | None:
    standard = STANDARD_FORMATS.get(name)
    if standard is None or name not in STANDARD_FMTU:
        return None
    same = (standard.format == fmt.format and standard.columns == tuple(fmt.columns)
            and standard.units == tuple(fmt.units) and standard.multipliers == tuple(fmt.multipliers))
    return STANDARD_FMTU[name] if same else None


def _unit_ids(fmt: MessageFormat, label_to_id: dict[str, str], id_labels: dict[str, str]) -> str:
    ids = []
    for k, column in enumerate(fmt.columns):
        label = fmt.units[k] if k < len(fmt.units) else ""
        if column == fmt.instance_column:
            ids.append("#")
            continue
        label = label or ""
        ident = label_to_id.get(label)
        if ident is None:
            ident = next(c for c in _FREE_ID_CHARS if c not in id_labels)
            id_labels[ident] = label
            label_to_id[label] = ident
        ids.append(ident)
    return "".join(ids)


def _mult_ids(fmt: MessageFormat, id_mults: dict[str, float | None]) -> str:
    ids = []
    for k in range(len(fmt.columns)):
        value = fmt.multipliers[k] if k < len(fmt.multipliers) else None
        ident = _find_mult(value, id_mults)
        if ident is None:
            ident = next(c for c in _FREE_ID_CHARS if c not in id_mults)
            id_mults[ident] = value
        ids.append(ident)
    return "".join(ids)


def _find_mult(value: float | None, id_mults: dict[str, float | None]) -> str | None:
    if value is None or (isinstance(value, float) and np.isnan(value)):
        return "-"
    if value == 1.0:
        return "0" if "0" in id_mults else None
    for ident, known in id_mults.items():
        if known is not None and ident != "?" and abs(known - value) <= 1e-6 * abs(value):
            return ident
    return None


def _meta_formats(layouts: Mapping[str, MessageFormat], given: Mapping[str, MessageFormat],
                  own: Mapping[str, MessageFormat]) -> dict[str, MessageFormat]:
    """UNIT/MULT/FMTU layouts with ids that no written type uses."""
    taken = {FMT_TYPE} | {f.type_id for f in layouts.values()}
    result = {}
    for name in ("UNIT", "MULT", "FMTU"):
        fmt = STANDARD_FORMATS[name]
        wanted = next((t[name].type_id for t in (given, own) if _usable(t.get(name))), fmt.type_id)
        if wanted in taken or not 0 <= wanted <= 255:
            wanted = next(i for i in range(255, -1, -1) if i not in taken)
        taken.add(wanted)
        result[name] = _with_id(fmt, wanted)
    return result
