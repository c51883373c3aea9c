"""Tuning parity: one documented procedure gives every controller its gains for a vehicle.

A comparison of controllers means something only when each flies gains chosen the same way.
``as_logged`` is what a controller flies without tuning: the cascade PID the log's ATC_* / PSC_*
(ArduPilot 4.5 defaults where a parameter is absent; a simulated mission logs the defaults), the
hybrid its DESIGN.md defaults (a log has no hybrid gains). ``matched`` runs the procedure below
on the vehicle, the same for every controller:

1. **Test set.** One continuous 46 s flight at the working height (:func:`test_reference`):
   6 s to settle (not scored), then a 1 m step north (8 s), a 1 m step up (6 s), a 6 m
   minimum-jerk move north in 6 s with 4 s to stop, a 2 m minimum-jerk climb in 4 s with 2 s to
   stop, and 10 s of hover, heading held (as in the penstock mission), all in the environment's
   disturbances and sensor model (:class:`TuningEnvironment`), drawn once from the procedure's
   seed so every candidate flies the same gusts and noise.
2. **Cost.** For each scored segment the time-weighted mean absolute error
   ``ITAE / integral(t dt)`` (t from the segment's start: late and lingering errors weigh
   more) of north, east and down position (per 0.1 m) and yaw (per deg) against the reference,
   and of roll and pitch (per deg) against the controller's own attitude target, all from the
   true state; the segments' mean; plus the RMS of the normalised roll/pitch/yaw outputs per
   0.1 (effort: noise the controller passes to the motors). A flight that leaves 60 deg of tilt
   or 20 m of position error costs :data:`DIVERGED_COST`.
3. **Search.** Twelve gain groups per controller (:data:`KNOBS`), each scaled by a factor
   ``2^k`` with ``k`` in [-4, 4] from the controller's defaults, searched by CMA-ES
   (:mod:`flightlog.replay.optimize`, step 1 = a factor of 2, seed :data:`DEFAULT_SEED`) with
   the same budget of evaluations for every controller (:data:`DEFAULT_BUDGET`); the defaults
   are the first candidate.
4. **Margins.** Candidates are taken best first (all of them if need be) until one passes the
   robustness tests: the test set still flown (not diverged, cost at most
   :data:`STABLE_COST_RATIO` x its own) with
   the attitude loop gain x1.5 (plant inertia / 1.5: the torque each output produces x1.5, the
   gain-margin test at the plant input) and on the plant off by the design's stated amounts
   (:data:`ACCEPT_VARIANTS`, the robustness re-runs' variants: mass -+20 %, inertia -+40 %, motor
   lag x2, 20 ms more measurement delay), the controller keeping the nominal vehicle. For the
   chosen gains the record also holds the x2 gain test and the delay margin (largest extra delay
   still passing, by bisection to one step).

The result (:class:`TuningResult`: gains, cost and its terms, budget, margins) is stored with
every run that used it. Deterministic: the same vehicle, environment and seed give the same
gains. :func:`matched_tuning` caches results per vehicle in a JSON file the user can read
(:func:`cache_dir`); the cache is never needed for correctness (a missing, stale or unreadable
file is recomputed).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from flightlog.errors import UsageError
from flightlog.replay.controllers.base import (
    MODE_POSITION, O_OUT_ROLL, O_ROLL_D, R_AN, R_MODE, R_PN, R_SIZE, R_VN, R_YAW, Controller, flat_gains,
)
from flightlog.replay.controllers.cascade_pid import CascadeGains, CascadePID
from flightlog.replay.controllers.hybrid_abs import HybridABS, HybridGains
from flightlog.replay.disturbances import DisturbanceSet, DrydenWind, GroundEffect, RotorWashRecirculation
from flightlog.replay.optimize import cma_es
from flightlog.replay.plant import S_PN, S_ROLL, initial_state
from flightlog.replay.variants import STANDARD_VARIANTS
from flightlog.replay.scenarios import PipeGeometry, penstock_disturbances
from flightlog.replay.sensors import IDEAL, OUTDOOR, PENSTOCK, SensorModel
from flightlog.replay.simulate import DEFAULT_DT_S, PreparedRun, Reference, prepare_run, run_prepared
from flightlog.replay.vehicle import VehicleParams

logger = logging.getLogger(__name__)

PROCEDURE = "flightlog.tuning/2"
TUNINGS = ("as_logged", "matched")
TUNED_CONTROLLERS = ("hybrid", "cascade_pid")
DEFAULT_BUDGET = 160
DEFAULT_SEED = 12
DIVERGED_COST = 1000.0
STABLE_COST_RATIO = 3.0
GAIN_TEST_FACTORS = (1.5, 2.0)
ACCEPT_DELAY_S = 0.02
#: the plant variants every accepted candidate must fly (the robustness re-runs' standard set)
ACCEPT_VARIANTS = tuple(v for v in STANDARD_VARIANTS if not v.nominal)
MAX_DELAY_MARGIN_S = 0.2
LOG2_BOUND = 4.0
#: error scales of the cost: m for positions, deg for angles; effort per 0.1 of normalised output
POSITION_SCALE_M = 0.1
ANGLE_SCALE_DEG = 1.0
EFFORT_SCALE = 0.1
EFFORT_WEIGHT = 1.0
#: samples per second used by the cost
COST_RATE_HZ = 100.0
WORK_HEIGHT_M = 9.0


@dataclass(frozen=True)
class Knob:
    """A group of gains scaled together: ``(field, index or None)`` of the gains dataclass."""

    name: str
    fields: tuple[tuple[str, int | None], ...]


def _pair(name: str, axes=(0, 1)) -> tuple[tuple[str, int | None], ...]:
    return tuple((name, i) for i in axes)


#: the gain groups the procedure searches, twelve per controller
KNOBS: dict[str, tuple[Knob, ...]] = {
    "hybrid": (
        Knob("c1_roll_pitch", _pair("c1")), Knob("c2_roll_pitch", _pair("c2")), Knob("beta_roll_pitch", _pair("beta")),
        Knob("c1_yaw", (("c1", 2),)), Knob("c2_yaw", (("c2", 2),)), Knob("beta_yaw", (("beta", 2),)),
        Knob("kp_ne", _pair("kp")), Knob("kd_ne", _pair("kd")), Knob("ki_ne", _pair("ki")),
        Knob("kp_d", (("kp", 2),)), Knob("kd_d", (("kd", 2),)), Knob("ki_d", (("ki", 2),)),
    ),
    "cascade_pid": (
        Knob("ang_roll_pitch_p", (("ang_rll_p", None), ("ang_pit_p", None))),
        Knob("rat_roll_pitch_p", (("rat_rll_p", None), ("rat_pit_p", None))),
        Knob("rat_roll_pitch_i", (("rat_rll_i", None), ("rat_pit_i", None))),
        Knob("rat_roll_pitch_d", (("rat_rll_d", None), ("rat_pit_d", None))),
        Knob("ang_yaw_p", (("ang_yaw_p", None),)), Knob("rat_yaw_p_i", (("rat_yaw_p", None), ("rat_yaw_i", None))),
        Knob("posxy_p", (("posxy_p", None),)), Knob("velxy_p", (("velxy_p", None),)),
        Knob("velxy_i", (("velxy_i", None),)), Knob("posz_p", (("posz_p", None),)),
        Knob("velz_p", (("velz_p", None),)), Knob("accz_p_i", (("accz_p", None), ("accz_i", None))),
    ),
}


@dataclass(frozen=True)
class TuningEnvironment:
    """Where the test set is flown.

    Attributes
    ----------
    name : str
    disturbances : DisturbanceSet
    sensors : SensorModel
    flow_heading_ned : tuple of 3 floats or None
        Direction of the pipe's flow (the chimney follows it); None outdoors.
    pipe : PipeGeometry or None
        For ceiling and wall clearances (a horizontal stretch of the pipe).
    """

    name: str
    disturbances: DisturbanceSet
    sensors: SensorModel
    flow_heading_ned: tuple[float, float, float] | None = None
    pipe: PipeGeometry | None = None

    def describe(self) -> dict:
        return {"name": self.name, "disturbances": self.disturbances.describe(), "sensors": self.sensors.describe(),
                "flow_heading_ned": self.flow_heading_ned,
                "pipe_diameter_m": None if self.pipe is None else self.pipe.diameter_m}


def environment(name: str) -> TuningEnvironment:
    """A named environment: ``penstock`` (the penstock's calibrated disturbances and sensors, a
    horizontal stretch of the 12.4 m pipe), ``outdoor`` (5 m/s Dryden wind, GPS sensors; used
    for real logs), ``calm`` (no disturbance, ideal sensors)."""
    if name == "penstock":
        pipe = PipeGeometry()
        return TuningEnvironment("penstock", penstock_disturbances(pipe), PENSTOCK, (1.0, 0.0, 0.0), pipe)
    if name == "outdoor":
        return TuningEnvironment("outdoor", DisturbanceSet((DrydenWind(mean_speed_mps=5.0),
                                                            RotorWashRecirculation(pipe_diameter_m=None),
                                                            GroundEffect())), OUTDOOR)
    if name == "calm":
        return TuningEnvironment("calm", DisturbanceSet(()), IDEAL)
    raise UsageError(f"unknown tuning environment {name!r}; known: penstock, outdoor, calm")


def environment_of(scenario) -> TuningEnvironment:
    """The environment of a scenario (``flightlog.replay.scenarios.Scenario``): its disturbances
    and sensor model, in a horizontal stretch of its pipe (flow along it) when it has one."""
    pipe = scenario.pipe
    return TuningEnvironment(scenario.name, scenario.disturbances, scenario.sensors,
                             (1.0, 0.0, 0.0) if pipe is not None else None, pipe)


@dataclass(frozen=True)
class Margins:
    """Robustness of the chosen gains (module docstring, step 4).

    Attributes
    ----------
    gain_tests : dict
        ``{"x1.5": {"passed", "cost_ratio"}, "x2": ...}``: the attitude loop gain raised.
    delay_margin_s : float
        Largest extra measurement delay that still passes, s (capped at 0.2 s).
    accepted : bool
        Whether the gains passed the acceptance tests (x1.5 gain and every plant variant); False
        only when no candidate did (the defaults are then kept and this says so).
    plant_tests : dict
        ``{"mass-20%": {"passed", "cost_ratio"}, ...}``: the test flight on each of
        :data:`ACCEPT_VARIANTS` (cost ratio to the nominal plant's).
    """

    gain_tests: dict
    delay_margin_s: float
    accepted: bool
    plant_tests: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"gain_tests": self.gain_tests, "delay_margin_s": self.delay_margin_s, "accepted": self.accepted,
                "plant_tests": self.plant_tests}


@dataclass(frozen=True)
class TuningResult:
    """How one controller's gains were chosen, stored with every run that flies them.

    ``tuning`` is ``"as_logged"`` (no procedure: ``cost`` and ``margins`` are None unless the
    result was evaluated) or ``"matched"``.
    """

    controller: str
    tuning: str
    gains: dict
    procedure: str = PROCEDURE
    environment: str = ""
    vehicle: str = ""
    knobs: dict = field(default_factory=dict)
    cost: float | None = None
    start_cost: float | None = None
    cost_terms: dict = field(default_factory=dict)
    budget: int = 0
    evaluations: int = 0
    margin_evaluations: int = 0
    seed: int = DEFAULT_SEED
    margins: Margins | None = None
    candidates_rejected: int = 0

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["margins"] = self.margins.to_dict() if self.margins is not None else None
        return out

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "TuningResult":
        values = dict(data)
        margins = values.pop("margins", None)
        known = {f.name for f in dataclasses.fields(cls)}
        values = {k: v for k, v in values.items() if k in known}
        return cls(**values, margins=Margins(**margins) if margins else None)


# ---------------------------------------------------------------------------- gains and controllers

def default_gains(controller: str, vehicle: VehicleParams):
    """The starting gains: the hybrid's DESIGN.md defaults, the cascade's ArduPilot 4.5 defaults
    with the vehicle's hover throttle."""
    if controller == "hybrid":
        return HybridGains()
    if controller == "cascade_pid":
        return CascadeGains(thr_hover=vehicle.hover_throttle)
    raise UsageError(f"tuning: no procedure for controller {controller!r}; tuned: {', '.join(TUNED_CONTROLLERS)}")


def scaled_gains(controller: str, start, log2_factors: np.ndarray):
    """``start`` with each knob's gains multiplied by ``2 ** log2_factors[i]``."""
    changes: dict[str, Any] = {}
    for knob, k in zip(KNOBS[controller], log2_factors):
        factor = float(2.0 ** k)
        for name, index in knob.fields:
            value = changes.get(name, getattr(start, name))
            if index is None:
                changes[name] = float(value) * factor
            else:
                items = list(value)
                items[index] = float(items[index]) * factor
                changes[name] = tuple(items)
    return dataclasses.replace(start, **changes)


def build_controller(controller: str, vehicle: VehicleParams, gains) -> Controller:
    """The controller ``controller`` on ``vehicle`` with ``gains`` (a HybridGains or CascadeGains)."""
    if controller == "hybrid":
        return HybridABS(vehicle, gains)
    if controller == "cascade_pid":
        return CascadePID(vehicle, gains)
    raise UsageError(f"tuning: no procedure for controller {controller!r}")


def gains_from_flat(controller: str, vehicle: VehicleParams, flat: Mapping[str, float]):
    """Inverse of :func:`flightlog.replay.controllers.base.flat_gains` for the tuned controllers."""
    start = default_gains(controller, vehicle)
    changes: dict[str, Any] = {}
    for f in dataclasses.fields(start):
        value = getattr(start, f.name)
        if isinstance(value, tuple):
            labels = f.metadata.get("axes", ("roll", "pitch", "yaw"))
            keys = [f"{f.name}_{label}" for label in labels]
            if all(k in flat for k in keys):
                changes[f.name] = tuple(float(flat[k]) for k in keys)
        elif isinstance(value, (int, float)) and not isinstance(value, bool) and f.name in flat:
            changes[f.name] = float(flat[f.name])
    return dataclasses.replace(start, **changes)


# ---------------------------------------------------------------------------- the test set

#: (name, start_s, end_s) of the scored segments of the test flight
SEGMENTS = (("settle", 0.0, 6.0), ("step north 1 m", 6.0, 14.0), ("step up 1 m", 14.0, 20.0),
            ("move north 6 m", 20.0, 30.0), ("climb 2 m", 30.0, 36.0), ("hover", 36.0, 46.0))


def _quintic(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x * x)


def test_reference(env: TuningEnvironment, dt_s: float = DEFAULT_DT_S, height_m: float = WORK_HEIGHT_M) -> Reference:
    """The test flight of the procedure (module docstring) as a Reference."""
    end = SEGMENTS[-1][2]
    n = int(round(end / dt_s))
    t = np.arange(n) * dt_s
    values = np.zeros((n, R_SIZE))
    move = 6.0 * _quintic((t - 20.0) / 6.0)
    climb = 2.0 * _quintic((t - 30.0) / 4.0)
    values[:, R_PN] = np.where(t >= 6.0, 1.0, 0.0) + move
    values[:, R_PN + 2] = -(height_m + np.where(t >= 14.0, 1.0, 0.0) + climb)
    for axis, profile in ((0, move), (2, -climb)):
        vel = np.gradient(profile, dt_s)
        values[:, R_VN + axis] = vel
        values[:, R_AN + axis] = np.gradient(vel, dt_s)
    values[:, R_YAW] = 0.0
    values[:, R_MODE] = MODE_POSITION
    up = -values[:, R_PN + 2]
    tangent = None
    clearance = None
    if env.flow_heading_ned is not None:
        tangent = np.tile(np.asarray(env.flow_heading_ned, dtype=np.float64), (n, 1))
    if env.pipe is not None:
        clearance = env.pipe.clearance(np.zeros(n), up, np.zeros(n))
    return Reference(t, values, np.ones(n, dtype=bool), tangent, clearance)


def hover_state(height_m: float, vehicle: VehicleParams) -> np.ndarray:
    """At rest at ``height_m`` with the rotors at hover speed."""
    return initial_state(position_ned_m=(0.0, 0.0, -height_m), rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)


@dataclass(frozen=True)
class Problem:
    """A prepared test flight: the draw of disturbances and sensor errors, fixed for every
    candidate, and what the cost needs."""

    vehicle: VehicleParams
    environment: TuningEnvironment
    prepared: PreparedRun
    x0: np.ndarray
    record_every: int
    seed: int


def make_problem(vehicle: VehicleParams, env: TuningEnvironment, *, seed: int = DEFAULT_SEED,
                 plant: VehicleParams | None = None, extra_delay_s: float = 0.0,
                 dt_s: float = DEFAULT_DT_S) -> Problem:
    """The test flight on ``plant`` (default: the vehicle itself) in ``env``, drawn from ``seed``.

    ``plant`` differs from ``vehicle`` (the controller's model) in the margin tests and the
    robustness re-runs; ``extra_delay_s`` adds measurement delay.
    """
    plant = plant or vehicle
    reference = test_reference(env, dt_s)
    sensors = env.sensors.with_delay(extra_delay_s) if extra_delay_s else env.sensors
    prepared = prepare_run(plant, reference, disturbances=env.disturbances, sensors=sensors,
                           rng=np.random.default_rng(seed))
    record_every = max(1, int(round(1.0 / (COST_RATE_HZ * dt_s))))
    return Problem(vehicle, env, prepared, hover_state(WORK_HEIGHT_M, plant), record_every, seed)


def _wrap_deg(values: np.ndarray) -> np.ndarray:
    return (values + 180.0) % 360.0 - 180.0


def flight_cost(problem: Problem, controller: Controller) -> tuple[float, dict]:
    """(cost, terms) of ``controller`` on the test flight (module docstring, step 2)."""
    result = run_prepared(controller, problem.prepared, x0=problem.x0, record_every=problem.record_every)
    ref = problem.prepared.reference
    idx = np.arange(0, len(ref.time_s), problem.record_every)[:len(result.time_s)]
    t = result.time_s
    state = result.state
    out = result.output
    if not np.all(np.isfinite(state)) or not np.all(np.isfinite(out)):
        return DIVERGED_COST, {"diverged": True}
    pos_err = ref.values[idx, R_PN:R_PN + 3] - state[:, S_PN:S_PN + 3]
    tilt = np.degrees(np.abs(state[:, S_ROLL:S_ROLL + 2]))
    if tilt.max() > 60.0 or np.abs(pos_err).max() > 20.0:
        return DIVERGED_COST, {"diverged": True}
    errors = {
        "north": np.abs(pos_err[:, 0]) / POSITION_SCALE_M,
        "east": np.abs(pos_err[:, 1]) / POSITION_SCALE_M,
        "down": np.abs(pos_err[:, 2]) / POSITION_SCALE_M,
        "yaw": np.abs(_wrap_deg(np.degrees(ref.values[idx, R_YAW] - state[:, S_ROLL + 2]))) / ANGLE_SCALE_DEG,
        "roll": np.abs(_wrap_deg(np.degrees(out[:, O_ROLL_D] - state[:, S_ROLL]))) / ANGLE_SCALE_DEG,
        "pitch": np.abs(_wrap_deg(np.degrees(out[:, O_ROLL_D + 1] - state[:, S_ROLL + 1]))) / ANGLE_SCALE_DEG,
    }
    terms: dict[str, float] = {}
    for name, err in errors.items():
        per_segment = []
        for _, start, end in SEGMENTS[1:]:
            inside = (t >= start) & (t < end)
            weight = t[inside] - start
            per_segment.append(float(np.sum(weight * err[inside]) / max(np.sum(weight), 1e-12)))
        terms[name] = float(np.mean(per_segment))
    scored = t >= SEGMENTS[1][1]
    effort = float(np.sqrt(np.mean(np.sum(out[scored, O_OUT_ROLL:O_OUT_ROLL + 3] ** 2, axis=1))))
    terms["effort"] = EFFORT_WEIGHT * effort / EFFORT_SCALE
    return float(sum(terms.values())), terms


# ---------------------------------------------------------------------------- the procedure

def _passes(cost: float, nominal: float) -> bool:
    return cost < DIVERGED_COST and cost <= STABLE_COST_RATIO * nominal


def _gain_test(controller: str, vehicle: VehicleParams, gains, env: TuningEnvironment, factor: float,
               seed: int, nominal: float) -> tuple[bool, float]:
    plant = dataclasses.replace(vehicle, inertia_kg_m2=tuple(i / factor for i in vehicle.inertia_kg_m2))
    cost, _ = flight_cost(make_problem(vehicle, env, seed=seed, plant=plant), build_controller(controller, vehicle, gains))
    return _passes(cost, nominal), cost / nominal


def _delay_test(controller: str, vehicle: VehicleParams, gains, env: TuningEnvironment, delay_s: float,
                seed: int, nominal: float) -> bool:
    cost, _ = flight_cost(make_problem(vehicle, env, seed=seed, extra_delay_s=delay_s),
                          build_controller(controller, vehicle, gains))
    return _passes(cost, nominal)


def _plant_tests(controller: str, vehicle: VehicleParams, gains, env: TuningEnvironment, seed: int,
                 nominal: float, stop_at_failure: bool) -> tuple[dict, int]:
    """The test flight on each of :data:`ACCEPT_VARIANTS` (the controller keeps ``vehicle``):
    ``({variant: {"passed", "cost_ratio"}}, evaluations)``; stops at the first failure when asked."""
    out: dict = {}
    for variant in ACCEPT_VARIANTS:
        problem = make_problem(vehicle, env, seed=seed, plant=variant.plant(vehicle), extra_delay_s=variant.extra_delay_s)
        cost, _ = flight_cost(problem, build_controller(controller, vehicle, gains))
        out[variant.name] = {"passed": bool(_passes(cost, nominal)), "cost_ratio": float(cost / nominal)}
        if stop_at_failure and not out[variant.name]["passed"]:
            break
    return out, len(out)


def delay_margin_s(controller: str, vehicle: VehicleParams, gains, env: TuningEnvironment, seed: int,
                   nominal: float, dt_s: float = DEFAULT_DT_S) -> tuple[float, int]:
    """(largest extra delay that passes, evaluations used): bisection over whole steps up to
    :data:`MAX_DELAY_MARGIN_S` (0 if even one step fails)."""
    lo, hi = 0, int(round(MAX_DELAY_MARGIN_S / dt_s))
    used = 1
    if _delay_test(controller, vehicle, gains, env, hi * dt_s, seed, nominal):
        return hi * dt_s, used
    while hi - lo > 1:
        mid = (lo + hi) // 2
        used += 1
        if _delay_test(controller, vehicle, gains, env, mid * dt_s, seed, nominal):
            lo = mid
        else:
            hi = mid
    return lo * dt_s, used


def tune(controller: str, vehicle: VehicleParams, env: TuningEnvironment, *, budget: int = DEFAULT_BUDGET,
         seed: int = DEFAULT_SEED) -> TuningResult:
    """Run the procedure (module docstring) for one controller; deterministic in ``seed``."""
    start = default_gains(controller, vehicle)
    knobs = KNOBS[controller]
    problem = make_problem(vehicle, env, seed=seed)

    def cost(log2_factors: np.ndarray) -> float:
        return flight_cost(problem, build_controller(controller, vehicle, scaled_gains(controller, start, log2_factors)))[0]

    n = len(knobs)
    search = cma_es(cost, np.zeros(n), sigma0=1.0, lower=np.full(n, -LOG2_BOUND), upper=np.full(n, LOG2_BOUND),
                    budget=budget, seed=seed)
    start_cost = search.evaluations[0].cost
    margin_evals = 0
    chosen = None
    rejected = 0
    for candidate in search.ranked():
        if candidate.cost >= DIVERGED_COST:
            break
        gains = scaled_gains(controller, start, candidate.x)
        passed_gain, _ = _gain_test(controller, vehicle, gains, env, GAIN_TEST_FACTORS[0], seed, candidate.cost)
        margin_evals += 1
        passed_plants = False
        if passed_gain:
            plant_tests, used = _plant_tests(controller, vehicle, gains, env, seed, candidate.cost, True)
            margin_evals += used
            passed_plants = all(t["passed"] for t in plant_tests.values()) and len(plant_tests) == len(ACCEPT_VARIANTS)
        if passed_gain and passed_plants:
            chosen = candidate
            break
        rejected += 1
    accepted = chosen is not None
    if chosen is None:
        chosen = search.evaluations[0]
    gains = scaled_gains(controller, start, chosen.x)
    nominal, terms = flight_cost(problem, build_controller(controller, vehicle, gains))
    gain_tests = {}
    for factor in GAIN_TEST_FACTORS:
        passed, ratio = _gain_test(controller, vehicle, gains, env, factor, seed, nominal)
        margin_evals += 1
        gain_tests[f"x{factor:g}"] = {"passed": bool(passed), "cost_ratio": float(ratio)}
    margin, used = delay_margin_s(controller, vehicle, gains, env, seed, nominal)
    margin_evals += used
    plant_tests, used = _plant_tests(controller, vehicle, gains, env, seed, nominal, False)
    margin_evals += used
    return TuningResult(
        controller=controller, tuning="matched", gains=flat_gains(gains), environment=env.name, vehicle=vehicle.name,
        knobs={k.name: float(2.0 ** x) for k, x in zip(knobs, chosen.x)}, cost=float(nominal),
        start_cost=float(start_cost), cost_terms=terms, budget=budget, evaluations=len(search.evaluations),
        margin_evaluations=margin_evals, seed=seed, margins=Margins(gain_tests, float(margin), accepted, plant_tests),
        candidates_rejected=rejected)


def as_logged(controller: Controller) -> TuningResult:
    """The record of a run that flies its gains untuned."""
    gains = getattr(controller, "gains", None)
    return TuningResult(controller=controller.name, tuning="as_logged",
                        gains=flat_gains(gains) if dataclasses.is_dataclass(gains) else {}, procedure="")


# ---------------------------------------------------------------------------- cache

CACHE_SCHEMA = "flightlog.tuning-cache/1"


def cache_dir() -> Path:
    """``$FLIGHTLOG_CACHE_DIR/tuning``, else ``$XDG_CACHE_HOME/flightlog/tuning``, else
    ``~/.cache/flightlog/tuning``."""
    root = os.environ.get("FLIGHTLOG_CACHE_DIR")
    if root:
        return Path(root) / "tuning"
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "flightlog" / "tuning"


def _digest(material: Mapping[str, Any]) -> str:
    return hashlib.sha256(json.dumps(material, sort_keys=True, default=str).encode()).hexdigest()


def cache_path(vehicle: VehicleParams, env: TuningEnvironment) -> Path:
    """The cache file of ``vehicle`` in ``env``: one file per vehicle and environment, one entry
    per controller."""
    slug = re.sub(r"[^A-Za-z0-9_.-]+", "-", vehicle.name).strip("-")[:40] or "vehicle"
    digest = _digest({"procedure": PROCEDURE, "vehicle": vehicle.to_dict(), "environment": env.describe()})
    return cache_dir() / f"{slug}-{env.name}-{digest[:12]}.json"


def _entry_key(controller: str, vehicle: VehicleParams, env: TuningEnvironment, budget: int, seed: int) -> str:
    return _digest({"procedure": PROCEDURE, "controller": controller, "vehicle": vehicle.to_dict(),
                    "environment": env.describe(), "budget": budget, "seed": seed,
                    "start": flat_gains(default_gains(controller, vehicle))})


def _read_cache(path: Path) -> dict:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        if not isinstance(data, dict) or data.get("schema") != CACHE_SCHEMA or not isinstance(data.get("controllers"), dict):
            logger.warning("%s: not a tuning cache of this version; tuning again", path)
            return {}
        return data
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        logger.warning("%s: tuning cache not read (%s); tuning again", path, exc)
        return {}


def _cached_result(data: Mapping, controller: str, key: str) -> TuningResult | None:
    entry = data.get("controllers", {}).get(controller) if data else None
    if not isinstance(entry, dict) or entry.get("key") != key:
        return None
    try:
        return TuningResult.from_dict(entry["result"])
    except (KeyError, TypeError, ValueError) as exc:
        logger.warning("tuning cache entry for %s not usable (%s); tuning again", controller, exc)
        return None


def _write_cache(path: Path, vehicle: VehicleParams, env: TuningEnvironment, controller: str, key: str,
                 result: TuningResult) -> None:
    data = _read_cache(path) or {"schema": CACHE_SCHEMA, "procedure": PROCEDURE, "vehicle": vehicle.to_dict(),
                                 "environment": env.describe(), "controllers": {}}
    data["controllers"][controller] = {"key": key, "result": result.to_dict()}
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True, default=float) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        logger.warning("%s: tuning cache not written (%s)", path, exc)


def matched_tuning(controller: str, vehicle: VehicleParams, env: TuningEnvironment, *,
                   budget: int = DEFAULT_BUDGET, seed: int = DEFAULT_SEED, use_cache: bool = True) -> TuningResult:
    """:func:`tune`, through the per-vehicle cache (module docstring)."""
    key = _entry_key(controller, vehicle, env, budget, seed)
    path = cache_path(vehicle, env)
    if use_cache:
        cached = _cached_result(_read_cache(path), controller, key)
        if cached is not None:
            return cached
    began = time.perf_counter()
    result = tune(controller, vehicle, env, budget=budget, seed=seed)
    logger.info("tuned %s for %s in %.1f s (%d + %d evaluations)", controller, vehicle.name,
                time.perf_counter() - began, result.evaluations, result.margin_evaluations)
    if use_cache:
        _write_cache(path, vehicle, env, controller, key, result)
    return result


def controller_for(name: str, vehicle: VehicleParams, tuning: str, *, params: Mapping[str, float] | None = None,
                   env: TuningEnvironment | None = None, use_cache: bool = True) -> tuple[Controller, TuningResult]:
    """The controller ``name`` for ``vehicle`` under ``tuning`` and the record of its tuning.

    ``as_logged``: the registry's controller (``params``: the log's PARM). ``matched``: the
    procedure's gains for the hybrid and the cascade PID (other controllers fly as logged, and
    the record says ``as_logged``).
    """
    from flightlog.replay.registry import canonical_name, make_controller

    if tuning not in TUNINGS:
        raise UsageError(f"--tuning: unknown tuning {tuning!r}; known: {', '.join(TUNINGS)}")
    canonical = canonical_name(name)
    if tuning == "matched" and canonical in TUNED_CONTROLLERS:
        result = matched_tuning(canonical, vehicle, env or environment("penstock"), use_cache=use_cache)
        return build_controller(canonical, vehicle, gains_from_flat(canonical, vehicle, result.gains)), result
    ctrl = make_controller(canonical, vehicle, params)
    return ctrl, as_logged(ctrl)


def format_tuning(result: TuningResult | Mapping[str, Any]) -> str:
    """One line: which tuning, and for ``matched`` the cost, budget and margins."""
    r = result if isinstance(result, TuningResult) else TuningResult.from_dict(result)
    if r.tuning != "matched":
        return f"{r.controller}: as_logged (the controller's own gains, untuned)"
    m = r.margins
    margin = ""
    if m is not None:
        tests = ", ".join(f"gain {k} {'ok' if v['passed'] else 'FAILS'}" for k, v in m.gain_tests.items())
        if m.plant_tests:
            failed = [k for k, v in m.plant_tests.items() if not v["passed"]]
            tests += (f", plant variants {'all ok' if not failed else 'FAIL: ' + ', '.join(failed)}"
                      f" ({len(m.plant_tests)})")
        margin = f"; {tests}, delay margin {m.delay_margin_s * 1000:.1f} ms" + ("" if m.accepted else
                                                                            " (NO candidate passed: defaults kept)")
    return (f"{r.controller}: matched in the {r.environment} environment (cost {r.start_cost:.3g} -> {r.cost:.3g}, "
            f"{r.evaluations} + {r.margin_evaluations} evaluations{margin})")
