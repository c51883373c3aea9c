"""Tuning parity: the same procedure, cost and budget for every controller; margins; cache."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from flightlog.replay import tuning
from flightlog.replay.controllers.cascade_pid import CascadeGains, CascadePID
from flightlog.replay.controllers.hybrid_abs import HybridABS, HybridGains
from flightlog.replay.optimize import cma_es
from flightlog.replay.vehicle import preset

BUDGET = 14  # the procedure is the same at any budget; the shipped default is tuning.DEFAULT_BUDGET


@pytest.fixture(scope="module")
def quad():
    return preset("penstock-quad")


@pytest.fixture(scope="module")
def tuned(quad):
    env = tuning.environment("penstock")
    return {name: tuning.tune(name, quad, env, budget=BUDGET) for name in tuning.TUNED_CONTROLLERS}


def test_cma_es_minimises_a_quadratic_in_exactly_its_budget_and_is_seeded():
    target = np.array([1.0, -2.0, 0.5])

    def cost(x):
        return float(np.sum((x - target) ** 2))

    a = cma_es(cost, np.zeros(3), sigma0=1.0, lower=np.full(3, -4), upper=np.full(3, 4), budget=300, seed=3)
    b = cma_es(cost, np.zeros(3), sigma0=1.0, lower=np.full(3, -4), upper=np.full(3, 4), budget=300, seed=3)
    assert len(a.evaluations) == 300
    assert a.evaluations[0].x.tolist() == [0.0, 0.0, 0.0]  # the start point is the first candidate
    assert a.best.cost < 1e-6
    np.testing.assert_allclose(a.best.x, target, atol=1e-3)
    assert [e.cost for e in a.evaluations] == [e.cost for e in b.evaluations]
    bounded = cma_es(cost, np.zeros(3), sigma0=1.0, lower=np.full(3, -1), upper=np.full(3, 1), budget=200, seed=3)
    assert bounded.best.x == pytest.approx([1.0, -1.0, 0.5], abs=1e-2)  # clipped into the box


def test_knobs_scale_exactly_their_gains(quad):
    start = tuning.default_gains("cascade_pid", quad)
    factors = np.zeros(12)
    factors[1] = 1.0  # rat_roll_pitch_p x2
    factors[5] = -1.0  # rat_yaw_p_i / 2
    g = tuning.scaled_gains("cascade_pid", start, factors)
    assert g.rat_rll_p == pytest.approx(2 * start.rat_rll_p) and g.rat_pit_p == pytest.approx(2 * start.rat_pit_p)
    assert g.rat_yaw_p == pytest.approx(start.rat_yaw_p / 2) and g.rat_yaw_i == pytest.approx(start.rat_yaw_i / 2)
    assert g.ang_rll_p == start.ang_rll_p and g.rat_rll_d == start.rat_rll_d
    h = tuning.scaled_gains("hybrid", HybridGains(), np.r_[np.zeros(6), 1.0, np.zeros(5)])
    assert h.kp == pytest.approx((2.4, 2.4, 2.0))
    assert len(tuning.KNOBS["hybrid"]) == len(tuning.KNOBS["cascade_pid"]) == 12


def test_both_controllers_get_the_same_procedure_and_their_gains_costs_and_margins(tuned, quad):
    for name, result in tuned.items():
        assert result.controller == name and result.tuning == "matched"
        assert result.procedure == tuning.PROCEDURE and result.environment == "penstock"
        assert result.budget == BUDGET and result.evaluations == BUDGET  # the same budget for both
        assert result.cost <= result.start_cost + 1e-9  # the defaults are a candidate: never worse
        assert set(result.cost_terms) == {"north", "east", "down", "yaw", "roll", "pitch", "effort"}
        assert sum(result.cost_terms.values()) == pytest.approx(result.cost)
        assert result.gains and result.knobs and len(result.knobs) == 12
        margins = result.margins
        assert set(margins.gain_tests) == {"x1.5", "x2"}
        assert margins.accepted and margins.gain_tests["x1.5"]["passed"]
        assert margins.delay_margin_s >= tuning.ACCEPT_DELAY_S
        # every stated plant variant flown by the accepted gains (the robustness re-runs' set)
        assert list(margins.plant_tests) == ["mass-20%", "mass+20%", "inertia-40%", "inertia+40%", "motor-lag x2",
                                             "delay+20ms"]
        assert all(t["passed"] and t["cost_ratio"] > 0 for t in margins.plant_tests.values())
        assert tuning.TuningResult.from_dict(result.to_dict()).margins == margins
    rebuilt = tuning.build_controller("hybrid", quad, tuning.gains_from_flat("hybrid", quad, tuned["hybrid"].gains))
    assert isinstance(rebuilt, HybridABS)
    assert tuning.flight_cost(tuning.make_problem(quad, tuning.environment("penstock")), rebuilt)[0] == pytest.approx(
        tuned["hybrid"].cost)


def test_tuning_is_deterministic(quad, tuned):
    again = tuning.tune("cascade_pid", quad, tuning.environment("penstock"), budget=BUDGET)
    assert again.to_dict() == tuned["cascade_pid"].to_dict()


def test_an_unstable_candidate_is_priced_as_diverged(quad):
    problem = tuning.make_problem(quad, tuning.environment("calm"))
    wild = CascadePID(quad, CascadeGains(rat_rll_p=5.0, rat_pit_p=5.0, rat_rll_d=0.5, rat_pit_d=0.5,
                                         thr_hover=quad.hover_throttle))
    cost, terms = tuning.flight_cost(problem, wild)
    assert cost == tuning.DIVERGED_COST and terms["diverged"]


def test_the_cache_returns_what_a_fresh_run_gives_and_survives_a_bad_file(quad, tmp_path, monkeypatch, caplog):
    monkeypatch.setenv("FLIGHTLOG_CACHE_DIR", str(tmp_path))
    env = tuning.environment("calm")
    fresh = tuning.matched_tuning("hybrid", quad, env, budget=6)
    path = tuning.cache_path(quad, env)
    assert path.is_file() and path.parent == tmp_path / "tuning"
    data = json.loads(path.read_text())
    assert data["controllers"]["hybrid"]["result"]["gains"] == fresh.gains  # readable by a person
    assert tuning.matched_tuning("hybrid", quad, env, budget=6) == fresh
    assert tuning.matched_tuning("hybrid", quad, env, budget=6, use_cache=False) == fresh
    path.write_text("{ not json")
    assert tuning.matched_tuning("hybrid", quad, env, budget=6) == fresh
    assert "tuning cache not read" in caplog.text
    other = tuning.matched_tuning("hybrid", quad, env, budget=7)  # another budget: another entry, not this one
    assert other.budget == 7


def test_controller_for_says_which_tuning_it_used(quad, monkeypatch, tmp_path):
    ctrl, record = tuning.controller_for("cascade-pid", quad, "as_logged", params={"ATC_RAT_RLL_P": 0.2})
    assert record.tuning == "as_logged" and ctrl.gains.rat_rll_p == 0.2
    with pytest.raises(ValueError, match="unknown tuning"):
        tuning.controller_for("hybrid", quad, "best")
    ctrl, record = tuning.controller_for("as-flown", quad, "matched")
    assert record.tuning == "as_logged"  # not a tuned controller: flies the log's gains and says so


def test_tune_command_prints_both_controllers(tmp_path):
    out = tmp_path / "tune.json"
    proc = subprocess.run([sys.executable, "-m", "flightlog", "tune", "--environment", "calm", "--budget", "5",
                           "--json", "-o", str(out)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(out.read_text())
    assert [c["controller"] for c in doc["controllers"]] == ["hybrid", "cascade_pid"]
    for c in doc["controllers"]:
        assert c["gains"] and c["cost"] is not None and c["budget"] == 5 and c["margins"]["gain_tests"]
    assert "cached in" in proc.stderr
    bad = subprocess.run([sys.executable, "-m", "flightlog", "tune", "--controller", "as-flown"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "tunes hybrid, cascade_pid" in bad.stderr
