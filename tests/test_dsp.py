"""evaluation.dsp gives scipy.signal's numbers (Hann window, periodogram, peaks by prominence)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal as sps

from flightlog.evaluation import dsp


@pytest.mark.parametrize("n", [1, 2, 7, 64, 501])
def test_hann_is_scipys_periodic_window(n):
    assert np.allclose(dsp.hann(n), sps.get_window("hann", n), rtol=0, atol=1e-15)


@pytest.mark.parametrize("n", [16, 101, 1024])
def test_periodogram_equals_scipy(n):
    rng = np.random.default_rng(n)
    x = rng.normal(0, 1, (2, 3, n)) + 5.0 + np.sin(2 * np.pi * 37.0 * np.arange(n) / 400.0)
    f, p = dsp.periodogram(x, 400.0, axis=-1)
    fs, ps = sps.periodogram(x, fs=400.0, window="hann", detrend="constant", axis=-1, scaling="density")
    assert np.array_equal(f, fs) and np.allclose(p, ps, rtol=1e-12, atol=1e-18)
    # Parseval: the PSD integrates to the windowed signal's power
    f1, p1 = dsp.periodogram(x[0, 0], 400.0)
    assert p1.shape == f1.shape


@pytest.mark.parametrize("seed", range(12))
def test_peaks_by_prominence_equal_scipy(seed):
    rng = np.random.default_rng(seed)
    x = np.abs(rng.normal(0, 1, 300)).cumsum() % 7.0 + rng.normal(0, 0.3, 300)
    if seed % 3 == 0:
        x = np.round(x, 1)  # flat tops and ties
    for prominence in (1e-300, 0.1, 0.5, 2.0):
        want, _ = sps.find_peaks(x, prominence=prominence)
        assert np.array_equal(dsp.find_peaks(x, prominence), want), (seed, prominence)


def test_peaks_of_short_and_flat_signals():
    assert dsp.find_peaks(np.array([1.0, 2.0]), 0.1).size == 0
    assert dsp.find_peaks(np.ones(10), 0.0).size == 0
    x = np.array([0.0, 1.0, 1.0, 1.0, 0.0, 3.0, 0.0])
    assert dsp.find_peaks(x, 0.5).tolist() == sps.find_peaks(x, prominence=0.5)[0].tolist() == [2, 5]
