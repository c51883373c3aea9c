"""Numbers embedded in the page for its JavaScript: float32 arrays as base64url text.

A series of 3 000 points costs 16 kB this way (5.3 characters a value, every value exact to
float32, NaN kept as NaN) against ~40 kB as JSON decimals. The alphabet is base64url (``-`` and
``_`` instead of ``+`` and ``/``) so the page never holds a ``//``; ``templates/report.js``
turns it back into a ``Float32Array``. Values are little-endian.
"""

from __future__ import annotations

import base64
import json

import numpy as np
from markupsafe import Markup


def encode_f32(values) -> str:
    """``values`` as little-endian float32, base64url (no padding stripped)."""
    return base64.urlsafe_b64encode(np.asarray(values, dtype="<f4").tobytes()).decode("ascii")


def decode_f32(text: str) -> np.ndarray:
    """The inverse of :func:`encode_f32` (for tests and tools)."""
    return np.frombuffer(base64.urlsafe_b64decode(text.encode("ascii")), dtype="<f4")


def attribute_json(data: dict) -> str:
    """``data`` as compact JSON for a ``data-*`` attribute (the template's autoescaping makes it
    attribute-safe; NaN and infinities are written as null)."""
    return json.dumps(_finite(data), separators=(",", ":"), allow_nan=False)


def _finite(obj):
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if np.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    return obj


def script_markup(source: str) -> Markup:
    """Script text for an inline ``<script>`` element; refuses text that could end it early or
    open an HTML comment there (``</script``, ``<!--``)."""
    lowered = source.lower()
    if "</script" in lowered or "<!--" in lowered:
        raise ValueError("script text holds '</script' or '<!--'")
    return Markup(source)
