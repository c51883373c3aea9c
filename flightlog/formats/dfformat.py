"""DataFlash format characters (LOGFORMAT.md 1.4) as module-level data.

Shared by the binary reader, the text reader and the writer. ``STORAGE`` gives the numpy
dtype of the stored bytes; ``SCALE`` the factor pymavlink applies to the stored value
(pymavlink divides by ``1 / scale`` rather than multiplying, for accuracy; so do we).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Sequence

import numpy as np

HEAD1 = 0xA3
HEAD2 = 0x95
FMT_TYPE = 0x80
FMT_LENGTH = 89
FMT_FORMAT = "BBnNZ"
FMT_COLUMNS = ("Type", "Length", "Name", "Format", "Columns")

#: format char -> numpy dtype of the stored little-endian value
STORAGE: dict[str, np.dtype] = {
    "a": np.dtype(("<i2", (32,))),
    "b": np.dtype("i1"),
    "B": np.dtype("u1"),
    "g": np.dtype("<f2"),
    "h": np.dtype("<i2"),
    "H": np.dtype("<u2"),
    "i": np.dtype("<i4"),
    "I": np.dtype("<u4"),
    "f": np.dtype("<f4"),
    "d": np.dtype("<f8"),
    "n": np.dtype("S4"),
    "N": np.dtype("S16"),
    "Z": np.dtype("S64"),
    "c": np.dtype("<i2"),
    "C": np.dtype("<u2"),
    "e": np.dtype("<i4"),
    "E": np.dtype("<u4"),
    "L": np.dtype("<i4"),
    "M": np.dtype("i1"),  # pymavlink unpacks the mode byte as signed int8
    "q": np.dtype("<i8"),
    "Q": np.dtype("<u8"),
}

#: format char -> scale pymavlink applies (value = stored / (1 / scale))
SCALE: dict[str, float] = {"c": 0.01, "C": 0.01, "e": 0.01, "E": 0.01, "L": 1.0e-7}

STRING_CHARS = frozenset("nNZ")

#: FMTU multiplier ids (LOGFORMAT.md 1.5), used when a log has no MULT records
DEFAULT_MULTIPLIERS: dict[str, float] = {
    "-": 0.0, "?": 1.0, "2": 1e2, "1": 1e1, "0": 1.0, "A": 1e-1, "B": 1e-2, "C": 1e-3,
    "D": 1e-4, "E": 1e-5, "F": 1e-6, "G": 1e-7, "I": 1e-9, "!": 3.6, "/": 3600.0,
}


def builtin_scale(char: str) -> float | None:
    """The scale pymavlink applies to format character ``char`` (None for unscaled)."""
    return SCALE.get(char)


def payload_size(fmt: str) -> int:
    """Bytes of payload for format string ``fmt`` (raises KeyError on an unknown char)."""
    return int(sum(STORAGE[c].itemsize for c in fmt))


#: a DataFlash message name has at most this many characters (FMT ``Name`` is ``char[4]``)
NAME_CHARS = 4

#: format characters a time column may have (numbers; anything else counts as no time column)
NUMERIC_CHARS = frozenset("BbMHhIiQqfdgcCeEL")

_GPS_NAME = re.compile(r"GPS\d*")


@dataclass(frozen=True)
class TimeColumn:
    """The field that gives a record its time since boot, and its unit.

    Attributes
    ----------
    label : str
        Column label: ``"TimeUS"``, ``"TimeMS"`` or (TimeMS-era GPS) ``"T"``.
    per_second : float
        Units of that field in one second (1e6 for microseconds, 1e3 for milliseconds):
        ``time_s = value / per_second``.
    """

    label: str
    per_second: float

    @property
    def seconds_per_unit(self) -> float:
        """``1 / per_second`` (exactly the literal ``1e-6`` / ``1e-3``)."""
        return 1.0 / self.per_second


TIME_US = TimeColumn("TimeUS", 1e6)
TIME_MS = TimeColumn("TimeMS", 1e3)
GPS_BOOT_MS = TimeColumn("T", 1e3)


def time_column(name: str, labels: Sequence[str], fmt: str | None = None,
                numeric: frozenset[str] = NUMERIC_CHARS) -> TimeColumn | None:
    """Which field gives a record of message ``name`` its own time since boot.

    The one rule the binary reader, the text reader and the writer share:

    * ``TimeUS`` (microseconds) when a field carries that label;
    * otherwise, for ``GPS``/``GPS2``/... (TimeMS-era logs, where GPS ``TimeMS`` is GPS time of
      week), ``T`` (milliseconds since boot), as pymavlink's millisecond clock does;
    * otherwise ``TimeMS`` (milliseconds);
    * ``None`` when that label is not there or its field is not a number: such records inherit
      the time of the record before them.

    Only labels that have a field count (``fmt`` given: labels beyond its characters carry no
    value); of repeated labels the last field counts, as pymavlink's attribute lookup and our
    frames' columns do, so ``time_s`` is always that frame column's value over ``per_second``.

    Parameters
    ----------
    name : str
        Message name.
    labels : sequence of str
        Column labels in record order.
    fmt : str, optional
        Format characters, one per field (``None``: every label has a field of unknown type).
    numeric : frozenset of str
        Format characters that read as numbers (the text reader leaves ``M`` as text).

    Returns
    -------
    TimeColumn or None
    """
    present = list(labels if fmt is None else labels[: len(fmt)])
    if TIME_US.label in present:
        candidate = TIME_US
    elif _GPS_NAME.fullmatch(name):
        candidate = GPS_BOOT_MS
    else:
        candidate = TIME_MS
    if candidate.label not in present:
        return None
    if fmt is not None:
        k = len(present) - 1 - present[::-1].index(candidate.label)
        if fmt[k] not in numeric:
            return None
    return candidate
