"""Turn the records of one DataFlash definition into column arrays, valued as pymavlink does.

Values follow pymavlink 2.4.50 ``DFMessage.__getattr__``: integers as stored (``M`` signed
int8), ``f``/``g`` as stored (float32 / float16 values are exact in float32), ``d`` float64,
scaled characters ``c C e E L`` as ``raw / (1 / scale)`` in float64, strings decoded UTF-8
(falling back to ISO-8859-1) and *then* cut at the first NUL, ``FILE``'s ``Z`` column as the raw
64 bytes, ``a`` as an int16 array of 32 per row.

Columns come out as blocks (:class:`Columns`): back-to-back fields of one storage dtype form
one 2-D block (a strided view of the copied rows, or one float64 array when scaled), so a frame
is built from a few ready blocks instead of column by column. The numpy columns
(:meth:`Columns.table`) need no pandas; the DataFrame (:meth:`Columns.frame`) imports it, when
a user first asks for the frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import functools

import numpy as np

from flightlog.formats.df_meta import Definition
from flightlog.formats.df_walk import distinct_rows
from flightlog.formats.dfformat import SCALE, STORAGE, STRING_CHARS
from flightlog.table import Table


@functools.lru_cache(maxsize=1)
def _pandas():
    """(pandas, pyarrow or None, the str dtype or None, the block constructor or None, the
    labels' Index dtype), imported on first use: only building a DataFrame needs them."""
    import pandas as pd

    try:  # pandas' own string storage when available
        import pyarrow as pa
    except ImportError:  # pragma: no cover - pyarrow is installed with the test extras
        pa = None
    str_dtype = pd.StringDtype("pyarrow", na_value=np.nan) if pa is not None else None
    try:  # pandas >= 3: a DataFrame from ready blocks, without per-column checks
        from pandas.api.internals import create_dataframe_from_blocks as from_blocks
    except ImportError:  # pragma: no cover - older pandas builds frames from a dict
        from_blocks = None
    if pa is None:  # pragma: no cover - object columns of str: let pandas infer their dtype
        from_blocks = None
    # dtype pandas gives an Index of column labels (str with pandas >= 3, else object)
    return pd, pa, str_dtype, from_blocks, pd.Index(["TimeUS"]).dtype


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


class Strings:
    """A string column: its distinct values (in order of first occurrence) and each row's code."""

    __slots__ = ("distinct", "codes", "_values")

    def __init__(self, distinct: list[str], codes: np.ndarray):
        self.distinct = distinct
        self.codes = codes
        self._values = None

    @property
    def values(self) -> np.ndarray:
        """Object array of ``str``, one per row."""
        if self._values is None:
            table = np.empty(len(self.distinct), dtype=object)
            table[:] = self.distinct
            self._values = table[self.codes]
        return self._values

    def pandas(self):
        """With pyarrow, a pandas ``str`` array made by one arrow ``take`` (pandas would otherwise
        re-infer every element of an object array); without it, the object array of str."""
        _, pa, str_dtype, _, _ = _pandas()
        if pa is None:  # pragma: no cover
            return self.values
        pd = _pandas()[0]
        taken = pa.array(self.distinct, type=pa.string()).take(pa.array(self.codes))
        return pd.array(taken, dtype=str_dtype)


def _decode_strings(field: np.ndarray, raw: np.ndarray) -> Strings:
    """String column: each distinct byte string decoded once, then mapped back.

    ``field`` is the (strided) ``S<w>`` column, ``raw`` the same bytes as a 2-D uint8 view.
    """
    codes, firsts = distinct_rows(raw)
    return Strings([_decode_text(v) for v in field[firsts].tolist()], codes)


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


#: what a run of fields turns into (see :class:`Run`)
PLAIN, SCALED, STRING, RAW, ARRAY = "plain", "scaled", "string", "raw", "array"


class Run(NamedTuple):
    """Consecutive fields of a record that become one pandas block.

    ``PLAIN`` and ``SCALED`` runs are back-to-back fields of one storage dtype (and scale):
    their rows are viewed as a 2-D array at once. Every other kind is a single field. ``at``
    and ``width`` locate the run's bytes in a row.
    """

    kind: str
    labels: tuple[str, ...]
    at: int
    width: int
    dtype: np.dtype
    scale: float | None


@dataclass(frozen=True)
class RecordPlan:
    """Which payload bytes of one definition's records are copied, and how they read as columns.

    Every record contributes the ``size`` payload bytes from ``src`` as one row; ``runs`` say
    where in a row the columns are and how they are valued, ``pairs`` (label, field index) name
    them in record order, ``notes`` are :func:`column_labels`' notes.
    """

    definition: Definition
    pairs: tuple[tuple[str, int], ...]
    src: int
    size: int
    runs: tuple[Run, ...]
    notes: tuple[str, ...] = ()

    @property
    def scaled_columns(self) -> int:
        """How many float64 columns the scaled runs make."""
        return sum(len(run.labels) for run in self.runs if run.kind == SCALED)


def _group_runs(definition: Definition, pairs, field_off, src: int) -> tuple[Run, ...]:
    """Cut ``pairs`` into :class:`Run` s (offsets relative to ``src``)."""
    fmt = definition.format
    runs: list[Run] = []
    for label, k in pairs:
        char = fmt[k]
        kind, dtype, scale, at = _kind(definition, char), STORAGE[char], SCALE.get(char), int(field_off[k]) - src
        if runs and kind in (PLAIN, SCALED):
            last = runs[-1]
            if last.kind == kind and last.dtype == dtype and last.scale == scale and last.at + last.width == at:
                runs[-1] = last._replace(labels=last.labels + (label,), width=last.width + dtype.itemsize)
                continue
        runs.append(Run(kind, (label,), at, dtype.itemsize, dtype, scale))
    return tuple(runs)


def plan_record(definition: Definition, only: set[str] | None = None) -> RecordPlan:
    """All fields of ``definition`` (the whole payload), or just the labels in ``only``."""
    pairs, notes = column_labels(definition)
    field_off, field_size = field_layout(definition.format)
    if only is None:
        src, size = 0, int(field_size.sum())
    else:
        pairs = [p for p in pairs if p[0] in only]
        if not pairs:
            return RecordPlan(definition, (), 0, 0, (), tuple(notes))
        src = int(min(field_off[k] for _, k in pairs))
        size = int(max(field_off[k] + field_size[k] for _, k in pairs)) - src
    return RecordPlan(definition, tuple(pairs), src, size, _group_runs(definition, pairs, field_off, src),
                      tuple(notes))


def _kind(definition: Definition, char: str) -> str:
    """What the field of format character ``char`` becomes (:data:`PLAIN` ... :data:`ARRAY`)."""
    if char in STRING_CHARS:
        return RAW if char == "Z" and definition.name == "FILE" else STRING
    if char == "a":
        return ARRAY
    return SCALED if char in SCALE else PLAIN


class Columns:
    """Decoded columns of ``n`` rows, held as the blocks of their DataFrame.

    A block is a 2-D ``(columns, rows)`` numpy array (views of the copied rows where no value
    changes) or a 1-D pandas extension array (one column), with the positions it fills.
    """

    def __init__(self, n: int):
        self.n = n
        self.labels: list[str] = []
        self.blocks: list[tuple[object, np.ndarray]] = []
        self._where: dict[str, tuple[int, int]] = {}
        self._replaced: dict[str, np.ndarray] = {}

    def __contains__(self, label: str) -> bool:
        return label in self._where

    def add(self, labels, values) -> None:
        """Append ``values`` (2-D numpy array with one row per label, or a 1-D array for one)."""
        if isinstance(values, np.ndarray) and values.ndim == 1:
            values = values.reshape(1, -1)
        start = len(self.labels)
        for i, label in enumerate(labels):
            self._where[label] = (len(self.blocks), i)
        self.labels.extend(labels)
        self.blocks.append((values, np.arange(start, start + len(labels))))

    def set(self, label: str, values: np.ndarray) -> None:
        """As ``dict[label] = values``: a new last column, or new values for an existing one."""
        if label in self._where:
            self._replaced[label] = values
        else:
            self.add((label,), values)

    def __getitem__(self, label: str):
        """Column ``label`` as numpy (strings: an object array of str)."""
        if label in self._replaced:
            return self._replaced[label]
        b, i = self._where[label]
        values = self.blocks[b][0]
        return values.values if isinstance(values, Strings) else values[i]

    def table(self) -> Table:
        """These columns as numpy arrays (what the frame's ``to_numpy()`` gives per column)."""
        return Table({label: self[label] for label in self.labels}, self.n)

    def _pandas_column(self, label: str):
        if label in self._replaced:
            return self._replaced[label]
        b, i = self._where[label]
        values = self.blocks[b][0]
        return values.pandas() if isinstance(values, Strings) else values[i]

    def frame(self):
        """The DataFrame of these columns (no copy), built from the blocks directly."""
        pd, _, _, from_blocks, label_dtype = _pandas()
        if from_blocks is None or self._replaced:
            return pd.DataFrame({label: self._pandas_column(label) for label in self.labels}, copy=False)
        blocks = [(v.pandas() if isinstance(v, Strings) else v, p) for v, p in self.blocks]
        return from_blocks(blocks, pd.RangeIndex(self.n), pd.Index(self.labels, dtype=label_dtype))


def _run_values(raw_rows: np.ndarray, run: Run, scaled: np.ndarray):
    """The block of one run: ``raw_rows`` is the ``(n, size)`` uint8 array of the rows;
    ``scaled`` the float64 ``(columns, n)`` output of a scaled run."""
    raw = raw_rows[:, run.at:run.at + run.width]
    if run.kind == STRING:
        return _decode_strings(raw.view(run.dtype)[:, 0], raw)
    if run.kind == RAW:
        return _raw_bytes(raw.view(run.dtype)[:, 0]).reshape(1, -1)
    if run.kind == ARRAY:
        return _int16_arrays(raw.view(run.dtype.base)).reshape(1, -1)  # int16, 32 per row
    values = raw.view(run.dtype).T  # (columns, rows), strided
    if run.kind == PLAIN:
        return values
    # one pass: cast to float64, then divide (exactly pymavlink's value / (1 / scale))
    return np.divide(values, 1 / run.scale, out=scaled, dtype=np.float64)


def columns_from_rows(data: np.ndarray, plan: RecordPlan, base: int, n: int) -> Columns:
    """The columns of ``n`` rows copied to ``data[base:]`` by ``plan``.

    Unscaled numbers are strided views of the rows (no copy); scaled ones become float64 (one
    allocation for all of them), strings are decoded.
    """
    columns = Columns(n)
    if not plan.runs:
        return columns
    # not one buffer for every group's scaled values: a fresh large buffer per read costs
    # thousands of page faults, while the group-sized ones are recycled by malloc
    scaled = np.empty(plan.scaled_columns * n, dtype=np.float64)
    raw_rows = data[base:base + n * plan.size].reshape(n, plan.size)
    used = 0
    for run in plan.runs:
        m = len(run.labels) if run.kind == SCALED else 0
        out = scaled[used * n:(used + m) * n].reshape(m, n)
        used += m
        columns.add(run.labels, _run_values(raw_rows, run, out))
    return columns
