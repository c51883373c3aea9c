"""Same-message pairs: metrics recomputed from pymavlink's reading of the real logs, numpy by hand.

pymavlink ``DFReader_binary`` reads the log independently of flightlog; the desired and actual
columns of each pair are taken from ``recv_match(type=...)``, scaled by hand (cm -> m, NED down
-> height up) and the metrics computed with plain numpy over three windows covering the log.
Mode gating, settle windows and placeholder exclusion are switched off so both sides use every
sample.
"""

from __future__ import annotations

import numpy as np
import pytest

import flightlog
from flightlog.evaluation.metrics import window_metrics
from flightlog.evaluation.signals import SignalParameters, discover, extract

from conftest import REAL_LOGS

NO_EXCLUSIONS = SignalParameters(mode_settle_s=0.0, ekf_reset_settle_s=0.0, gate_modes=False, placeholders=False)

#: log -> axes to compare
LOGS = {
    "beastayyg__sample.bin": ("roll", "pitch", "yaw", "roll_rate", "yaw_rate", "x", "y", "vx", "alt", "climb"),
    "fdeedat__00000010.BIN": ("roll", "yaw", "pitch_rate", "x", "y", "z", "vz", "alt"),
    "andy8901__log_11_2026-6-3-09-17-42.bin": ("roll", "yaw", "x", "z", "alt"),
    "joeydouglas__2014-10-18_20-04-24.bin": ("roll", "pitch", "yaw", "x", "y", "vy", "alt"),
}


def _pymavlink_columns(path, message, fields):
    from pymavlink import DFReader

    reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
    rows = []
    while True:
        m = reader.recv_match(type=message)
        if m is None:
            break
        stamp = m.TimeUS * 1e-6 if hasattr(m, "TimeUS") else m.TimeMS * 1e-3
        rows.append([stamp] + [float(getattr(m, f)) for f in fields])
    return np.array(rows, dtype=np.float64)


def _by_hand(t, des, act, lo, hi, angle, heading):
    sel = (t >= lo) & (t < hi) & np.isfinite(des) & np.isfinite(act)
    d, a = des[sel], act[sel]
    if heading:
        d, a = np.mod(d, 360.0), np.mod(a, 360.0)
    e = d - a
    if angle:
        e = (e + 180.0) % 360.0 - 180.0
        e[e == -180.0] = 180.0
    if e.size == 0:
        return {"n": 0}
    ae = np.abs(e)
    mean_abs_actual = np.mean(np.abs(a))
    return {"n": int(sel.sum()), "mean_abs_error": ae.mean(), "std_error": np.sqrt(np.mean((e - e.mean()) ** 2)),
            "bias": e.mean(), "rmse": np.sqrt(np.mean(e ** 2)), "max_abs_error": ae.max(),
            "p95_abs_error": np.percentile(ae, 95),
            "percent": ae.mean() / mean_abs_actual * 100.0 if mean_abs_actual > 0 else np.nan}


@pytest.mark.parametrize("name", sorted(LOGS))
def test_same_message_metrics_match_pymavlink(name):
    path = REAL_LOGS / name
    if not path.exists():
        pytest.skip(f"{path} not present")
    log = flightlog.read(path)
    specs = discover(log, LOGS[name])
    assert set(specs) == set(LOGS[name])
    cache: dict[str, np.ndarray] = {}
    for axis, spec in specs.items():
        assert spec.same_message
        pair = extract(log, spec, NO_EXCLUSIONS)
        key = spec.desired_message
        fields = (spec.desired_field, spec.actual_field)
        rows = _pymavlink_columns(path, key, fields) if (key, fields) not in cache else cache[(key, fields)]
        cache[(key, fields)] = rows
        t = rows[:, 0]
        des = rows[:, 1] * spec.desired_scale
        act = rows[:, 2] * spec.actual_scale
        assert t.size == pair.time_s.size
        np.testing.assert_allclose(pair.time_s, np.sort(t), rtol=0, atol=1e-9)
        edges = np.quantile(t, [0.0, 0.3, 0.7]).tolist() + [t.max() + 1.0]
        for lo, hi in zip(edges[:-1], edges[1:]):
            ours = window_metrics(pair, lo, hi)
            ref = _by_hand(t, des, act, lo, hi, spec.angle, spec.heading)
            assert ours.n == ref["n"], (axis, lo, hi)
            if ref["n"] == 0:
                continue
            s = ours.stats
            for key_ours, value in (("mean_abs_error", s.mean_abs_error), ("std_error", s.std_error),
                                    ("bias", s.bias), ("rmse", s.rmse), ("max_abs_error", s.max_abs_error),
                                    ("p95_abs_error", s.p95_abs_error)):
                assert value == pytest.approx(ref[key_ours], abs=1e-9, rel=1e-9), (axis, key_ours, lo, hi)
            if np.isfinite(s.percent_of_mean_actual):
                assert s.percent_of_mean_actual == pytest.approx(ref["percent"], rel=1e-9, abs=1e-9)
