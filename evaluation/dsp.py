"""The few signal-processing steps the analysis needs, in numpy: a Hann window, a periodogram and
peak finding by prominence.

They give the same numbers as ``scipy.signal.get_window("hann", n)``, ``scipy.signal.periodogram(
x, fs, window="hann", detrend="constant", scaling="density")`` and ``scipy.signal.find_peaks(x,
prominence=p)`` (tests/test_dsp.py compares them), without importing ``scipy.signal``: that
import (which pulls in ``scipy.stats``) costs more CPU than reading a typical log, and a report
is measured as a whole process against a bare pymavlink read.
"""

from __future__ import annotations

import numpy as np


def hann(n: int) -> np.ndarray:
    """The periodic Hann window of ``n`` points (for spectral analysis, as scipy's ``get_window``)."""
    if n < 1:
        raise ValueError(f"window length must be >= 1 (got {n})")
    if n == 1:
        return np.ones(1)
    return 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)


def periodogram(x: np.ndarray, fs: float, axis: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """One-sided power spectral density of ``x`` along ``axis``: Hann window, mean removed.

    Parameters
    ----------
    x : array
        Samples; the transform runs along ``axis``.
    fs : float
        Sample rate (Hz).

    Returns
    -------
    (freq_hz, psd) : arrays
        Frequencies ``0 .. fs/2`` (Hz) and the PSD in (unit of x)^2/Hz, one-sided (every bin but
        zero and, for an even length, the Nyquist bin doubled).
    """
    x = np.moveaxis(np.asarray(x, dtype=np.float64), axis, -1)
    n = x.shape[-1]
    w = hann(n)
    spec = np.fft.rfft((x - x.mean(axis=-1, keepdims=True)) * w, axis=-1)
    psd = (spec.real ** 2 + spec.imag ** 2) / (fs * np.sum(w * w))
    last = None if n % 2 else -1
    psd[..., 1:last] *= 2.0
    return np.fft.rfftfreq(n, 1.0 / fs), np.moveaxis(psd, -1, axis)


def _local_maxima(x: np.ndarray) -> np.ndarray:
    """Indices of local maxima (a flat top counts once, at its middle; the ends never count)."""
    if x.size < 3:
        return np.zeros(0, dtype=np.int64)
    d = np.diff(x)
    rising = np.flatnonzero(d > 0) + 1  # x[i] > x[i-1]
    steps = np.flatnonzero(d != 0)  # indices j with x[j + 1] != x[j]
    k = np.searchsorted(steps, rising)  # the first step at or after each rise: where its top ends
    ok = k < steps.size
    i, j = rising[ok], steps[k[ok]]
    falls = d[j] < 0
    return np.unique((i[falls] + j[falls]) // 2)


def _nearest_higher(heights: list[float]) -> list[int]:
    """For each item, the position of the nearest earlier item strictly higher (-1: none)."""
    out, stack = [], []
    for k, h in enumerate(heights):
        while stack and heights[stack[-1]] <= h:
            stack.pop()
        out.append(stack[-1] if stack else -1)
        stack.append(k)
    return out


def _range_min(x: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """``min(x[lo[i]:hi[i]])`` for every i (non-empty ranges), with a sparse table."""
    table = [x]
    width = 1
    while 2 * width <= x.size:
        prev = table[-1]
        table.append(np.minimum(prev[:-width], prev[width:]))
        width *= 2
    length = hi - lo
    level = np.floor(np.log2(length)).astype(np.int64)
    out = np.empty(lo.size)
    for lv in np.unique(level):
        sel = level == lv
        t = table[lv]
        out[sel] = np.minimum(t[lo[sel]], t[hi[sel] - (1 << lv)])
    return out


def find_peaks(x: np.ndarray, min_prominence: float) -> np.ndarray:
    """Indices of the local maxima of ``x`` whose prominence is at least ``min_prominence``.

    Prominence: how far a peak rises above the higher of the lowest points between it and the
    nearest strictly higher sample on each side (the signal's end when there is none). Between a
    peak and that sample every value is at most the peak, and beyond it (up to the nearest higher
    local maximum) every value is above the peak, so each side's lowest point is the minimum from
    the nearest strictly higher *local maximum* (or the end) to the peak: a stack over the peaks
    finds those, a sparse table gives the minima.
    """
    x = np.asarray(x, dtype=np.float64)
    peaks = _local_maxima(x)
    if peaks.size == 0:
        return peaks
    heights = x[peaks].tolist()
    left = _nearest_higher(heights)
    right = _nearest_higher(heights[::-1])[::-1]
    n = peaks.size
    lo = np.array([peaks[k] + 1 if k >= 0 else 0 for k in left], dtype=np.int64)
    hi = np.array([peaks[n - 1 - k] if k >= 0 else x.size for k in right], dtype=np.int64)
    base = np.maximum(_range_min(x, lo, peaks + 1), _range_min(x, peaks, hi))
    return peaks[x[peaks] - base >= min_prominence]
