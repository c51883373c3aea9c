"""DataFlash format characters (LOGFORMAT.md 1.4) as module-level data.

Shared by the binary reader, the text reader and the writer. ``STORAGE`` gives the numpy
dtype of the stored bytes; ``SCALE`` the factor pymavlink applies to the stored value
(pymavlink divides by ``1 / scale`` rather than multiplying, for accuracy; so do we).
"""

from __future__ import annotations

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


def record_dtype(fmt: str, columns: tuple[str, ...] | list[str]) -> np.dtype:
    """Packed structured dtype of one record's payload (without the 3-byte header).

    Column labels that repeat or are missing get positional names ``_k`` so the dtype is
    always valid; callers map back by position.
    """
    names: list[str] = []
    seen: set[str] = set()
    for k in range(len(fmt)):
        label = columns[k] if k < len(columns) else ""
        if not label or label in seen:
            label = f"_{k}"
        seen.add(label)
        names.append(label)
    formats = [STORAGE[c] for c in fmt]
    return np.dtype({"names": names, "formats": formats})


def payload_size(fmt: str) -> int:
    """Bytes of payload for format string ``fmt`` (raises KeyError on an unknown char)."""
    return int(sum(STORAGE[c].itemsize for c in fmt))
