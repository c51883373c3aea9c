"""DataFlash message definitions: FMT records, and the FMTU / UNIT / MULT metadata.

Names, format strings and column labels of FMT records are decoded as pymavlink's ``null_term``
does (UTF-8 with backslash escapes, then cut at the first NUL; labels split on ``,``).
:func:`with_units` is the one join of FMTU with UNIT and MULT that the binary and the text
reader share; :func:`unit_tables` reads the UNIT and MULT frames (the writer uses it too).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np

from flightlog.formats.df_walk import take
from flightlog.formats.dfformat import FMT_COLUMNS, FMT_FORMAT, FMT_LENGTH, FMT_TYPE, STORAGE
from flightlog.log import MessageFormat

#: record dtype of an FMT payload (``tolist`` reads the text fields as bytes without trailing NULs)
FMT_PAYLOAD = np.dtype({"names": list(FMT_COLUMNS), "formats": ["u1", "u1", "S4", "S16", "S64"]})


def null_term(raw: bytes) -> str:
    """pymavlink's ``null_term``: decode (backslash-escaping bad bytes), cut at the first NUL."""
    text = raw.decode(errors="backslashreplace")
    cut = text.find("\0")
    return text if cut < 0 else text[:cut]


@dataclass(frozen=True)
class Definition:
    """One message definition as an FMT record gives it.

    Attributes
    ----------
    type_id : int
        Type number being defined.
    name, format : str
        Message name and format characters.
    columns : tuple of str
        Labels as written (``columns.split(",")``; empty tuple for no labels).
    length : int
        Declared record length in bytes, header included.
    problem : str
        Empty when records of this definition can be decoded; otherwise why not.
    """

    type_id: int
    name: str
    format: str
    columns: tuple[str, ...]
    length: int
    problem: str = ""

    @property
    def usable(self) -> bool:
        return not self.problem


def definition_problem(type_id: int, length: int, fmt: str) -> str:
    """Why records with this FMT cannot be decoded ('' when they can).

    Must agree with the walk's ``format_length`` (``_dfwalk.c``) (which decides the same on raw bytes).
    """
    bad = sorted({c for c in fmt if c not in STORAGE})
    if bad:
        return f"unsupported format character(s) {''.join(bad)!r} in format {fmt!r}"
    size = sum(STORAGE[c].itemsize for c in fmt)
    if size + 3 != length:
        return f"declared length {length} does not match format {fmt!r} ({size + 3} bytes)"
    if type_id == FMT_TYPE and (fmt != FMT_FORMAT or length != FMT_LENGTH):
        return f"redefines FMT itself as {fmt!r}/{length} (kept the standard FMT)"
    return ""


def parse_fmt_records(buf: np.ndarray, offsets: np.ndarray) -> list[Definition]:
    """The definitions given by the FMT records at ``offsets`` (each a full 89-byte record)."""
    distinct, codes = distinct_fmt_records(buf, offsets)
    return [distinct[i] for i in codes.tolist()]


def distinct_fmt_records(buf: np.ndarray, offsets: np.ndarray) -> tuple[list[Definition], np.ndarray]:
    """The definitions of the distinct FMT payloads at ``offsets``, and which one each record has.

    Logs repeat identical FMT records (one set per log start): each distinct one is decoded
    once. Returns ``(definitions, codes)``: record ``i`` defines ``definitions[codes[i]]``.
    """
    if len(offsets) == 0:
        return [], np.zeros(0, dtype=np.intp)
    payloads = take(buf, np.asarray(offsets, dtype=np.int64) + 3, FMT_LENGTH - 3)  # guarded: buf may be a map
    distinct, inverse = np.unique(payloads.view(f"V{FMT_LENGTH - 3}").ravel(), return_inverse=True)
    rows = distinct.view(np.uint8).reshape(len(distinct), FMT_LENGTH - 3).view(FMT_PAYLOAD).ravel()
    parsed: list[Definition] = []
    # field by field as lists (bytes fields lose trailing NULs, which null_term cuts anyway)
    for type_id, length, raw_name, raw_fmt, raw_labels in zip(*(rows[f].tolist() for f in FMT_COLUMNS)):
        fmt = null_term(raw_fmt)
        labels = null_term(raw_labels).split(",")
        columns = () if labels == [""] else tuple(labels)
        parsed.append(Definition(type_id, null_term(raw_name), fmt, columns, length,
                                 definition_problem(type_id, length, fmt)))
    return parsed, inverse.reshape(-1)


FMT_DEFINITION = Definition(FMT_TYPE, "FMT", FMT_FORMAT, FMT_COLUMNS, FMT_LENGTH)


def round_multiplier(value: float) -> float:
    """MULT values are float32 stored as double: keep 7 significant digits like pymavlink."""
    return float("%.7g" % value)


def column_units(unit_ids: str, n_columns: int, unit_labels: dict[str, str]) -> tuple[str, ...]:
    """Unit label per column from FMTU UnitIds ('' where the id is unknown or missing)."""
    return tuple(unit_labels.get(unit_ids[k], "") if k < len(unit_ids) else "" for k in range(n_columns))


def column_multipliers(mult_ids: str, n_columns: int, mult_values: dict[str, float]) -> tuple[float | None, ...]:
    """FMTU multiplier per column.

    ``'-'`` (no multiplier) and ``'?'`` (ArduPilot: "unknown, not yet specified") give ``None``:
    applying a made-up 1.0 to the raw value of a scaled field (``c``, ``e`` ...) would yield
    wrong SI values. Ids the log's MULT records do not define give ``None`` too.
    """
    out: list[float | None] = []
    for k in range(n_columns):
        ident = mult_ids[k] if k < len(mult_ids) else "-"
        if ident in ("-", "?"):
            out.append(None)
        else:
            out.append(mult_values.get(ident))
    return tuple(out)


def instance_column(unit_ids: str, columns: tuple[str, ...]) -> str | None:
    """The column at the first ``#`` of UnitIds (pymavlink honours only that one)."""
    k = unit_ids.find("#")
    if 0 <= k < len(columns):
        return columns[k]
    return None


def _id_char(value: object) -> str | None:
    """A UNIT / MULT id as its character: a one-character string as it is, a byte (stored as
    int8 ``b``, so -128..255) as ``chr(value & 0xFF)``; None for anything else (damage)."""
    if isinstance(value, str):
        return value if len(value) == 1 else None
    number = _integer(value)
    if number is None or not -128 <= number <= 255:
        return None
    return chr(number & 0xFF)


def _integer(value: object) -> int | None:
    """``value`` as an int when it is an integral number (text logs may give 45.0), else None."""
    if isinstance(value, (bool, np.bool_)):
        return None
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)) and math.isfinite(value) and float(value).is_integer():
        return int(value)
    return None


def unit_tables(frames: Mapping) -> tuple[dict[str, str], dict[str, float]]:
    """UNIT id -> label and MULT id -> multiplier (finite, as logged) from a log's frames.

    Rows whose id is no character, whose label is no string or whose multiplier is not a finite
    number are damage and are left out; a later row for the same id wins.
    """
    labels: dict[str, str] = {}
    mults: dict[str, float] = {}
    unit = frames.get("UNIT")
    if unit is not None and {"Id", "Label"} <= set(unit.columns):
        for ident, label in zip(unit["Id"].tolist(), unit["Label"].tolist()):
            char = _id_char(ident)
            if char is not None and isinstance(label, str):
                labels[char] = label
    mult = frames.get("MULT")
    if mult is not None and {"Id", "Mult"} <= set(mult.columns):
        for ident, value in zip(mult["Id"].tolist(), mult["Mult"].tolist()):
            char = _id_char(ident)
            if (char is not None and isinstance(value, (int, float, np.number))
                    and not isinstance(value, bool) and math.isfinite(value)):
                mults[char] = float(value)
    return labels, mults


def _fmtu_ids(frames: Mapping) -> dict[int, tuple[str, str]]:
    """Type id -> (UnitIds, MultIds) of the last usable FMTU row for that type."""
    fmtu = frames.get("FMTU")
    if fmtu is None or not {"FmtType", "UnitIds"} <= set(fmtu.columns):
        return {}
    mult_ids = fmtu["MultIds"].tolist() if "MultIds" in fmtu.columns else [""] * len(fmtu)
    types = fmtu["FmtType"]
    # a binary log's FmtType is uint8: every value is a type id (the per-value check is for text)
    type_ids = types.tolist() if types.dtype.kind in "iu" else [_integer(v) for v in types.tolist()]
    out: dict[int, tuple[str, str]] = {}
    for number, units, mults in zip(type_ids, fmtu["UnitIds"].tolist(), mult_ids):
        if number is not None and isinstance(units, str):
            out[number] = (units, mults if isinstance(mults, str) else "")
    return out


def with_units(formats: Mapping[str, MessageFormat], frames: Mapping) -> dict[str, MessageFormat]:
    """``formats`` with units, multipliers and instance column filled from the log's FMTU rows
    (UnitIds / MultIds per column, looked up in UNIT and MULT; multipliers rounded as pymavlink
    does). Formats of types without an FMTU row are returned unchanged."""
    labels, raw_mults = unit_tables(frames)
    mults = {ident: round_multiplier(value) for ident, value in raw_mults.items()}
    ids = _fmtu_ids(frames)
    out: dict[str, MessageFormat] = {}
    for name, fmt in formats.items():
        found = ids.get(fmt.type_id)
        if found is None:
            out[name] = fmt
            continue
        unit_ids, mult_ids = found
        n = len(fmt.columns)
        out[name] = replace(fmt, units=column_units(unit_ids, n, labels),
                            multipliers=column_multipliers(mult_ids, n, mults),
                            instance_column=instance_column(unit_ids, fmt.columns))
    return out
