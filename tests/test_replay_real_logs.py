"""Every copter log in ../shared/real_logs replays (attitude mode, and full mode where targets exist),
and the self-replay of the flights with RATE is measured (docs/replay_real_logs.md has the table)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pytest

import flightlog
from flightlog.evaluation.signals import discover
from flightlog.replay.log_replay import replay_log
from conftest import real_log_params, real_log_paths

pytestmark = pytest.mark.real_logs


@lru_cache(maxsize=4)
def read(path):
    return flightlog.read(path)


def copter_or_skip(path):
    if path is None:
        pytest.skip("no real logs")
    log = read(path)
    if log.vehicle != "copter":
        pytest.skip(f"{path.name} is a {log.vehicle} log")
    return log


def has_position_targets(log) -> bool:
    found = discover(log, ["x", "y", "z", "alt"])
    return "x" in found and "y" in found and ("z" in found or "alt" in found)


def assert_finite_metrics(result, axes):
    for run in result.runs:
        for axis in axes:
            values = [m.stats.mean_abs_error for fe in run.evaluation.flights for pe in fe.phases
                      for m in pe.metrics if m.axis == axis and m.stats.n > 0]
            assert values and all(math.isfinite(v) for v in values), (run.name, axis)
        for axis, fid in run.fidelity.items():
            assert fid["rmse"] is None and fid["n"] == 0 or math.isfinite(fid["rmse"]), (run.name, axis, fid)
        assert run.fidelity["roll"]["n"] > 0 and math.isfinite(run.fidelity["roll"]["rmse"])


def replayable(result) -> bool:
    return bool(result.windows_s)


@pytest.mark.parametrize("path", real_log_params())
def test_attitude_replay(path):
    log = copter_or_skip(path)
    result = replay_log(log, mode="attitude", controllers=["hybrid", "cascade-pid"], spreads=False,
                        identify_by_output_error=False)
    assert result.mode == "attitude"
    if not replayable(result):
        assert result.notes and not result.runs  # says why (a ground test, no airborne stretch)
        return
    assert [run.name for run in result.runs] == ["hybrid", "cascade_pid"]
    assert_finite_metrics(result, ("roll", "pitch"))


@pytest.mark.parametrize("path", real_log_params())
def test_full_replay_where_position_targets_exist(path):
    log = copter_or_skip(path)
    result = replay_log(log, mode="full", controllers=["hybrid"], spreads=False, identify_by_output_error=False)
    if has_position_targets(log):
        assert result.mode == "full"
    else:
        assert result.mode == "attitude"
        assert any("replayed in attitude mode" in note for note in result.notes)
    if replayable(result):
        assert_finite_metrics(result, ("roll", "pitch") + (("x", "y") if result.mode == "full" else ()))


@pytest.fixture(scope="module")
def self_replays():
    out = {}
    for path in real_log_paths():
        log = read(path)
        if log.vehicle != "copter" or "RATE" not in log.messages:
            continue
        result = replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
        if result.runs:
            out[path.name] = result
    if not out:
        pytest.skip("no real logs with RATE")
    return out


def test_self_replay_runs_on_every_real_log_with_rate(self_replays):
    for name, result in self_replays.items():
        run = result.runs[0]
        assert run.role == "self_replay", name
        ident = result.identified
        for axis in ("roll", "pitch", "yaw"):
            est = ident.effectiveness[axis]
            assert est.provenance in ("identified", "prior") and est.low <= est.value <= est.high, (name, axis)
        for fid in run.flight_fidelity:
            for axis in ("roll", "pitch", "yaw"):
                if fid.get(axis, {}).get("n"):
                    assert math.isfinite(fid[axis]["rmse"]) and fid[axis]["baseline_rmse"] > 0, (name, axis)


def test_median_self_replay_ratio_over_the_real_flights(self_replays):
    """The issue's goal: a median ratio <= 0.3 for roll, pitch and yaw. Measured (attitude mode,
    9 flights, 10-50 Hz RATE, estimator-correction model: the simulated estimate vs ATT) roll 0.29,
    pitch 0.26, yaw 0.16, with the rate integrators at each window start estimated with their own
    evolution over 2 s (0.33 / 0.26 / 0.17 with a 0.5 s average of output - P x error:
    `beastayyg` flight 2 roll 0.33 -> 0.29); 0.45 / 0.34 / 0.23 before the rate-loop fixes;
    without the estimator model 0.50 / 0.43 / 0.64 (docs/replay_real_logs.md)."""
    ratios = {axis: [] for axis in ("roll", "pitch", "yaw")}
    for result in self_replays.values():
        for fid in result.runs[0].flight_fidelity:
            for axis in ratios:
                if fid.get(axis, {}).get("ratio") is not None:
                    ratios[axis].append(fid[axis]["ratio"])
    for axis, values in ratios.items():
        assert len(values) >= 5, axis
        assert float(np.median(values)) <= 0.30, (axis, sorted(values))


def test_median_full_self_replay_ratio_where_position_targets_exist():
    """Full mode on the 4 flights with position and height targets. With the navigation-correction
    model (the default: the controllers measure the simulated position plus the logged position
    less the integral of the logged velocity, as the estimator model does for the attitude) and,
    on 3.x logs, the desired velocities recovered from NTUN / CTUN (velocity target less the
    square-root controller on the position error) as the feed-forward: measured medians x 0.25,
    y 0.20, alt 0.19 -- the issue's goal (<= 0.3) for position and height -- and roll 1.31, pitch
    0.85 (without the two: 2.38 / 1.15 / 0.73 / 0.93 / 0.73 roll / pitch / x / y / alt; the lean
    angles come from the simulated position loop, and these flights track attitude within tenths
    of a degree, so the attitude baselines are small; docs/replay_real_logs.md)."""
    ratios: dict[str, list[float]] = {axis: [] for axis in ("roll", "pitch", "x", "y", "alt")}
    for path in real_log_paths():
        log = read(path)
        if log.vehicle != "copter" or "RATE" not in log.messages or not has_position_targets(log):
            continue
        result = replay_log(log, mode="full", controllers=["as_flown"], spreads=False)
        if result.mode != "full" or not result.runs:
            continue
        for fid in result.runs[0].flight_fidelity:
            for axis in ratios:
                if fid.get(axis, {}).get("ratio") is not None:
                    ratios[axis].append(fid[axis]["ratio"])
    if not ratios["x"]:
        pytest.skip("no real logs with position targets and RATE")
    bounds = {"roll": 1.45, "pitch": 0.95, "x": 0.30, "y": 0.30, "alt": 0.30}
    for axis, values in ratios.items():
        assert len(values) >= 3, axis
        assert float(np.median(values)) <= bounds[axis], (axis, sorted(values))
