"""Turn the records of one DataFlash definition into column arrays, valued as pymavlink does.

Values follow pymavlink 2.4.50 ``DFMessage.__getattr__``: integers as stored (``M`` signed
int8), ``f``/``g`` as stored (float32 / float16 values are exact in float32), ``d`` float64,
scaled characters ``c C e E L`` as ``raw / (1 / scale)`` in float64, strings decoded UTF-8
(falling back to ISO-8859-1) and *then* cut at the first NUL, ``FILE``'s ``Z`` column as the raw
64 bytes, ``a`` as an int16 array of 32 per row.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

try:  # pandas' own string storage when available
    import pyarrow as _pa
except ImportError:  # pragma: no cover - pyarrow is installed with the test extras
    _pa = None

from flightlog.formats.df_meta import Definition
from flightlog.formats.df_walk import distinct_rows
from flightlog.formats.dfformat import SCALE, STORAGE, STRING_CHARS

_STR_DTYPE = pd.StringDtype("pyarrow", na_value=np.nan) if _pa is not None else None


def field_layout(fmt: str) -> tuple[np.ndarray, np.ndarray]:
    """Byte offset and size in the payload of every field of format ``fmt``."""
    sizes = np.array([STORAGE[c].itemsize for c in fmt], dtype=np.int64)
    offsets = np.zeros(len(fmt), dtype=np.int64)
    if len(fmt) > 1:
        offsets[1:] = np.cumsum(sizes)[:-1]
    return offsets, sizes


def column_labels(definition: Definition) -> tuple[list[tuple[str, int]], list[str]]:
    """(label, field index) pairs in record order, plus notes about labels that do not fit.

    pymavlink maps a label to the *last* field carrying it; earlier duplicates and fields
    without a label get positional names ``_k`` so no stored value is dropped.
    """
    fmt, labels = definition.format, definition.columns
    notes: list[str] = []
    last_index: dict[str, int] = {}
    for k, label in enumerate(labels[: len(fmt)]):
        last_index[label] = k
    pairs: list[tuple[str, int]] = []
    for k in range(len(fmt)):
        label = labels[k] if k < len(labels) else ""
        if not label or last_index.get(label) != k:
            pairs.append((f"_{k}", k))
        else:
            pairs.append((label, k))
    if len(labels) > len(fmt):
        notes.append(f"{len(labels)} column labels for {len(fmt)} fields; labels "
                     f"{', '.join(labels[len(fmt):])} have no value")
    unnamed = [p[0] for p in pairs if p[0].startswith("_") and (p[1] >= len(labels) or labels[p[1]] != p[0])]
    if unnamed:
        notes.append(f"fields without a (unique) label kept as {', '.join(unnamed)}")
    return pairs, notes


def _decode_text(value: bytes) -> str:
    """pymavlink: UTF-8, else ISO-8859-1, of all the bytes; *then* cut at the first NUL."""
    try:
        text = value.decode("utf-8")
    except UnicodeDecodeError:
        text = value.decode("ISO-8859-1")
    cut = text.find("\0")
    return text if cut < 0 else text[:cut]


def _decode_strings(field: np.ndarray, raw: np.ndarray):
    """String column: each distinct byte string decoded once, then mapped back.

    ``field`` is the (strided) ``S<w>`` column, ``raw`` the same bytes as a 2-D uint8 view.
    With pyarrow, a pandas ``str`` array made by one arrow ``take`` (pandas would otherwise
    re-infer every element of an object array); without it, an object array of str.
    """
    codes, firsts = distinct_rows(raw)
    decoded = [_decode_text(v) for v in field[firsts].tolist()]
    if _pa is not None:
        taken = _pa.array(decoded, type=_pa.string()).take(_pa.array(codes))
        return pd.array(taken, dtype=_STR_DTYPE)
    table = np.empty(len(decoded), dtype=object)
    table[:] = decoded
    return table[codes]


def _raw_bytes(raw: np.ndarray) -> np.ndarray:
    """Object array of the rows' raw bytes, NULs kept (``FILE`` data)."""
    out = np.empty(raw.shape[0], dtype=object)
    out[:] = np.ascontiguousarray(raw).view(f"V{raw.dtype.itemsize}").tolist()
    return out


def _int16_arrays(values: np.ndarray) -> np.ndarray:
    out = np.empty(values.shape[0], dtype=object)
    for i in range(values.shape[0]):
        out[i] = values[i]
    return out


@dataclass(frozen=True)
class RecordPlan:
    """Which payload bytes of one definition's records are copied, and how they read as columns.

    Every record contributes the ``size`` payload bytes from ``src`` as one row; ``row_dtype``
    (itemsize ``size``, field ``f<k>`` for format field ``k``) views those rows, and ``pairs``
    (label, field index) name the columns.
    """

    definition: Definition
    pairs: tuple[tuple[str, int], ...]
    src: int
    size: int
    row_dtype: np.dtype


def plan_record(definition: Definition, only: set[str] | None = None) -> RecordPlan:
    """All fields of ``definition`` (the whole payload), or just the labels in ``only``."""
    pairs, _ = column_labels(definition)
    fmt = definition.format
    field_off, field_size = field_layout(fmt)
    if only is None:
        src, size = 0, int(field_size.sum())
    else:
        pairs = [p for p in pairs if p[0] in only]
        if not pairs:
            return RecordPlan(definition, (), 0, 0, np.dtype([]))
        src = int(min(field_off[k] for _, k in pairs))
        size = int(max(field_off[k] + field_size[k] for _, k in pairs)) - src
    row_dtype = np.dtype({"names": [f"f{k}" for _, k in pairs],
                          "formats": [STORAGE[fmt[k]] for _, k in pairs],
                          "offsets": [int(field_off[k]) - src for _, k in pairs],
                          "itemsize": size})
    return RecordPlan(definition, tuple(pairs), src, size, row_dtype)


def columns_from_rows(data: np.ndarray, plan: RecordPlan, base: int, n: int) -> dict[str, np.ndarray]:
    """Column arrays (label -> array) of ``n`` rows copied to ``data[base:]`` by ``plan``.

    Unscaled numbers are strided views of the rows (no copy); scaled ones become float64,
    strings are decoded.
    """
    definition = plan.definition
    fmt = definition.format
    columns: dict[str, np.ndarray] = {}
    if not plan.pairs:
        return columns
    raw_rows = data[base:base + n * plan.size].reshape(n, plan.size)
    rows = raw_rows.view(plan.row_dtype)[:, 0]
    for label, k in plan.pairs:
        char = fmt[k]
        field = rows[f"f{k}"]
        if char in STRING_CHARS:
            if char == "Z" and definition.name == "FILE":
                columns[label] = _raw_bytes(field)
            else:
                at = plan.row_dtype.fields[f"f{k}"][1]
                columns[label] = _decode_strings(field, raw_rows[:, at:at + field.dtype.itemsize])
        elif char == "a":
            columns[label] = _int16_arrays(field)
        elif char in SCALE:
            # one pass: cast to float64, then divide (exactly pymavlink's value / (1 / scale))
            columns[label] = np.divide(field, 1 / SCALE[char], dtype=np.float64)
        else:
            columns[label] = field
    return columns
