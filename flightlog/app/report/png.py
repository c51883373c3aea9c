"""A minimal PNG writer and a sequential colour map, for the report's heat maps (spectrograms).

An image of a few hundred pixels a side is all a heat map needs; numpy and zlib write it in
milliseconds, without matplotlib or Pillow.
"""

from __future__ import annotations

import base64
import struct
import zlib

import numpy as np

#: a perceptually ordered dark-blue -> green -> yellow map (anchor colours, interpolated linearly)
SEQUENTIAL = np.array([
    (0x2b, 0x0a, 0x4a), (0x35, 0x3a, 0x8c), (0x2a, 0x6b, 0x9e), (0x21, 0x91, 0x8c),
    (0x3f, 0xb4, 0x6d), (0x9b, 0xd0, 0x3c), (0xf4, 0xe5, 0x2a),
], dtype=np.float64)


def colour_map(fraction: np.ndarray) -> np.ndarray:
    """RGB uint8 colours (shape ``(..., 3)``) for fractions in [0, 1]; NaN gives white."""
    f = np.asarray(fraction, dtype=np.float64)
    missing = ~np.isfinite(f)
    pos = np.clip(np.where(missing, 0.0, f), 0.0, 1.0) * (len(SEQUENTIAL) - 1)
    k = np.minimum(pos.astype(np.int64), len(SEQUENTIAL) - 2)
    w = (pos - k)[..., None]
    rgb = SEQUENTIAL[k] * (1 - w) + SEQUENTIAL[k + 1] * w
    rgb[missing] = 255.0
    return np.round(rgb).astype(np.uint8)


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode_rgb(rgb: np.ndarray) -> bytes:
    """PNG bytes of an ``(height, width, 3)`` uint8 image (8-bit RGB, no filtering)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.uint8)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f"expected a non-empty (height, width, 3) image, got shape {rgb.shape}")
    h, w, _ = rgb.shape
    raw = np.concatenate([np.zeros((h, 1), np.uint8), rgb.reshape(h, w * 3)], axis=1).tobytes()
    header = struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw, 6))
            + _chunk(b"IEND", b""))


def data_uri(png: bytes) -> str:
    """``data:image/png;base64,...`` for ``png``."""
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")
