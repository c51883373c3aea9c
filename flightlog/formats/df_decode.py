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


def _decode_strings(raw: np.ndarray):
    """String column: each distinct byte string decoded once, then mapped back.

    With pyarrow, a pandas ``str`` array made by one arrow ``take`` (pandas would otherwise
    re-infer every element of an object array); without it, an object array of str.
    """
    uniq, inverse = np.unique(raw, return_inverse=True)
    decoded = [_decode_text(v) for v in uniq.tolist()]
    inverse = inverse.reshape(-1)
    if _pa is not None:
        taken = _pa.array(decoded, type=_pa.string()).take(_pa.array(inverse))
        return pd.array(taken, dtype=_STR_DTYPE)
    table = np.empty(len(decoded), dtype=object)
    table[:] = decoded
    return table[inverse]


def _raw_bytes(raw2d: np.ndarray) -> np.ndarray:
    """Object array of the rows' raw bytes (``FILE`` data)."""
    out = np.empty(raw2d.shape[0], dtype=object)
    out[:] = np.ascontiguousarray(raw2d).view(f"V{raw2d.shape[1]}").ravel().tolist()
    return out


def _int16_arrays(raw2d: np.ndarray) -> np.ndarray:
    values = raw2d.view("<i2")
    out = np.empty(values.shape[0], dtype=object)
    for i in range(values.shape[0]):
        out[i] = values[i]
    return out


@dataclass(frozen=True)
class Layout:
    """Where the wanted fields of one definition go in the scatter buffer (see ``scatter_fields``).

    ``pairs`` are (label, field index); field ``j`` of the group's ``n`` records is the run
    ``buffer[start[j] : start[j] + n * sizes[j]]``.
    """

    definition: Definition
    n: int
    pairs: tuple[tuple[str, int], ...]
    src: np.ndarray
    sizes: np.ndarray
    start: np.ndarray
    total: int


ALIGN = 64


def plan_layout(definition: Definition, n: int, base: int, only: set[str] | None = None) -> Layout:
    """Lay out the wanted fields of ``n`` records from byte ``base`` (a multiple of ``ALIGN``).

    Largest items first, so every column starts aligned for its dtype.
    """
    pairs, _ = column_labels(definition)
    if only is not None:
        pairs = [p for p in pairs if p[0] in only]
    field_off, field_size = field_layout(definition.format)
    ks = np.array([k for _, k in pairs], dtype=np.int64)
    sizes = field_size[ks]
    order = np.argsort(-sizes, kind="stable")
    rel = np.zeros(len(ks), dtype=np.int64)
    if len(ks):
        rel[order] = np.concatenate(([0], np.cumsum(sizes[order])[:-1]))
    total = int(sizes.sum()) * n
    total += -total % ALIGN
    return Layout(definition, n, tuple(pairs), field_off[ks], sizes, base + n * rel, total)


def columns_from_buffer(data: np.ndarray, layout: Layout) -> dict[str, np.ndarray]:
    """Column arrays (label -> array) of one group out of the scatter buffer."""
    definition, n = layout.definition, layout.n
    fmt = definition.format
    columns: dict[str, np.ndarray] = {}
    for j, (label, k) in enumerate(layout.pairs):
        char = fmt[k]
        size = int(layout.sizes[j])
        start = int(layout.start[j])
        raw = data[start:start + n * size]
        if char in STRING_CHARS:
            if char == "Z" and definition.name == "FILE":
                columns[label] = _raw_bytes(raw.reshape(n, size))
            else:
                columns[label] = _decode_strings(raw.view(STORAGE[char]))
        elif char == "a":
            columns[label] = _int16_arrays(raw.reshape(n, size))
        elif char in SCALE:
            # one pass: cast to float64, then divide (exactly pymavlink's value / (1 / scale))
            columns[label] = np.divide(raw.view(STORAGE[char]), 1 / SCALE[char], dtype=np.float64)
        else:
            columns[label] = raw.view(STORAGE[char])
    return columns

