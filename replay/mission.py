"""Fly a scenario end to end: reference, closed loop, log frames, truth.

:func:`fly` runs a :class:`~flightlog.replay.scenarios.Scenario` with a named controller and a seed and
returns a :class:`Mission`: the simulation, its ArduPilot-shaped frames (with PARM, MSG, VER,
MODE, ARM and EV records), the :class:`~flightlog.log.FlightLog` over them and the truth
(phases with the boundaries defined as ``flightlog.evaluation.phases`` defines them, applied to the true
state). :func:`write_mission` writes the ``.bin`` and the ``.truth.json`` beside it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from flightlog.ardupilot import EV_ARMED, EV_DISARMED, EV_LAND_COMPLETE, EV_NOT_LANDED
from flightlog.evaluation.phases import PhaseParameters
from flightlog.jsonout import json_safe
from flightlog.log import FlightLog
from flightlog.replay.controllers.as_flown import AsFlown
from flightlog.replay.controllers.cascade_pid import CascadeGains, CascadePID
from flightlog.replay.frames import (
    FIRST_RECORD_S, FRAME_BANNERS, EventRecord, flight_log, mission_frames, state_frames, vehicle_params_as_parm,
)
from flightlog.replay.plant import S_PD, S_PN, S_ROLL, initial_state
from flightlog.replay.tuning import TuningEnvironment, controller_for, environment_of
from flightlog.replay.scenarios import Scenario
from flightlog.replay.simulate import DEFAULT_DT_S, LIFTOFF_HEIGHT_M, SENSED_SIZE, Reference, SimulationResult, simulate
from flightlog.replay.vehicle import VehicleParams, vehicle_as_params

#: truth-phase thresholds: the defaults of flightlog.evaluation.phases
PHASE_PARAMETERS = PhaseParameters()
MIN_FLIGHT_HEIGHT_M = PHASE_PARAMETERS.liftoff_height_m
PHASE_LEAD_S = PHASE_PARAMETERS.takeoff_lead_s
LOG_RATE_HZ = 10.0


@dataclass(frozen=True)
class Mission:
    """A flown scenario: simulation, frames, log and truth."""

    scenario: Scenario
    controller: str
    seed: int
    reference: Reference
    result: SimulationResult
    frames: dict[str, pd.DataFrame]
    truth: dict

    def log(self) -> FlightLog:
        return flight_log(self.frames, label=f"<simulated {self.scenario.name} {self.controller} seed {self.seed}>")


def _settle_time(result: SimulationResult, liftoff_s: float, end_s: float) -> float:
    """End of the initial ascent on the true height, by ``flightlog.evaluation.phases``' rule: the
    climb rate (height smoothed over ``smooth_s``) below ``climb_fraction`` of its own recent peak
    (clipped to ``min_rate_mps``..``plateau_climb_mps``) for ``plateau_hold_s``, at least
    ``liftoff_height_m`` up, and the height not still rising steadily (by ``settle_rise_m``
    within ``settle_window_s``, never dipping)."""
    p = PHASE_PARAMETERS
    t = result.time_s
    step = result.dt_s * result.record_every
    height = -result.state[:, S_PD]
    width = max(1, int(round(p.smooth_s / step)))
    kernel = np.ones(width) / width
    smooth = np.convolve(np.pad(height, (width // 2, width - 1 - width // 2), mode="edge"), kernel, mode="valid")
    climb = np.gradient(smooth, t) if len(t) > 1 else np.zeros_like(smooth)
    memory = max(1, int(round(p.climb_memory_s / step)))
    peak = _window_max(np.maximum(climb, 0.0), memory)
    limit = np.clip(p.climb_fraction * peak, p.min_rate_mps, p.plateau_climb_mps)
    ahead = max(1, int(round(p.settle_window_s / step)))
    later_max = _window_max(smooth[::-1], ahead)[::-1]
    later_min = -_window_max(-smooth[::-1], ahead)[::-1]
    rising = (later_max - smooth > p.settle_rise_m) & (later_min >= smooth - p.touchdown_band_m / 3)
    calm = (climb < limit) & (t >= liftoff_s) & (t < end_s)
    hold = max(1, int(round(p.plateau_hold_s / step)))
    run = 0
    for k in range(len(t)):
        run = run + 1 if calm[k] else 0
        first = k - hold + 1
        if run >= hold and height[first] >= MIN_FLIGHT_HEIGHT_M and not rising[first]:
            return float(t[first])
    return float(end_s)


def _window_max(values: np.ndarray, window: int) -> np.ndarray:
    """Max of the last ``window`` samples (the current one included)."""
    padded = np.concatenate((np.full(window - 1, -np.inf), values))
    return np.lib.stride_tricks.sliding_window_view(padded, window).max(axis=1)


def flight_interval(result: SimulationResult) -> tuple[float | None, float | None]:
    """(liftoff, touchdown) of the flight: liftoff starts the climb to :data:`MIN_FLIGHT_HEIGHT_M`
    of the first airborne stretch (armed, off the ground) that reaches it, from the last time the
    height was under the loop's liftoff height, so a hop or a skim just off the ground in gusts
    before the climb is not the flight; touchdown ends the last airborne stretch after it, so the bounces of
    a landing in gusts belong to the landing (the vehicle is down for good, as ArduPilot's land
    detector decides). The loop's exact event times are kept when they bound the flight."""
    t = result.time_s
    airborne = result.armed & ~result.contact
    height = -result.state[:, S_PD]
    step = result.dt_s * result.record_every
    edges = np.flatnonzero(np.diff(np.r_[0, airborne.astype(np.int8), 0]))
    for start, stop in zip(edges[::2], edges[1::2]):
        if height[start:stop].max() < MIN_FLIGHT_HEIGHT_M:
            continue
        # the climb that became the flight: from the last time under LIFTOFF_HEIGHT_M before the
        # height first reached MIN_FLIGHT_HEIGHT_M (hops and skimming just off the ground in gusts
        # before it are not the flight)
        up = start + int(np.argmax(height[start:stop] >= MIN_FLIGHT_HEIGHT_M))
        low = np.flatnonzero(height[start:up] <= LIFTOFF_HEIGHT_M)
        risen = start + (int(low[-1]) + 1 if low.size else 0)
        last_stop = stop
        for later_start, later_stop in zip(edges[::2], edges[1::2]):
            if later_start > start and height[later_start:later_stop].max() > LIFTOFF_HEIGHT_M:
                last_stop = later_stop  # a bounce that leaves the ground (not a rotor-wash flicker)
        liftoff, touchdown = float(t[risen]), (float(t[last_stop]) if last_stop < len(t) else None)
        if result.liftoff_s is not None and abs(result.liftoff_s - liftoff) <= step:
            liftoff = result.liftoff_s
        if touchdown is not None and result.touchdown_s is not None and abs(result.touchdown_s - touchdown) <= step:
            touchdown = result.touchdown_s
        return liftoff, touchdown
    return None, None


def truth_phases(scenario: Scenario, result: SimulationResult) -> list[dict]:
    """Takeoff / flight / land with the boundaries ``flightlog.evaluation.phases`` uses, on the true state."""
    liftoff_s, touchdown_s = flight_interval(result)
    if liftoff_s is None or touchdown_s is None:
        return []
    takeoff_start = liftoff_s - PHASE_LEAD_S
    land_start = scenario.land_start_s
    settle = _settle_time(result, liftoff_s, land_start)
    land_end = min(touchdown_s + PHASE_LEAD_S, scenario.disarm_s)
    return [{"name": "takeoff", "start_s": takeoff_start, "end_s": settle},
            {"name": "flight", "start_s": settle, "end_s": land_start},
            {"name": "land", "start_s": land_start, "end_s": land_end}]


def fly(scenario: Scenario, controller: str = "hybrid", *, seed: int = 1, dt_s: float = DEFAULT_DT_S,
        log_rate_hz: float = LOG_RATE_HZ, version: str = "", tuning: str = "as_logged",
        plant: VehicleParams | None = None, tuning_env: TuningEnvironment | None = None,
        robustness: str = "", use_cache: bool = True) -> Mission:
    """Fly ``scenario`` with the named controller; disturbances are drawn from ``seed``.

    ``tuning``: ``as_logged`` (the controller's defaults) or ``matched`` (the tuning procedure
    of :mod:`flightlog.replay.tuning` for the scenario's vehicle in the scenario's environment).
    ``plant``: fly a different vehicle than the one the controller is tuned for and knows (the
    robustness re-runs); the log records the plant. ``tuning_env``: the environment of the
    matched tuning (default: the scenario's own). ``robustness``: the plant variant's name, kept
    in the truth (batch stores it as the run's robustness dimension).
    """
    from flightlog import __version__

    vehicle = scenario.vehicle
    ctrl, tuned = controller_for(controller, vehicle, tuning, env=tuning_env or environment_of(scenario),
                                 use_cache=use_cache)
    vehicle = plant or vehicle
    reference = scenario.reference(dt_s)
    record_every = max(1, int(round(1.0 / (log_rate_hz * dt_s))))
    rng = np.random.default_rng(seed)
    result = simulate(ctrl, vehicle, reference, x0=initial_state(), disturbances=scenario.disturbances,
                      rng=rng, record_every=record_every, sensors=scenario.sensors)
    if isinstance(ctrl, (CascadePID, AsFlown)):
        gain_params = ctrl.gains.to_params()
    else:
        gain_params = CascadeGains(thr_hover=scenario.vehicle.hover_throttle).to_params()
    params = vehicle_params_as_parm(result, gain_params)
    params.update(vehicle_as_params(vehicle))
    frames = {name: frame[frame["time_s"] >= FIRST_RECORD_S].reset_index(drop=True)
              for name, frame in state_frames(result, reference, position=True).items()}
    events = [EventRecord(scenario.arm_s, EV_ARMED)]
    liftoff_s, touchdown_s = flight_interval(result)
    if liftoff_s is not None:
        events.append(EventRecord(liftoff_s, EV_NOT_LANDED))
    if touchdown_s is not None:
        events.append(EventRecord(touchdown_s, EV_LAND_COMPLETE))
    events.append(EventRecord(scenario.disarm_s, EV_DISARMED))
    tool = version or __version__
    firmware = f"ArduCopter V4.5.7 (simulated by flightlog {tool})"
    texts = [(0.1, firmware), (0.1, f"Frame: {FRAME_BANNERS[vehicle.frame]}"),
             (0.1, f"flightlog sim: {scenario.name}, {ctrl.name}, seed {seed}"[:64])]
    if not scenario.gps:
        texts.append((0.2, "GPS: none (GPS-denied, lidar/VIO position)"))
    frames.update(mission_frames(params=params, modes=scenario.modes, events=events, arm_s=scenario.arm_s,
                                 disarm_s=scenario.disarm_s, texts=texts, firmware_string=firmware))
    truth = {
        "phases": truth_phases(scenario, result),
        "vehicle": vehicle.to_dict(),
        "disturbances": scenario.disturbances.describe(),
        "sensors": scenario.sensors.describe(),
        "estimation_error": estimation_error(result),
        "seed": seed,
        "controller": ctrl.name,
        "tuning": tuned.to_dict(),
        "controller_vehicle": scenario.vehicle.to_dict() if plant is not None else None,
        "robustness": robustness,
        "scenario": scenario.describe(),
        "liftoff_s": liftoff_s,
        "touchdown_s": touchdown_s,
        "arm_s": scenario.arm_s,
        "disarm_s": scenario.disarm_s,
        "time_base": "seconds since boot (TimeUS / 1e6)",
        "dt_s": dt_s,
    }
    return Mission(scenario, ctrl.name, seed, reference, result, frames, truth)


def phase_spec(phases: list[dict]) -> str:
    """``"takeoff=A:B,flight=B:C,land=C:D"`` from truth phases (``flightlog.evaluation`` overrides)."""
    return ",".join(f"{p['name']}={p['start_s']:.6f}:{p['end_s']:.6f}" for p in phases)


def mission_metrics(mission: Mission, phases: str | None = None) -> dict[tuple[str, str], tuple[float, str]]:
    """``{(phase, axis): (mean absolute error, unit)}`` of the mission's log over ``phases`` (an
    override spec; default: the truth phases). Empty when the vehicle never flew."""
    from flightlog.evaluation.document import evaluate

    spec = phases or (phase_spec(mission.truth["phases"]) if mission.truth["phases"] else None)
    if spec is None:
        return {}
    evaluation = evaluate(mission.log(), overrides=spec, responses=False)
    out = {}
    for fe in evaluation.flights:
        for pe in fe.phases:
            for m in pe.metrics:
                if m.quantity in ("angle", "position", "altitude", "height"):
                    out[(pe.phase.name, m.axis)] = (float(m.stats.mean_abs_error), m.unit)
    return out


def estimation_error(result: SimulationResult) -> dict:
    """RMS of the estimate minus the truth while armed: what the log's "actual" values (the
    estimate) differ from the true flight (roll/pitch/yaw in deg, position in m)."""
    armed = result.armed
    if not armed.any():
        return {}
    diff = result.sensed_state[armed] - result.state[armed][:, :SENSED_SIZE]
    out = {}
    for name, col in (("roll_deg", S_ROLL), ("pitch_deg", S_ROLL + 1), ("yaw_deg", S_ROLL + 2)):
        d = np.degrees(np.angle(np.exp(1j * diff[:, col])))
        out[name] = float(np.sqrt(np.mean(d * d)))
    for name, col in (("north_m", S_PN), ("east_m", S_PN + 1), ("down_m", S_PD)):
        out[name] = float(np.sqrt(np.mean(diff[:, col] ** 2)))
    return out


def truth_path(bin_path: str | Path) -> Path:
    """``OUT.bin`` -> ``OUT.truth.json``."""
    p = Path(bin_path)
    return p.with_name(p.stem + ".truth.json") if p.suffix else p.with_name(p.name + ".truth.json")


def write_mission(mission: Mission, path: str | Path) -> tuple[Path, Path, int]:
    """Write the ``.bin`` log and the truth JSON; returns (bin path, truth path, bytes written)."""
    from flightlog.formats.dataflash_writer import write_dataflash

    p = Path(path)
    if p.parent and not p.parent.exists():
        p.parent.mkdir(parents=True, exist_ok=True)
    size = write_dataflash(p, mission.frames)
    tp = truth_path(p)
    tp.write_text(json.dumps(json_safe(mission.truth), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return p, tp, size
