"""Full-mode replay of the position loop: the target offset's feed-forward (logs with DP* and TP*), with
a known answer."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pandas as pd

from flightlog.replay.log_reference import _feedforward, target_offset_rates


def _surface_tracking_log():
    """PSCD as a 4.x log with position offsets logs it at 10 Hz: a climb at 1.6 m/s (DP, DV, DA: the mode's path) plus a
    known surface-tracking offset 0.3 sin(0.5 t) (TP = DP + offset), reset once at 7.05 s (DP
    jumps by +1 m and the offset by -1 m, TP continuous)."""
    t = np.arange(0.0, 14.0, 0.1)
    dp = -1.6 * t + np.where(t > 7.05, 1.0, 0.0)
    offset = 0.3 * np.sin(0.5 * t) - np.where(t > 7.05, 1.0, 0.0)
    frame = pd.DataFrame({"time_s": t, "DPD": dp, "TPD": dp + offset, "DVD": np.full(len(t), -1.6),
                          "DAD": np.zeros(len(t))})
    return SimpleNamespace(messages={"PSCD": frame}), t


def test_target_offset_rates_recover_a_known_surface_tracking_offset():
    """The offset's velocity d(TP)/dt - DV and acceleration come back as 0.15 cos(0.5 t) and
    -0.075 sin(0.5 t) (central differences of 10 Hz samples: within 1e-3 m/s, 2e-3 m/s^2), with no
    spike at the reset, where DP and the offset jump against each other; the feed-forward is DV
    plus them; a log without DP* (older 4.x) has no offset."""
    log, t = _surface_tracking_log()
    found = target_offset_rates(log, "D")
    assert found is not None
    ts, vel, acc = found
    inner = (ts > 0.15) & (ts < 13.85)
    assert np.abs(vel[inner] - 0.15 * np.cos(0.5 * ts[inner])).max() < 1e-3
    inner2 = (ts > 0.25) & (ts < 13.75)
    assert np.abs(acc[inner2] + 0.075 * np.sin(0.5 * ts[inner2])).max() < 2e-3
    grid = np.arange(1.0, 13.0, 0.0025)
    sources: dict = {}
    ff_vel, ff_acc = _feedforward(log, grid, np.zeros(len(grid)), "D", 0.0025, sources)
    assert np.abs(ff_vel - (-1.6 + 0.15 * np.cos(0.5 * grid))).max() < 2e-3
    assert np.abs(ff_acc + 0.075 * np.sin(0.5 * grid)).max() < 3e-3
    assert "offset" in sources["feedforward_D"]
    older = SimpleNamespace(messages={"PSCD": log.messages["PSCD"].drop(columns=["DPD"])})
    assert target_offset_rates(older, "D") is None
