"""Replay a recorded log through the simulated plant with each controller (DESIGN.md 6).

Modes:

* ``attitude``: the logged attitude setpoints (ATT DesRoll/DesPitch/DesYaw, or whatever
  ``evaluation.signals`` finds for roll/pitch/yaw) and the logged throttle drive the attitude
  loop and the rotational plant (no ground; height is not meaningful).
* ``full``: the logged position and height targets (PSCN/E/D TP* with DV*/DA* as
  feed-forward, PSC / NTUN for older logs, CTUN DAlt when there is no vertical target) and the
  yaw setpoint drive the whole stack. Without position targets the replay falls back to
  attitude mode and says why.

Every run comes back as a FlightLog with the recorded log's metadata (modes, events, arming)
and simulated ATT/RATE(/PSC*/CTUN/RCOU) frames, evaluated over the *recorded* log's flights and
phases so the tables line up; ``fidelity`` is the RMSE of the simulated against the recorded
actual per axis inside those flights.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from evaluation.document import Evaluation, FlightEvaluation, PhaseEvaluation, evaluate
from evaluation.metrics import window_metrics
from evaluation.phases import Flight, Phase
from evaluation.signals import SignalPair, discover, extract, signal_pairs, wrap_deg
from flightlog.errors import MissingMessageError, UsageError
from flightlog.log import FlightLog
from replay.controllers.base import (
    MODE_ATTITUDE, MODE_POSITION, R_AN, R_MODE, R_PITCH, R_PN, R_ROLL, R_SIZE, R_THROTTLE, R_VN, R_YAW,
)
from replay.disturbances import DisturbanceSet
from replay.frames import state_frames, virtual_source
from replay.mission import CONTROLLER_NAMES, make_controller
from replay.plant import PlantOptions, initial_state
from replay.simulate import DEFAULT_DT_S, Reference, SimulationResult, simulate
from replay.vehicle import VehicleParams, vehicle_from_params

SCHEMA = "flightlog.replay/1"
RECORD_HZ = 50.0
ATTITUDE_AXES = ("roll", "pitch", "yaw")
POSITION_AXES = ("x", "y", "z", "alt")
FIDELITY_AXES = ("roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate", "x", "y", "z", "alt")
FF_SMOOTH_S = 1.0
#: (message, column, scale to 0..1) candidates for the logged throttle, in order of preference
THROTTLE_SOURCES = (("CTUN", "ThO", 1.0), ("CTUN", "ThrOut", 0.001), ("RATE", "AOut", 1.0),
                    ("VFR_HUD", "throttle", 0.01))


@dataclass(frozen=True)
class LogReference:
    """A reference built from a log.

    Attributes
    ----------
    mode : str
        ``"attitude"`` or ``"full"`` (the mode actually used).
    reference : Reference
    x0 : ndarray
        Initial plant state from the first logged actual values.
    plant_options : PlantOptions
    sources : dict
        Which log fields gave each reference channel.
    notes : list of str
        Assumptions and fallbacks (e.g. why full mode fell back to attitude mode).
    """

    mode: str
    reference: Reference
    x0: np.ndarray
    plant_options: PlantOptions
    sources: dict
    notes: list[str] = field(default_factory=list)

    @property
    def start_s(self) -> float:
        return float(self.reference.time_s[0])

    @property
    def end_s(self) -> float:
        return float(self.reference.time_s[-1])


def _finite(pair: SignalPair) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ok = np.isfinite(pair.time_s) & np.isfinite(pair.desired)
    t, idx = np.unique(pair.time_s[ok], return_index=True)
    return t, pair.desired[ok][idx], pair.actual[ok][idx]


def _actual_at(start_s: float, t: np.ndarray, act: np.ndarray, des: np.ndarray, angle: bool = False) -> float:
    """The logged actual value at ``start_s`` (the desired one where no actual is finite)."""
    ok = np.isfinite(act)
    if not ok.any():
        t_use, v_use = t, des
    else:
        t_use, v_use = t[ok], act[ok]
    if angle:
        v_use = np.degrees(np.unwrap(np.radians(v_use)))
    return float(np.interp(start_s, t_use, v_use))


def _interp(t_grid: np.ndarray, t: np.ndarray, values: np.ndarray, angle: bool = False) -> np.ndarray:
    if angle:
        values = np.degrees(np.unwrap(np.radians(values)))
    return np.interp(t_grid, t, values)


def _smooth(values: np.ndarray, width: int) -> np.ndarray:
    if width <= 1:
        return values
    kernel = np.ones(width) / width
    padded = np.pad(values, (width // 2, width - 1 - width // 2), mode="edge")
    return np.convolve(padded, kernel, mode="valid")


def _column(log: FlightLog, message: str, column: str) -> tuple[np.ndarray, np.ndarray] | None:
    frame = log.messages.get(message)
    if frame is None or column not in frame.columns or "time_s" not in frame.columns or not len(frame):
        return None
    t = frame["time_s"].to_numpy(dtype=np.float64)
    v = frame[column].to_numpy(dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(v)
    if not ok.any():
        return None
    t, idx = np.unique(t[ok], return_index=True)
    return t, v[ok][idx]


def _throttle(log: FlightLog, t_grid: np.ndarray, vehicle: VehicleParams, notes: list[str],
              sources: dict) -> np.ndarray:
    for message, column, scale in THROTTLE_SOURCES:
        found = _column(log, message, column)
        if found is None:
            continue
        t, v = found
        throttle = np.clip(np.interp(t_grid, t, v * scale), 0.0, 1.0)
        hover = _logged_hover(log)
        sources["throttle"] = f"{message}.{column} (hover {hover:.3f})"
        return np.clip(throttle / hover * vehicle.hover_throttle, 0.0, 1.0)
    notes.append("no logged throttle (CTUN.ThO/ThrOut, RATE.AOut, VFR_HUD.throttle): hover thrust assumed")
    sources["throttle"] = "hover thrust (assumed)"
    return np.full(len(t_grid), vehicle.hover_throttle)


def _logged_hover(log: FlightLog) -> float:
    found = _column(log, "CTUN", "ThH")
    if found is not None:
        hover = float(np.median(found[1]))
        if 0.05 < hover < 0.95:
            return hover
    for name, scale in (("MOT_THST_HOVER", 1.0), ("THR_MID", 0.001)):
        value = log.params.get(name)
        if value is not None and 0.05 < float(value) * scale < 0.95:
            return float(value) * scale
    return 0.5


def _feedforward(log: FlightLog, t_grid: np.ndarray, pos: np.ndarray, axis_name: str, dt_s: float,
                 sources: dict) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration feed-forward: PSC DV*/DA* when logged, else smoothed derivatives."""
    dv = _column(log, f"PSC{axis_name}", f"DV{axis_name}")
    da = _column(log, f"PSC{axis_name}", f"DA{axis_name}")
    if dv is not None and da is not None:
        sources[f"feedforward_{axis_name}"] = f"PSC{axis_name}.DV{axis_name}/DA{axis_name}"
        return np.interp(t_grid, *dv), np.interp(t_grid, *da)
    width = max(1, int(round(FF_SMOOTH_S / dt_s)))
    vel = np.gradient(_smooth(pos, width), dt_s)
    acc = np.gradient(_smooth(vel, width), dt_s)
    sources[f"feedforward_{axis_name}"] = "derivatives of the smoothed target"
    return vel, acc


def _replay_window(log: FlightLog, pairs: dict, axes: Sequence[str]) -> tuple[float, float]:
    """The time span where every needed setpoint has samples."""
    windows = [w for w in (_finite(pairs[a])[0] for a in axes) if w.size]
    if not windows:
        raise MissingMessageError(["ATT"], log.messages.keys(), what=f"{log.source.path}: no attitude samples")
    start = max(float(w[0]) for w in windows)
    end = min(float(w[-1]) for w in windows)
    if not end > start:
        raise MissingMessageError(["ATT"], log.messages.keys(),
                                  what=f"{log.source.path}: the setpoints span no time to replay")
    return start, end


def _attitude_channels(values: np.ndarray, pairs: dict, t_grid: np.ndarray, sources: dict,
                       notes: list[str]) -> tuple[float, float, float]:
    """Fill roll/pitch/yaw setpoints (rad); returns the logged attitude at the start (rad)."""
    start = float(t_grid[0])
    euler0 = []
    for axis, col in (("roll", R_ROLL), ("pitch", R_PITCH)):
        t, des, act = _finite(pairs[axis])
        values[:, col] = np.radians(_interp(t_grid, t, des))
        euler0.append(math.radians(_actual_at(start, t, act, des)))
        sources[axis] = pairs[axis].spec.desired
    if "yaw" in pairs and _finite(pairs["yaw"])[0].size:
        t, des, act = _finite(pairs["yaw"])
        values[:, R_YAW] = np.radians(wrap_deg(_interp(t_grid, t, des, angle=True)))
        euler0.append(math.radians(float(wrap_deg(_actual_at(start, t, act, des, angle=True)))))
        sources["yaw"] = pairs["yaw"].spec.desired
    else:
        euler0.append(0.0)
        notes.append("no yaw setpoint: yaw held at 0")
    return euler0[0], euler0[1], euler0[2]


def _position_channels(log: FlightLog, values: np.ndarray, pairs: dict, vertical: str, t_grid: np.ndarray,
                       dt_s: float, sources: dict) -> tuple[tuple[float, float, float], float]:
    """Fill position targets and feed-forward (NED); returns (start position NED, ground level down)."""
    start = float(t_grid[0])
    pos0 = []
    for axis, col, letter in (("x", 0, "N"), ("y", 1, "E"), (vertical, 2, "D")):
        t, des, act = _finite(pairs[axis])
        sign = -1.0 if col == 2 else 1.0  # heights are up-positive
        values[:, R_PN + col] = sign * _interp(t_grid, t, des)
        pos0.append(sign * _actual_at(start, t, act, des))
        sources["z" if col == 2 else axis] = pairs[axis].spec.desired
        vel, acc = _feedforward(log, t_grid, values[:, R_PN + col], letter, dt_s, sources)
        values[:, R_VN + col] = vel
        values[:, R_AN + col] = acc
        if col == 2:
            ok = np.isfinite(act)
            ground = float(np.max(-act[ok])) if ok.any() else float(np.max(-des))
    return (pos0[0], pos0[1], pos0[2]), ground


def _armed_mask(log: FlightLog, t_grid: np.ndarray, notes: list[str]) -> np.ndarray:
    intervals = log.armed_intervals()
    if not intervals:
        notes.append("no arming records: motors armed for the whole replay")
        return np.ones(len(t_grid), dtype=bool)
    armed = np.zeros(len(t_grid), dtype=bool)
    for lo, hi in intervals:
        armed |= (t_grid >= lo) & (t_grid < hi)
    return armed


def log_reference(log: FlightLog, mode: str = "full", *, vehicle: VehicleParams,
                  dt_s: float = DEFAULT_DT_S) -> LogReference:
    """Build the replay reference of ``log`` (see the module docstring).

    Raises
    ------
    flightlog.errors.MissingMessageError
        The log has no roll and pitch setpoints.
    flightlog.errors.UsageError
        ``mode`` is not ``attitude`` or ``full``.
    """
    if mode not in ("attitude", "full"):
        raise UsageError(f"--mode must be attitude or full, got {mode!r}")
    notes: list[str] = []
    sources: dict = {}
    pairs = signal_pairs(log, ATTITUDE_AXES + POSITION_AXES)
    if "roll" not in pairs or "pitch" not in pairs:
        raise MissingMessageError(["ATT (DesRoll, DesPitch)"], log.messages.keys(),
                                  what=f"{log.source.path}: replay needs attitude setpoints")
    used_mode = mode
    vertical = "z" if "z" in pairs else ("alt" if "alt" in pairs else None)
    if mode == "full" and not ("x" in pairs and "y" in pairs and vertical is not None):
        missing = [a for a in ("x", "y") if a not in pairs] + ([] if vertical else ["z/alt"])
        notes.append("full replay needs position and height targets (PSCN/PSCE/PSCD TP*, PSC TPX/TPY, "
                     f"NTUN DPosX/DPosY, CTUN DAlt); this log has none for {', '.join(missing)}: "
                     "replayed in attitude mode")
        used_mode = "attitude"
    needed = ("roll", "pitch") + (("x", "y", vertical) if used_mode == "full" else ())
    start, end = _replay_window(log, pairs, needed)
    t_grid = start + np.arange(int(math.floor((end - start) / dt_s)) + 1) * dt_s
    values = np.zeros((len(t_grid), R_SIZE))
    euler0 = _attitude_channels(values, pairs, t_grid, sources, notes)
    hover = vehicle.hover_rotor_speed_rad_s
    if used_mode == "full":
        values[:, R_MODE] = MODE_POSITION
        pos0, ground = _position_channels(log, values, pairs, vertical, t_grid, dt_s, sources)
        options = PlantOptions(ground=True, ground_down_m=ground)
        armed = _armed_mask(log, t_grid, notes)
        x0 = initial_state(pos0, euler0, rotor_speed_rad_s=hover)
        if x0[2] >= ground - 0.05:
            x0[2] = ground
    else:
        values[:, R_MODE] = MODE_ATTITUDE
        values[:, R_THROTTLE] = _throttle(log, t_grid, vehicle, notes, sources)
        options = PlantOptions(ground=False)
        armed = np.ones(len(t_grid), dtype=bool)
        x0 = initial_state((0.0, 0.0, -100.0), euler0, rotor_speed_rad_s=hover)
    return LogReference(used_mode, Reference(t_grid, values, armed), x0, options, sources, notes)


@dataclass(frozen=True)
class ReplayRun:
    """One controller's replay: the simulation, its FlightLog, its evaluation and fidelity."""

    name: str
    result: SimulationResult
    log: FlightLog
    evaluation: Evaluation
    fidelity: dict

    def to_dict(self) -> dict:
        return {"name": self.name, "flights": [f.to_dict() for f in self.evaluation.flights],
                "fidelity": self.fidelity}


@dataclass(frozen=True)
class ReplayResult:
    """The recorded evaluation plus one :class:`ReplayRun` per controller."""

    log: FlightLog
    mode: str
    requested_mode: str
    recorded: Evaluation
    runs: tuple[ReplayRun, ...]
    reference: LogReference
    vehicle: VehicleParams
    notes: tuple[str, ...] = ()
    disturbances: dict | None = None
    """``DisturbanceSet.describe()`` of the simulated runs' disturbances; None: disturbance-free."""
    seed: int | None = None

    def to_dict(self) -> dict:
        """The ``flightlog.replay/1`` document (dump with ``flightlog.jsonout.dumps``)."""
        recorded = {"name": "recorded", "flights": [f.to_dict() for f in self.recorded.flights]}
        issues = [{"kind": "replay", "message": note} for note in self.notes]
        issues += [i.to_dict() for i in self.recorded.issues]
        return {"schema": SCHEMA, "mode": self.mode, "requested_mode": self.requested_mode,
                "log": self.recorded.log_info(),
                "window_s": [self.reference.start_s, self.reference.end_s],
                "vehicle": self.vehicle.to_dict(), "sources": self.reference.sources,
                "disturbances": self.disturbances, "seed": self.seed,
                "runs": [recorded] + [run.to_dict() for run in self.runs], "issues": issues}


def _flights(recorded: Evaluation, start_s: float, end_s: float) -> tuple[Flight, ...]:
    flights = tuple(fe.flight for fe in recorded.flights)
    if flights:
        return flights
    phase = Phase("flight", start_s, end_s, source="override", start_reason="replay window start",
                  end_reason="replay window end")
    return (Flight(1, start_s, end_s, (phase,), start_reason="replay window", end_reason="replay window"),)


def _evaluate_over(log: FlightLog, pairs: dict[str, SignalPair], flights: Sequence[Flight]) -> tuple[FlightEvaluation, ...]:
    out = []
    for flight in flights:
        phases = tuple(PhaseEvaluation(ph, tuple(window_metrics(pairs[a], ph.start_s, ph.end_s) for a in pairs))
                       for ph in flight.phases)
        out.append(FlightEvaluation(flight, phases, ()))
    return tuple(out)


def fidelity(recorded: dict[str, SignalPair], simulated: dict[str, SignalPair], flights: Sequence[Flight],
             start_s: float, end_s: float) -> dict:
    """RMSE of the simulated actual against the recorded actual, per axis, inside the flights."""
    out = {}
    for axis in FIDELITY_AXES:
        rec, sim = recorded.get(axis), simulated.get(axis)
        if rec is None or sim is None:
            continue
        inside = np.zeros(rec.time_s.shape, dtype=bool)
        for f in flights:
            inside |= (rec.time_s >= f.start_s) & (rec.time_s < f.end_s)
        use = inside & rec.valid & (rec.time_s >= start_s) & (rec.time_s <= end_s) & np.isfinite(rec.actual)
        ok = np.isfinite(sim.time_s) & np.isfinite(sim.actual)
        if not use.any() or ok.sum() < 2:
            out[axis] = {"rmse": None, "unit": rec.spec.unit, "n": 0}
            continue
        t_sim, idx = np.unique(sim.time_s[ok], return_index=True)
        a_sim = sim.actual[ok][idx]
        if rec.spec.angle:
            a_sim = np.degrees(np.unwrap(np.radians(a_sim)))
        values = np.interp(rec.time_s[use], t_sim, a_sim)
        diff = values - rec.actual[use]
        if rec.spec.angle:
            diff = wrap_deg(diff)
        out[axis] = {"rmse": float(np.sqrt(np.mean(diff * diff))), "unit": rec.spec.unit, "n": int(use.sum())}
    return out


def _run_log(log: FlightLog, frames: dict, label: str) -> FlightLog:
    from flightlog.formats.standard_formats import STANDARD_FORMATS

    formats = {name: STANDARD_FORMATS[name] for name in frames if name in STANDARD_FORMATS}
    return dataclasses.replace(log, messages=frames, formats=formats, source=virtual_source(label), issues=())


def replay_log(log: FlightLog, *, mode: str = "full", controllers: Sequence[str] = ("hybrid", "cascade-pid"),
               vehicle: VehicleParams | None = None, disturbances: DisturbanceSet | None = None,
               seed: int = 1, dt_s: float = DEFAULT_DT_S) -> ReplayResult:
    """Replay ``log`` with each controller; see the module docstring.

    Parameters
    ----------
    log : FlightLog
    mode : ``"attitude"`` or ``"full"``
    controllers : names
        ``hybrid`` and/or ``cascade-pid``; the cascade takes its gains from ``log.params``.
    vehicle : VehicleParams, optional
        Default: :func:`replay.vehicle.vehicle_from_params` on the log's PARM.
    disturbances : DisturbanceSet, optional
        Applied to every run with the same ``seed``.
    """
    notes: list[str] = []
    names = []
    for name in controllers:
        canonical = CONTROLLER_NAMES.get(name.strip().lower())
        if canonical is None:
            raise UsageError(f"--controller: unknown controller {name!r}; known: hybrid, cascade-pid")
        if canonical not in names:
            names.append(canonical)
    if vehicle is None:
        vehicle, vnotes = vehicle_from_params(log.params)
        notes += vnotes
    ref = log_reference(log, mode, vehicle=vehicle, dt_s=dt_s)
    notes += ref.notes
    recorded = evaluate(log, responses=False)
    flights = _flights(recorded, ref.start_s, ref.end_s)
    if not recorded.flights:
        notes.append("no flight found in the recorded log: metrics over the whole replay window")
        recorded = dataclasses.replace(recorded, flights=_evaluate_over(log, recorded.pairs, flights))
    record_every = max(1, int(round(1.0 / (RECORD_HZ * dt_s))))
    runs = []
    for name in names:
        ctrl = make_controller(name, vehicle, log.params)
        rng = np.random.default_rng(seed)
        result = simulate(ctrl, vehicle, ref.reference, x0=ref.x0, disturbances=disturbances, rng=rng,
                          plant_options=ref.plant_options, record_every=record_every)
        frames = state_frames(result, ref.reference, position=ref.mode == "full")
        if ref.mode != "full":
            frames = {k: v for k, v in frames.items() if k in ("ATT", "RATE")}
        run_log = _run_log(log, frames, f"<replay of {log.source.path} with {ctrl.name}>")
        axes = [a for a in recorded.pairs if a in discover(run_log)]
        pairs = {a: extract(run_log, spec) for a, spec in discover(run_log, axes).items()}
        evaluation = Evaluation(log=run_log, flights=_evaluate_over(run_log, pairs, flights), pairs=pairs,
                                phases_overridden=recorded.phases_overridden)
        fid = fidelity(recorded.pairs, pairs, flights, ref.start_s, ref.end_s)
        runs.append(ReplayRun(ctrl.name, result, run_log, evaluation, fid))
    return ReplayResult(log, ref.mode, mode, recorded, tuple(runs), ref, vehicle, tuple(notes),
                        disturbances.describe() if disturbances is not None else None, seed)
