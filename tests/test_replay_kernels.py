"""The shared controller kernels; importing the replay touches no cache file (the cache itself,
per user and stale-free, is tested in test_jit_cache.py)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flightlog.replay.kernels import PID_SLOTS, clamp, lowpass_alpha, lowpass_step, pid_step, wrap_pi

REPO = Path(__file__).resolve().parents[1]


def test_clamp_wrap_and_lowpass():
    assert clamp(2.0, -1.0, 1.0) == 1.0 and clamp(-2.0, -1.0, 1.0) == -1.0 and clamp(0.3, -1.0, 1.0) == 0.3
    assert wrap_pi(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_pi(math.pi) == pytest.approx(-math.pi)  # [-pi, pi)
    assert lowpass_alpha(0.0, 0.01) == 1.0
    rc = 1.0 / (2 * math.pi * 5.0)
    assert lowpass_alpha(5.0, 0.01) == pytest.approx(0.01 / (0.01 + rc))
    mem = np.zeros(1)
    assert lowpass_step(mem, 0, 3.0, 5.0, 0.01, True) == 3.0  # starts at the input
    out = lowpass_step(mem, 0, 4.0, 5.0, 0.01, False)
    assert out == pytest.approx(3.0 + lowpass_alpha(5.0, 0.01)) and mem[0] == out


def test_pid_block_matches_its_definition_step_by_step():
    """P on the filtered error, D its filtered derivative, I clamped at IMAX (AC_PID), by hand."""
    kp, ki, kd, imax, flte, fltd, dt = 0.4, 2.0, 0.05, 0.3, 10.0, 20.0, 0.01
    mem = np.zeros(PID_SLOTS)
    errors = np.sin(np.arange(200) * 0.07) + 0.5
    ae, ad = lowpass_alpha(flte, dt), lowpass_alpha(fltd, dt)
    e_f = d_f = integ = 0.0
    for k, err in enumerate(errors):
        first = k == 0
        prev = e_f
        e_f = err if first else prev + ae * (err - prev)
        deriv = 0.0 if first else (e_f - prev) / dt
        d_f = deriv if first else d_f + ad * (deriv - d_f)
        integ = min(max(integ + ki * e_f * dt, -imax), imax)
        got = pid_step(mem, 0, err, kp, ki, kd, imax, flte, fltd, 1.0, dt, first)
        assert got == pytest.approx(kp * e_f + integ + kd * d_f, abs=1e-12)
    assert integ == pytest.approx(imax)  # the integrator reached its limit and stayed there


def test_importing_the_replay_deletes_no_cache_file():
    """Importing the replay touches no cache file (an earlier cache refresher deleted the package's
    cached kernels at import)."""
    folders = [REPO / "replay" / "__pycache__", REPO / "replay" / "controllers" / "__pycache__"]
    markers = []
    try:
        for folder in folders:
            folder.mkdir(exist_ok=True)
            for suffix in (".nbi", ".nbc"):
                marker = folder / f"zz_import_test_marker{suffix}"
                marker.write_bytes(b"not a real cache entry")
                markers.append(marker)
    except OSError:
        pytest.skip("the package folder is not writable")
    try:
        subprocess.run([sys.executable, "-c", "import flightlog.replay.simulate, flightlog.replay.log_replay"],
                       check=True, cwd=REPO)
        assert all(m.exists() for m in markers)
    finally:
        for marker in markers:
            marker.unlink(missing_ok=True)
