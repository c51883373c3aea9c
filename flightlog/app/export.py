"""Export a FlightLog's frames to CSV or Parquet files, one file per message type."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Iterable

import numpy as np
import pandas as pd

from flightlog.app.choices import EXPORT_FORMATS as FORMATS
from flightlog.errors import FlightLogError, MissingMessageError, UsageError
from flightlog.log import FlightLog

_UNSAFE = re.compile(r"[^A-Za-z0-9_\-]")


def safe_file_stem(name: str) -> str:
    """A file name for message ``name`` that cannot escape the output folder (names come from the log)."""
    stem = _UNSAFE.sub("_", name) or "_"
    return stem if not stem.startswith("-") else "_" + stem


def _is_array_column(series: pd.Series) -> bool:
    if series.dtype != object or series.empty:
        return False
    first = series.iloc[0]
    return isinstance(first, np.ndarray)


def _for_csv(frame: pd.DataFrame) -> pd.DataFrame:
    out = {}
    for col in frame.columns:
        s = frame[col]
        if _is_array_column(s):
            out[col] = [" ".join(map(str, a.tolist())) for a in s]
        elif s.dtype == object and len(s) and isinstance(s.iloc[0], bytes):
            out[col] = [b.hex() for b in s]
        else:
            out[col] = s
    return pd.DataFrame(out, index=frame.index)


def _for_parquet(frame: pd.DataFrame) -> pd.DataFrame:
    out = {}
    for col in frame.columns:
        s = frame[col]
        out[col] = [a.tolist() for a in s] if _is_array_column(s) else s
    return pd.DataFrame(out, index=frame.index)


def export_frames(log: FlightLog, directory: str | Path, fmt: str = "csv",
                  messages: Iterable[str] | None = None) -> list[Path]:
    """Write one file per message type into ``directory``; return the paths written.

    Parameters
    ----------
    fmt : {"csv", "parquet"}
    messages : names to export (default: all). A name not in the log raises
        :class:`MissingMessageError` listing what the log has.
    """
    if fmt not in FORMATS:
        raise UsageError(f"--format must be one of {', '.join(FORMATS)}, not {fmt!r}")
    names = sorted(log.messages) if messages is None else list(messages)
    missing = [n for n in names if n not in log.messages]
    if missing:
        raise MissingMessageError(missing, log.formats.keys() or log.messages.keys(), what=f"{log.source.path}: export")
    if fmt == "parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError as exc:
            raise FlightLogError("parquet export needs pyarrow: pip install 'flightlog[parquet]'") from exc
    out_dir = Path(directory)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    used: set[str] = set()
    for name in names:
        stem = safe_file_stem(name)
        while stem in used:
            stem += "_"
        used.add(stem)
        frame = log.messages[name]
        if fmt == "csv":
            path = out_dir / f"{stem}.csv"
            _for_csv(frame).to_csv(path, index=False)
        else:
            path = out_dir / f"{stem}.parquet"
            _for_parquet(frame).to_parquet(path, index=False)
        written.append(path)
    return written
