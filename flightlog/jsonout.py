"""JSON output that never contains NaN or infinity (they become null)."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def json_safe(value: Any) -> Any:
    """Convert ``value`` into plain JSON types; NaN and +-inf become None."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, dict):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, set, frozenset)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, bytes):
        return value.decode("latin-1")
    if isinstance(value, Path):
        return str(value)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return json_safe(dataclasses.asdict(value))
    if hasattr(value, "to_dict"):
        return json_safe(value.to_dict())
    if isinstance(value, (np.bool_,)):
        return bool(value)
    return str(value)


def dumps(value: Any, *, indent: int | None = 2) -> str:
    """``json.dumps`` of :func:`json_safe` (``allow_nan=False`` proves no NaN slipped through)."""
    return json.dumps(json_safe(value), indent=indent, allow_nan=False, ensure_ascii=False)
