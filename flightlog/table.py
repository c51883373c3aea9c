"""Message columns as numpy arrays, and DataFrames built only when asked for.

A read log holds each message's columns as numpy arrays (:class:`Table`). The analysis that
every command runs (the model, time gaps, segmentation, data sufficiency, the summary) reads
those arrays; it never needs pandas. ``FlightLog.messages[name]`` is still a pandas DataFrame
for users: :class:`Messages` is a read-only mapping that builds each frame on first access, with
exactly the values, dtypes and index the reader always gave (its ``builder``), and keeps it.
Importing this module imports numpy only.

Values of a table column are what ``frame[column].to_numpy()`` of the message's DataFrame gives:
numbers as numpy arrays of their dtype, strings as object arrays of ``str`` (NaN where a row has
none). Arrays may be read-only views of the reader's buffers: never write into them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable, Iterator, Mapping

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd


class Table:
    """The columns of one message: labels in column order, one numpy array of ``len(table)``
    values per label.

    ``table[label]`` is the column's array, ``label in table``, ``table.columns``,
    ``len(table)``; :meth:`take` selects rows.
    """

    __slots__ = ("_columns", "_n", "_source")

    def __init__(self, columns: Mapping[str, np.ndarray], n: int | None = None):
        self._columns = dict(columns)
        self._n = int(n) if n is not None else (len(next(iter(self._columns.values()))) if self._columns else 0)
        self._source = None

    @classmethod
    def from_frame(cls, frame: "pd.DataFrame") -> "Table":
        """The table of a DataFrame's columns (each converted on first use)."""
        table = cls({}, len(frame))
        table._source = frame
        table._columns = dict.fromkeys(frame.columns)
        return table

    @classmethod
    def from_builder(cls, labels, n: int, builder: Callable[[], "pd.DataFrame"]) -> "Table":
        """The table of the frame ``builder()`` will give (labels ``labels``, ``n`` rows),
        built only when a column is first read."""
        table = cls({}, n)
        table._source = builder
        table._columns = dict.fromkeys(labels)
        return table

    @classmethod
    def like_frame(cls, columns: Mapping[str, np.ndarray], n: int) -> "Table":
        """The table of ``pd.DataFrame(columns)`` without building it: each array as
        :func:`as_frame_column` says its frame column's ``to_numpy()`` comes out."""
        return cls({label: as_frame_column(values) for label, values in columns.items()}, n)

    # ----------------------------------------------------------------- access
    @property
    def columns(self) -> tuple[str, ...]:
        return tuple(self._columns)

    def __len__(self) -> int:
        return self._n

    def __contains__(self, label: object) -> bool:
        return label in self._columns

    def __getitem__(self, label: str) -> np.ndarray:
        values = self._columns[label]
        if values is None:  # from a frame: converted now
            if callable(self._source):
                self._source = self._source()
            values = self._source[label].to_numpy()
            self._columns[label] = values
        return values

    def get(self, label: str, default=None):
        return self[label] if label in self._columns else default

    def numbers(self, label: str) -> np.ndarray:
        """Column ``label`` as float64 (a copy where the dtype differs)."""
        return np.asarray(self[label], dtype=np.float64)

    def has(self, *labels: str) -> bool:
        """Rows and every label given."""
        return self._n > 0 and all(label in self._columns for label in labels)

    # ----------------------------------------------------------------- new tables
    def take(self, rows: np.ndarray) -> "Table":
        """The rows selected by a boolean mask or by positions, in that order."""
        rows = np.asarray(rows)
        n = int(rows.sum()) if rows.dtype == np.bool_ else int(rows.size)
        return Table({label: self[label][rows] for label in self._columns}, n)

    def with_column(self, label: str, values: np.ndarray) -> "Table":
        """A table with ``label`` set to ``values`` (added last when new)."""
        columns = {c: self[c] for c in self._columns}
        columns[label] = values
        return Table(columns, self._n)

    def __repr__(self) -> str:
        return f"Table({self._n} rows: {', '.join(self._columns)})"


def as_frame_column(values) -> np.ndarray:
    """What ``frame[label].to_numpy()`` gives for a column a DataFrame was given as ``values``.

    pandas keeps numeric, bool and object arrays of anything but text as they are, and stores
    text (an object array of ``str`` with missing values, a numpy ``U`` array) as its ``str``
    dtype, which ``to_numpy()`` gives back as an object array of ``str`` with NaN where a value
    is missing. ``tests/test_table.py`` holds this to pandas on every real log.
    """
    values = np.asarray(values)
    if values.dtype.kind == "U":
        return values.astype(object)
    if values.dtype.kind != "O" or values.size == 0:
        return values
    first = values[0]
    if not (isinstance(first, str) or first is None or (isinstance(first, float) and first != first)):
        return values  # a value that is neither text nor missing: never text (arrays, bytes, numbers)
    items = values.tolist()
    kinds = set(map(type, items))  # one pass at C speed; the per-value test below is rare
    text = {k for k in kinds if issubclass(k, str)}
    if not text or kinds == text:  # no text (kept as is), or text only (no value missing)
        return values
    if kinds - text - {float, type(None)}:  # text mixed with other values: kept as is
        return values
    missing = [v is None or (isinstance(v, float) and v != v) for v in items]
    if not all(m or isinstance(v, str) for v, m in zip(items, missing)):  # a number among the text
        return values
    out = values.copy()
    out[np.array(missing)] = np.nan
    return out


def coerce_float(values) -> np.ndarray:
    """A column as float64 the way ``pd.to_numeric(column, errors="coerce")`` values it: numbers
    (and bools) as they are; in a column of text or mixed values, text spelling a decimal number
    parsed and anything else NaN."""
    values = np.asarray(values)
    if values.dtype.kind in "iufb":
        return values.astype(np.float64)
    return np.array([_number(v) for v in values.tolist()], dtype=np.float64)


def _number(value) -> float:
    if isinstance(value, (bool, np.bool_)):
        return float(value)
    if isinstance(value, (int, float, np.integer, np.floating)):
        return float(value)
    if isinstance(value, str) and "_" not in value:
        try:
            return float(value)
        except ValueError:
            return float("nan")
    return float("nan")


class Messages(Mapping):
    """``name -> DataFrame``, each frame built on first access from its builder; and
    ``name -> Table`` (:meth:`table`, :attr:`tables`) without pandas.

    Parameters
    ----------
    tables : dict of str to Table
        The columns of every message, in message order.
    builders : dict of str to callable
        ``builders[name]()`` returns the message's DataFrame (called at most once).
    """

    def __init__(self, tables: Mapping[str, Table], builders: Mapping[str, Callable[[], "pd.DataFrame"]]):
        self._tables = dict(tables)
        self._builders = dict(builders)
        self._frames: dict[str, "pd.DataFrame"] = {}

    @classmethod
    def of(cls, frames: Mapping[str, "pd.DataFrame"]) -> "Messages":
        """Ready DataFrames (a :class:`Messages` is returned as it is)."""
        if isinstance(frames, Messages):
            return frames
        out = cls({name: Table.from_frame(f) for name, f in frames.items()}, {})
        out._frames = dict(frames)
        return out

    # ----------------------------------------------------------------- Mapping
    def __getitem__(self, name: str) -> "pd.DataFrame":
        frame = self._frames.get(name)
        if frame is None:
            if name not in self._tables:
                raise KeyError(name)
            frame = self._builders[name]()
            self._frames[name] = frame
        return frame

    def __iter__(self) -> Iterator[str]:
        return iter(self._tables)

    def __len__(self) -> int:
        return len(self._tables)

    def __contains__(self, name: object) -> bool:
        return name in self._tables

    def __repr__(self) -> str:
        return f"Messages({len(self)} messages: {', '.join(self._tables)})"

    # ----------------------------------------------------------------- tables
    @property
    def tables(self) -> Mapping[str, Table]:
        """``name -> Table`` of every message (read-only view)."""
        return _ReadOnly(self._tables)

    def table(self, name: str) -> Table | None:
        return self._tables.get(name)

    def built(self, name: str) -> bool:
        """Whether ``self[name]`` was built already (for tests and benchmarks)."""
        return name in self._frames

    # ----------------------------------------------------------------- derived
    def _builder(self, name: str) -> Callable[[], "pd.DataFrame"]:
        return lambda: self[name]

    def select(self, names) -> "Messages":
        """Only the messages in ``names``, in this mapping's order."""
        wanted = set(names)
        keep = [n for n in self._tables if n in wanted]
        out = Messages({n: self._tables[n] for n in keep}, {n: self._builder(n) for n in keep})
        out._frames = {n: self._frames[n] for n in keep if n in self._frames}
        return out

    def replaced(self, changes: Mapping[str, tuple[Table, Callable[["pd.DataFrame"], "pd.DataFrame"]]]) -> "Messages":
        """A mapping where each ``name`` of ``changes`` has the table given and the frame
        ``change(self[name])`` (built on first access like the others)."""
        tables = dict(self._tables)
        builders = {n: self._builder(n) for n in self._tables}
        for name, (table, change) in changes.items():
            tables[name] = table
            builders[name] = (lambda n, c: lambda: c(self[n]))(name, change)
        out = Messages(tables, builders)
        out._frames = {n: f for n, f in self._frames.items() if n not in changes}
        return out


class _ReadOnly(Mapping):
    __slots__ = ("_data",)

    def __init__(self, data: Mapping):
        self._data = data

    def __getitem__(self, key):
        return self._data[key]

    def __iter__(self):
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)


def tables_of(frames: Mapping) -> Mapping[str, Table]:
    """``name -> Table`` of a :class:`Messages`, of a mapping of Tables, or of DataFrames."""
    if isinstance(frames, Messages):
        return frames.tables
    if all(isinstance(v, Table) for v in frames.values()):
        return frames
    return {name: Table.from_frame(f) for name, f in frames.items()}
