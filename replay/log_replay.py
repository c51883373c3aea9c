"""Replay a recorded flight: explain it first (self-replay), then ask what another controller would
have done (counterfactual), DESIGN.md section 6 / issue 11.

1. **Windows.** Each recorded flight's airborne interval, without its crash window, split at
   logging gaps (``flightlog.replay.log_reference``). Ground time is never simulated.
2. **Plant.** Identified from the log (``flightlog.replay.identify``: hover throttle, control
   effectiveness, motor lag, each with provenance and range), or the ``--vehicle`` file, or
   the ``FLOG_*`` vehicle of a simulated log.
3. **Disturbance.** Reconstructed per window from the recorded trajectory and the recorded
   controller outputs (``flightlog.replay.reconstruct``); every simulated run of the window flies
   through it. Without RATE outputs nothing can be reconstructed: the runs then fly in still air
   and the result says that it explains nothing about the controllers.
4. **Self-replay.** ``as_flown`` (ArduPilot's controllers with the log's gains,
   ``flightlog.replay.controllers.as_flown``) computes its outputs from the *simulated* state;
   its fidelity per flight and axis -- ``rmse`` (simulated vs recorded), ``baseline_rmse``
   (setpoint vs recorded), ``ratio``, ``n`` -- and its output fidelity say whether the model
   explains the flight. Every run's controller measures the simulated attitude plus the
   estimator correction (``flightlog.replay.estimator``: ATT less the integral of the recorded
   body rates), and the attitude fidelity compares that simulated estimate with ATT.
5. **Counterfactuals.** ``hybrid``, ``cascade_pid`` (or others) under the same disturbance;
   every run's tracking error carries the spread from re-running at the ends of the plant's
   uncertainty ranges (effectiveness, motor lag, hover throttle), and a warning where a
   controller's effort leaves the range the recording validated.

The result is a :class:`ReplayResult`; ``to_dict()`` is the ``flightlog.replay/2`` document.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd

from flightlog.evaluation.document import Evaluation, FlightEvaluation, PhaseEvaluation, evaluate
from flightlog.evaluation.metrics import window_metrics
from flightlog.evaluation.motors import frame_class_of
from flightlog.evaluation.phases import Flight, Phase
from flightlog.evaluation.signals import SignalPair, discover, extract
from flightlog.ardupilot import parse_firmware
from flightlog.errors import UsageError
from flightlog.log import FlightLog
from flightlog.replay.ardupilot_gains import AsFlownGains, as_flown_gains
from flightlog.replay.controllers.as_flown import AsFlown
from flightlog.replay.controllers.base import (
    O_OUT_ROLL, O_THROTTLE, R_AN, R_PN, R_THROTTLE, R_VN, Controller, torque_per_unit_output,
)
from flightlog.replay.plant import S_PN, S_ROLL
from flightlog.replay.disturbances import DisturbanceSet
from flightlog.replay.estimator import DESCRIPTION as ESTIMATOR_MODEL, EstimatorCorrection, estimator_correction
from flightlog.replay.fidelity import aggregate, compare, output_fidelity
from flightlog.replay.frames import FIRMWARE_VERSION, logs_plant_rates, state_frames, virtual_source
from flightlog.replay.kernels import lowpass2_delay_s
from flightlog.replay.identify import AXES, IdentifiedVehicle, hover_throttle_changes, identify
from flightlog.replay.log_reference import (
    LogReference, ReplayPlan, ReplayWindow, check_mode, plan_replay, recorded_position, replay_windows, setpoint_span,
    window_reference,
)
from flightlog.replay.output_error import refine_effectiveness
from flightlog.replay.position_estimate import (
    DESCRIPTION as NAVIGATION_MODEL, PositionCorrection, position_correction,
)
from flightlog.replay.recorded import RecordedSignals, recorded_signals
from flightlog.replay.reconstruct import GRID_HZ, SMOOTH_SAMPLES, Reconstruction, reconstruct
from flightlog.replay.resolution import resolution_notes
from flightlog.replay.registry import canonical_name, controller_gains, make_controller
from flightlog.replay.tuning import (
    TUNED_CONTROLLERS, TUNINGS, as_logged, build_controller, gains_from_flat, matched_tuning,
)
from flightlog.replay.tuning import environment as tuning_env
from flightlog.replay.simulate import REC_X, DEFAULT_DT_S, DISTURBANCE_RATE_HZ, SimulationResult, simulate
from flightlog.replay.vehicle import GRAVITY_MPS2, SIM_PARAMS, VehicleParams, vehicle_from_params
from flightlog.replay.sysid import identify_segment, sysid_segments, unreplayed_spans, with_sysid
from flightlog.replay.warm_start import estimated_rate_integrators

SCHEMA = "flightlog.replay/2"
DEFAULT_CONTROLLERS = ("as_flown", "hybrid", "cascade_pid")
RECORD_HZ = 50.0
#: uncertainty variants: which range, which end
VARIANTS = (("effectiveness", "low"), ("effectiveness", "high"), ("motor_time_constant", "low"),
            ("motor_time_constant", "high"), ("hover_throttle", "low"), ("hover_throttle", "high"))
#: controllers start in equilibrium with the mean disturbance over this much of a window, s
WARM_START_S = 0.5
#: a run's output beyond this multiple of the recorded 99th percentile leaves the validated range
EFFORT_MARGIN = 1.25
#: ... when it is also above this (normalised output units; smaller efforts are not worth a warning)
MIN_EFFORT_WARNING = 0.05


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class ReplayRun:
    """One controller's replay.

    Attributes
    ----------
    name : str
        Run name (``as_flown``, ``hybrid``, ``cascade_pid``).
    results : tuple of SimulationResult
        One per window.
    log : FlightLog
        The simulated frames with the recorded log's metadata.
    evaluation : Evaluation
        Metrics over the recorded flights and phases.
    fidelity : dict
        Over all flights, per axis (``flightlog.replay.fidelity.compare``).
    role : str
        ``self_replay`` (as_flown through the reconstructed disturbance), ``counterfactual``
        (another controller through it), or ``still_air`` (no disturbance could be reconstructed).
    flight_fidelity : tuple of dict
        The same per recorded flight.
    output_fidelity, flight_output_fidelity : dict, tuple of dict
        Simulated vs recorded controller outputs.
    spread : tuple of dict
        Per flight and axis ``{tracking_rmse, low, high, variants}`` over the plant's ranges.
    warnings : tuple of str
    gains : dict
    tuning : dict
        How the gains were chosen (``flightlog.replay.tuning.TuningResult.to_dict()``:
        ``tuning`` is ``as_logged`` or ``matched``, with the procedure's cost and margins).
    """

    name: str
    results: tuple[SimulationResult, ...]
    log: FlightLog
    evaluation: Evaluation
    fidelity: dict
    role: str = "counterfactual"
    flight_fidelity: tuple[dict, ...] = ()
    output_fidelity: dict = field(default_factory=dict)
    flight_output_fidelity: tuple[dict, ...] = ()
    spread: tuple[dict, ...] = ()
    warnings: tuple[str, ...] = ()
    gains: dict = field(default_factory=dict)
    tuning: dict = field(default_factory=dict)

    @property
    def result(self) -> SimulationResult:
        """All windows' simulations as one (:func:`stitch_results`)."""
        return stitch_results(self.results)

    def to_dict(self) -> dict:
        flights = []
        for i, fe in enumerate(self.evaluation.flights):
            d = fe.to_dict()
            d["fidelity"] = self.flight_fidelity[i] if i < len(self.flight_fidelity) else {}
            d["output_fidelity"] = self.flight_output_fidelity[i] if i < len(self.flight_output_fidelity) else {}
            d["spread"] = self.spread[i] if i < len(self.spread) else {}
            flights.append(d)
        return {"name": self.name, "role": self.role, "flights": flights, "fidelity": self.fidelity,
                "output_fidelity": self.output_fidelity, "warnings": list(self.warnings), "gains": self.gains,
                "tuning": self.tuning}


@dataclass(frozen=True)
class ReplayResult:
    """The recorded evaluation, the plant, the reconstruction and one :class:`ReplayRun` per controller.

    ``references`` holds one :class:`LogReference` per replayed window, in time order;
    ``reconstructions`` one :class:`Reconstruction` per window (empty when none was possible).
    """

    log: FlightLog
    mode: str
    requested_mode: str
    recorded: Evaluation
    runs: tuple[ReplayRun, ...]
    references: tuple[LogReference, ...]
    vehicle: VehicleParams
    identified: IdentifiedVehicle | None = None
    vehicle_source: str = "identified"
    reconstructions: tuple[Reconstruction, ...] = ()
    reconstruction_note: str | None = None
    gains: AsFlownGains | None = None
    notes: tuple[str, ...] = ()
    disturbances: dict | None = None
    """``DisturbanceSet.describe()`` of the user's extra disturbances; None: none."""
    seed: int | None = None
    corrections: tuple[EstimatorCorrection, ...] = ()
    """One estimator correction per window (``flightlog.replay.estimator``); empty: the controllers
    measured the simulated attitude itself and fidelity compares it with ATT."""
    positions: tuple[PositionCorrection, ...] = ()
    """Full mode: one navigation correction per window (``flightlog.replay.position_estimate``);
    empty: the controllers measured the simulated position itself."""

    @property
    def windows_s(self) -> list[list[float]]:
        """``[[start, end], ...]``: the simulated windows, s since boot."""
        return [[ref.start_s, ref.end_s] for ref in self.references]

    @property
    def window_s(self) -> list[float]:
        """``[start, end]`` from the first window's start to the last one's end (empty without windows)."""
        return [self.references[0].start_s, self.references[-1].end_s] if self.references else []

    @property
    def sources(self) -> dict:
        """Which log fields gave each reference channel (over all windows)."""
        return {key: value for ref in self.references for key, value in ref.sources.items()}

    def reconstruction_summary(self) -> dict:
        """The reconstructed disturbance: method, per window and over all windows."""
        if not self.reconstructions:
            return {"available": False, "reason": self.reconstruction_note, "windows": [], "summary": {}}
        grid = np.concatenate([r.time_s for r in self.reconstructions])
        ang = np.concatenate([r.angular_accel_rad_s2 for r in self.reconstructions])
        lin = (np.concatenate([r.linear_accel_mps2 for r in self.reconstructions])
               if all(r.linear_accel_mps2 is not None for r in self.reconstructions) else None)
        total = Reconstruction(grid, ang, lin)
        return {"available": True, "reason": None,
                "method": (f"d = q''_rec - f(q, q')_rec - B lag(u_rec) per Euler axis; D = a_rec - (g e3 - T/m R e3) "
                           f"NED; B lag(u_rec) and T/m are the recorded outputs and throttle through the simulated "
                           f"rotors (mixer, motor limits, rotor-speed lag); {GRID_HZ:g} Hz grid inside each "
                           f"gap-free window, Gaussian smoothing of {SMOOTH_SAMPLES:g} logged sample; applied at "
                           f"every simulation step"),
                "sources": self.reconstructions[0].sources,
                "windows": [{"window_s": list(r.window_s), "summary": r.summary()} for r in self.reconstructions],
                "summary": total.summary()}

    def estimator_summary(self) -> dict:
        """Which attitude (and in full mode position) the controllers measured and the fidelity
        compares, with each correction's size per window."""
        def windows(corrections) -> list[dict]:
            return [{"window_s": [float(c.time_s[0]), float(c.time_s[-1])], "summary": c.summary()}
                    for c in corrections]

        if not self.corrections:
            doc = {"model": "none: the controllers measure the simulated attitude; fidelity compares it with ATT",
                   "windows": []}
        else:
            doc = {"model": ESTIMATOR_MODEL, "windows": windows(self.corrections)}
        if self.positions:
            doc["position"] = {"model": NAVIGATION_MODEL, "windows": windows(self.positions)}
        return doc

    def to_dict(self) -> dict:
        """The ``flightlog.replay/2`` document (dump with ``flightlog.jsonout.dumps``)."""
        recorded = {"name": "recorded", "role": "recorded",
                    "flights": [f.to_dict() for f in self.recorded.flights]}
        issues = [{"kind": "replay", "message": note} for note in self.notes]
        issues += [i.to_dict() for i in self.recorded.issues]
        vehicle = {"source": self.vehicle_source, "simulated": self.vehicle.to_dict(),
                   "identified": self.identified.to_dict() if self.identified is not None else None}
        return {"schema": SCHEMA, "mode": self.mode, "requested_mode": self.requested_mode,
                "log": self.recorded.log_info(), "window_s": self.window_s, "windows_s": self.windows_s,
                "vehicle": vehicle, "controller": self.gains.describe() if self.gains is not None else None,
                "reconstruction": self.reconstruction_summary(), "estimator": self.estimator_summary(),
                "sources": self.sources,
                "uncertainty": {"variants": [f"{key} {end}" for key, end in VARIANTS]
                                if self.identified is not None else [],
                                "metric": "tracking_rmse (recorded setpoint vs simulated actual)"},
                "disturbances": self.disturbances, "seed": self.seed,
                "runs": [recorded] + [run.to_dict() for run in self.runs], "issues": issues}


def stitch_results(results: Sequence[SimulationResult]) -> SimulationResult:
    """Simulations of consecutive windows as one: records one after the other, the first
    liftoff and the last touchdown (the other fields are the first window's)."""
    if len(results) == 1:
        return results[0]
    liftoffs = [r.liftoff_s for r in results if r.liftoff_s is not None]
    touchdowns = [r.touchdown_s for r in results if r.touchdown_s is not None]
    return dataclasses.replace(results[0], records=np.concatenate([r.records for r in results]),
                               liftoff_s=liftoffs[0] if liftoffs else None,
                               touchdown_s=touchdowns[-1] if touchdowns else None)


# ----------------------------------------------------------------------------- plant


@dataclass(frozen=True)
class _Plant:
    """The simulated vehicle and what the reconstruction needs of it, for one variant."""

    vehicle: VehicleParams
    effectiveness: tuple[float, float, float]
    hover_throttle: float


def _plant_of(vehicle: VehicleParams) -> _Plant:
    """A known vehicle: effectiveness from its geometry and inertia."""
    eff = torque_per_unit_output(vehicle) / np.asarray(vehicle.inertia_kg_m2)
    return _Plant(vehicle, tuple(float(v) for v in eff), vehicle.hover_throttle)


def _identified_plant(ident: IdentifiedVehicle, ends: dict | None = None) -> _Plant:
    ends = ends or {}
    vehicle = ident.vehicle(ends)
    end = ends.get("effectiveness", "nominal")
    return _Plant(vehicle, tuple(ident.effectiveness[a].at(end) for a in AXES),
                  ident.hover_throttle.at(ends.get("hover_throttle", "nominal")))


def nominal_plant(result: "ReplayResult") -> _Plant:
    """The plant a replay flew at nominal: the identified one, else the known vehicle's."""
    return _identified_plant(result.identified) if result.identified is not None else _plant_of(result.vehicle)


# ----------------------------------------------------------------------------- runs


def estimated(result: SimulationResult, correction: EstimatorCorrection | None) -> SimulationResult:
    """``result`` with the estimator correction added to its recorded attitude: what the flight
    controller's estimator would have logged about the simulated vehicle (``flightlog.replay.estimator``)."""
    if correction is None:
        return result
    records = result.records.copy()
    t = result.time_s
    for i in range(3):
        records[:, REC_X + S_ROLL + i] += np.interp(t, correction.time_s, correction.euler_rad[:, i])
    return dataclasses.replace(result, records=records)


def _replay_frames(results: Sequence[SimulationResult], references: Sequence[LogReference],
                   corrections: Sequence[EstimatorCorrection | None] | None = None) -> dict[str, pd.DataFrame]:
    """The simulated frames of every window, one after the other (attitude mode: ATT, RATE); with
    ``corrections``, the attitude is the simulated estimate (:func:`estimated`)."""
    full = references[0].mode == "full"
    corrections = corrections or [None] * len(results)
    per_window = [state_frames(estimated(result, corr), ref.reference, position=full)
                  for result, ref, corr in zip(results, references, corrections)]
    names = [name for name in per_window[0] if full or name in ("ATT", "RATE")]
    return {name: pd.concat([frames[name] for frames in per_window], ignore_index=True) for name in names}


#: the firmware a replay's simulated frames are laid out for (``flightlog.replay.frames``)
SIMULATED_FIRMWARE = parse_firmware("ArduCopter V%d.%d.%d (simulated replay)" % FIRMWARE_VERSION)


def _run_log(log: FlightLog, frames: dict, label: str) -> FlightLog:
    """The simulated frames with the recorded log's metadata (modes, events, arming); its
    firmware is the one the frames are laid out for, so units are read as the simulator wrote them."""
    from flightlog.formats.standard_formats import STANDARD_FORMATS

    formats = {name: STANDARD_FORMATS[name] for name in frames if name in STANDARD_FORMATS}
    return dataclasses.replace(log, messages=frames, formats=formats, source=virtual_source(label), issues=(),
                               firmware=SIMULATED_FIRMWARE)


def _evaluate_over(pairs: dict[str, SignalPair], flights: Sequence[Flight]) -> tuple[FlightEvaluation, ...]:
    out = []
    for flight in flights:
        phases = tuple(PhaseEvaluation(ph, tuple(window_metrics(pairs[a], ph.start_s, ph.end_s) for a in pairs))
                       for ph in flight.phases)
        out.append(FlightEvaluation(flight, phases, ()))
    return tuple(out)


def _flights(recorded: Evaluation, start_s: float, end_s: float) -> tuple[Flight, ...]:
    flights = tuple(fe.flight for fe in recorded.flights)
    if flights:
        return flights
    phase = Phase("flight", start_s, end_s, source="override", start_reason="replay window start",
                  end_reason="replay window end")
    return (Flight(1, start_s, end_s, (phase,), start_reason="replay window", end_reason="replay window"),)


def _controller(name: str, plant: _Plant, log: FlightLog, gains: AsFlownGains, ident: IdentifiedVehicle | None,
                tuned: dict | None = None) -> Controller:
    """The run's controller on ``plant``; ``tuned`` maps names to matched gains
    (:mod:`flightlog.replay.tuning`, computed once on the nominal plant and kept for its variants)."""
    if name == "as_flown":
        hover = ident.controller_hover_throttle.value if ident is not None else gains.thr_hover
        return AsFlown(plant.vehicle, dataclasses.replace(gains, thr_hover=hover))
    if tuned and name in tuned:
        return build_controller(name, plant.vehicle, gains_from_flat(name, plant.vehicle, tuned[name].gains))
    return make_controller(name, plant.vehicle, log.params)


def _simulate_windows(ctrl: Controller, plant: _Plant, refs: Sequence[LogReference],
                      recons: Sequence[Reconstruction | None], extra: DisturbanceSet | None, seed: int,
                      dt_s: float, rec: RecordedSignals,
                      corrections: Sequence[EstimatorCorrection | None] | None = None,
                      positions: Sequence[PositionCorrection | None] | None = None) -> tuple[SimulationResult, ...]:
    """Each window's simulation; ``corrections`` / ``positions`` are added to the attitude / the
    position the controller measures (``flightlog.replay.estimator``, ``flightlog.replay.position_estimate``)."""
    record_every = max(1, int(round(1.0 / (RECORD_HZ * dt_s))))
    rng = np.random.default_rng(seed)
    results = []
    corrections = corrections or [None] * len(refs)
    positions = positions or [None] * len(refs)
    for ref, recon, corr, pos in zip(refs, recons, corrections, positions):
        members = tuple(extra.members) if extra is not None else ()
        memory0 = None
        if recon is not None:
            members = (recon.disturbance(plant.vehicle),) + members
            memory0 = _warm_memory(ctrl, recon, plant, rec, ref)
        results.append(simulate(ctrl, plant.vehicle, ref.reference, x0=ref.x0, disturbances=DisturbanceSet(members),
                                rng=rng, plant_options=ref.plant_options, record_every=record_every,
                                memory0=memory0, disturbance_rate_hz=reconstructed_disturbance_rate_hz(ref, recon),
                                attitude_offset_rad=corr.euler_rad if corr is not None else None,
                                position_offset_m=pos.ned_m if pos is not None else None))
    return tuple(results)


def _throttle_cut_span(ref: LogReference) -> tuple[np.ndarray, np.ndarray] | None:
    """(time_s, mask) where the window's reference cuts the throttle (``THROTTLE_CUT``: the motors
    did not stabilize, so the logged rate outputs produced no torque), None where it never does."""
    cut = ref.reference.values[:, R_THROTTLE] < 0.0
    return (ref.reference.time_s, cut) if cut.any() else None


def reconstructed_disturbance_rate_hz(ref: LogReference, recon: Reconstruction | None) -> float:
    """How often a window's disturbances are sampled: at every simulation step when it flies through
    a reconstruction (its ``d`` nearly cancels the recorded effort's torque, so holding it over
    10 ms against the rotors' continuous response leaves a residual the plant integrates:
    docs/replay_real_logs.md), else the simulator's default."""
    return 1.0 / ref.reference.dt_s if recon is not None else DISTURBANCE_RATE_HZ


def _warm_memory(ctrl: Controller, recon: Reconstruction, plant: _Plant, rec: RecordedSignals,
                 ref: LogReference | None = None) -> np.ndarray | None:
    """The controller's state at the window start, as if it had been flying into the window.

    ``as_flown``: the recorded controller's rate integrators -- as logged (PIDR/PIDP/PIDY.I at
    the window start) where the log has them, else estimated from the recorded rate loop over
    the window's first seconds with the integrators' own evolution
    (:func:`flightlog.replay.warm_start.estimated_rate_integrators`); in full
    mode also the position loops' integrators (:func:`_position_integrators`). These and the
    plant's initial state are the only uses of recorded controller signals outside the
    reconstruction. Other controllers: in equilibrium with the mean reconstructed disturbance there
    (integrators or adaptive estimates already cancelling it).
    """
    t0 = recon.time_s[0]
    if isinstance(ctrl, AsFlown) and rec.rate_targets is not None and rec.rate_outputs is not None:
        logged = rec.rate_integrators
        if logged is not None and logged.time_s[0] <= t0 <= logged.time_s[-1]:
            values = np.array([float(logged.at(np.array([t0]), i)[0]) for i in range(3)])
        else:
            values = estimated_rate_integrators(rec, ctrl.gains, t0, float(recon.time_s[-1]))
        if values is not None:
            memory = ctrl.integrator_memory(values)
            if ref is not None and ref.mode == "full":
                found = _position_integrators(ctrl, rec, ref, t0)
                if found is not None:
                    memory = ctrl.with_position_integrators(memory, *found)
            return memory
    steady = getattr(ctrl, "steady_memory", None)
    if steady is None:
        return None
    head = recon.time_s <= t0 + WARM_START_S
    return steady(recon.angular_accel_rad_s2[head].mean(axis=0), plant.effectiveness)


def _position_integrators(ctrl: AsFlown, rec: RecordedSignals, ref: LogReference, t0: float
                          ) -> tuple[np.ndarray, float] | None:
    """The recorded position controller's integrators over a window's first :data:`WARM_START_S`:
    horizontal, the acceleration its lean targets (ATT.DesRoll/DesPitch) asked for less the
    reference's acceleration feed-forward (the wind it was holding against); vertical, the motor
    throttle without angle boost less the controller's hover throttle (the hover error it had
    learned). P and D terms are taken as averaging out over that time."""
    if rec.attitude_target is None or rec.throttle is None or rec.attitude is None:
        return None
    t = rec.attitude_target.time_s
    head = (t >= t0) & (t <= t0 + WARM_START_S)
    if not head.any():
        return None
    roll_d, pitch_d = rec.attitude_target.values[head, 0], rec.attitude_target.values[head, 1]
    yaw = rec.attitude.at(t[head], 2)
    a_fwd = -GRAVITY_MPS2 * np.tan(pitch_d)
    a_right = GRAVITY_MPS2 * np.tan(roll_d) / np.cos(pitch_d)
    a_n = a_fwd * np.cos(yaw) - a_right * np.sin(yaw)
    a_e = a_fwd * np.sin(yaw) + a_right * np.cos(yaw)
    grid = ref.reference.time_s
    ff = np.column_stack([np.interp(t[head], grid, ref.reference.values[:, R_AN + i]) for i in range(2)])
    g = ctrl.gains
    if rec.velocity is not None:  # less the velocity loop's P (and feed-forward) part
        pos_err = ref.reference.values[0, R_PN:R_PN + 2] - ref.x0[S_PN:S_PN + 2]
        ref_vel = np.column_stack([np.interp(t[head], grid, ref.reference.values[:, R_VN + i]) for i in range(2)])
        vel_t = g.posxy_p * pos_err + ref_vel
        vel = np.column_stack([rec.velocity.at(t[head], i) for i in range(2)])
        ff = ff + g.velxy_p * (vel_t - vel) + g.velxy_ff * vel_t
    accel = np.array([a_n.mean(), a_e.mean()]) - ff.mean(axis=0)
    thr = rec.throttle.at(t[head])
    if ctrl.gains.angle_boost:
        thr = thr * np.clip(np.cos(rec.attitude.at(t[head], 0)) * np.cos(rec.attitude.at(t[head], 1)), 0.1, 1.0)
    return accel, float(thr.mean() - ctrl.gains.thr_hover)


def _pairs_of(run_log: FlightLog, recorded_pairs: dict) -> dict[str, SignalPair]:
    axes = [a for a in recorded_pairs if a in discover(run_log)]
    return {a: extract(run_log, spec) for a, spec in discover(run_log, axes).items()}


def _flight_windows(refs: Sequence[LogReference], flights: Sequence[Flight]) -> list[list[tuple[float, float]]]:
    out = []
    for flight in flights:
        out.append([(r.start_s, r.end_s) for r in refs
                    if r.window.flight in (flight.index, 0) and r.start_s < flight.end_s and r.end_s > flight.start_s])
    return out


def _effort_warnings(name: str, results: Sequence[SimulationResult], rec: RecordedSignals,
                     windows: Sequence[tuple[float, float]]) -> list[str]:
    """Where a run's outputs go beyond what the recording showed (the validated range)."""
    if rec.rate_outputs is None:
        return []
    warnings = []
    out = np.concatenate([r.output[:, O_OUT_ROLL:O_OUT_ROLL + 3] for r in results])
    t = np.concatenate([r.time_s for r in results])
    inside = np.zeros(len(rec.rate_outputs.time_s), dtype=bool)
    for lo, hi in windows:
        inside |= (rec.rate_outputs.time_s >= lo) & (rec.rate_outputs.time_s <= hi)
    if not inside.any() or not len(t):
        return []
    for i, axis in enumerate(AXES):
        recorded = float(np.percentile(np.abs(rec.rate_outputs.values[inside, i]), 99))
        simulated = float(np.percentile(np.abs(out[:, i]), 99))
        if simulated > max(EFFORT_MARGIN * recorded, MIN_EFFORT_WARNING):
            warnings.append(f"{name}: {axis} output reaches {simulated:.3g} (99th percentile of |u|) where the "
                            f"recording showed {recorded:.3g}: beyond the range the identified plant was validated on")
    if rec.throttle is not None:
        thr = np.concatenate([r.output[:, O_THROTTLE] for r in results])
        inside_t = np.zeros(len(rec.throttle.time_s), dtype=bool)
        for lo, hi in windows:
            inside_t |= (rec.throttle.time_s >= lo) & (rec.throttle.time_s <= hi)
        if inside_t.any():
            lo, hi = np.percentile(rec.throttle.values[inside_t, 0], [1, 99])
            t_lo, t_hi = np.percentile(thr, [1, 99])
            if t_hi > hi + 0.1 or t_lo < lo - 0.1:
                warnings.append(f"{name}: throttle spans {t_lo:.2f}-{t_hi:.2f} where the recording spanned "
                                f"{lo:.2f}-{hi:.2f}: beyond the validated range")
    return warnings


def _spread(nominal: Sequence[dict], variants: Sequence[Sequence[dict]]) -> tuple[dict, ...]:
    out = []
    for i, fid in enumerate(nominal):
        entry = {}
        for axis, values in fid.items():
            if values.get("tracking_rmse") is None:
                continue
            others = [v[i][axis]["tracking_rmse"] for v in variants
                      if axis in v[i] and v[i][axis].get("tracking_rmse") is not None]
            allv = [values["tracking_rmse"]] + others
            entry[axis] = {"tracking_rmse": values["tracking_rmse"], "low": min(allv), "high": max(allv),
                           "variants": len(others), "unit": values["unit"]}
        out.append(entry)
    return tuple(out)


# ----------------------------------------------------------------------------- entry point


def _known_vehicle(log: FlightLog, vehicle: VehicleParams | None) -> tuple[VehicleParams | None, str]:
    if vehicle is not None:
        return vehicle, "file"
    if all(name in log.params for name in SIM_PARAMS):
        known, _ = vehicle_from_params(log.params)
        return known, "log (FLOG_* vehicle of a simulated log)"
    return None, "identified"


def vehicle_rate_lead_s(log: FlightLog, gains: AsFlownGains) -> float:
    """How much earlier than the logged body rates the vehicle's own rates ran, s.

    ArduPilot's RATE.R/P/Y are ``ahrs.get_gyro()``, the gyro after INS_GYRO_FILTER's two-pole
    low-pass -- the signal its rate loop read -- and the simulated as_flown rate loop applies that
    filter again to the plant's rates. So the plant (reconstruction, estimator correction,
    identification, initial state) flies the logged rates moved earlier by the filter's group
    delay (:func:`flightlog.replay.kernels.lowpass2_delay_s`), and the simulated loop measures,
    after its filter, what the log recorded. 0 for this simulator's logs (they record the plant's
    rates: :func:`flightlog.replay.frames.logs_plant_rates`).
    """
    return 0.0 if logs_plant_rates(log) else lowpass2_delay_s(gains.gyro_filter_hz)


def replay_log(log: FlightLog, *, mode: str = "full", controllers: Sequence[str] = DEFAULT_CONTROLLERS,
               vehicle: VehicleParams | None = None, disturbances: DisturbanceSet | None = None,
               seed: int = 1, dt_s: float = DEFAULT_DT_S, reconstruct_disturbance: bool = True,
               spreads: bool = True, identify_by_output_error: bool = True,
               recorded: Evaluation | None = None, tuning: str = "as_logged",
               tuning_environment: str = "outdoor", estimator: bool = True, navigation: bool = True) -> ReplayResult:
    """Replay ``log`` (module docstring).

    Parameters
    ----------
    log : FlightLog
    mode : ``"attitude"`` or ``"full"``
        Full falls back to attitude, with a note, when the log has no position targets.
    controllers : names
        Any spellings the registry knows; ``as_flown`` is the self-replay.
    vehicle : VehicleParams, optional
        The plant instead of the identified one (no uncertainty spreads then).
    disturbances : DisturbanceSet, optional
        Extra disturbances on top of the reconstructed one (seeded by ``seed``).
    reconstruct_disturbance : bool
        False: every run flies in still air (the old replay; explains nothing about controllers).
    spreads : bool
        Re-run at the ends of the plant's uncertainty ranges.
    identify_by_output_error : bool
        Identify the control effectiveness and rate damping by output error
        (``flightlog.replay.output_error``: a few dozen extra self-replays) instead of keeping
        the priors.
    dt_s : float
        Simulation step, s.
    estimator : bool
        With a reconstruction: every run's controller measures the simulated attitude plus the
        estimator correction (``flightlog.replay.estimator``), and the attitude fidelity compares
        that estimate with ATT. False: the controllers measure the simulated attitude itself.
    navigation : bool
        Full mode with a reconstruction and a logged velocity: every run's controller measures the
        simulated position plus the navigation correction (``flightlog.replay.position_estimate``:
        the logged position less the integral of the logged velocity), and the position fidelity
        compares that estimate with the logged position, as ``estimator`` does for the attitude
        (the flight controller acted on its estimate, GPS corrections included). False: the
        simulated position itself (docs/replay_real_logs.md measures both).
    recorded : Evaluation, optional
        ``evaluate(log)`` (automatic phases) when the caller already has it: its pairs and
        flights are used instead of evaluating the log again (its step responses are left out
        of the replay's recorded run). Default: the log is evaluated here.
    tuning : ``"as_logged"`` or ``"matched"``
        The gains of the hybrid and the cascade PID: as logged (the log's PARM, the hybrid's
        defaults) or matched by :mod:`flightlog.replay.tuning` for the replay's vehicle in
        ``tuning_environment`` (``outdoor`` by default). ``as_flown`` always flies the log's gains.
        Each run records its tuning (``ReplayRun.tuning``).
    """
    check_mode(mode)
    if recorded is not None and recorded.phases_overridden:
        raise UsageError("replay_log: the recorded evaluation must use the automatically found phases")
    if recorded is None:
        recorded = evaluate(log, responses=False, require_pairs=False)
    else:
        recorded = dataclasses.replace(recorded, flights=tuple(dataclasses.replace(fe, responses=())
                                                               for fe in recorded.flights))
    plan: ReplayPlan = plan_replay(log, mode, recorded.pairs)
    names = tuple(dict.fromkeys(canonical_name(name) for name in controllers))
    notes: list[str] = list(plan.notes)
    version = None
    if log.firmware is not None and getattr(log.firmware, "major", None) is not None:
        version = (log.firmware.major, log.firmware.minor or 0)
    gains = as_flown_gains(log.params, version)
    rec = recorded_signals(log, gains.output_scale)
    # the vehicle's own rates (plant, reconstruction, estimator, identification); the controller's
    # warm start and the output fidelity keep the rates as logged, the gyro its rate loop read
    lead_s = vehicle_rate_lead_s(log, gains)
    vrec = rec.with_rates_advanced(lead_s)
    if lead_s > 0.0 and rec.rates is not None:
        notes.append(f"RATE's body rates are the gyro after INS_GYRO_FILTER ({gains.gyro_filter_hz:g} Hz), which the "
                     f"simulated rate loop applies again: the vehicle's rates are taken {lead_s * 1000:.1f} ms "
                     "earlier (the filter's group delay)")
    can_reconstruct = (reconstruct_disturbance and rec.attitude is not None and rec.rates is not None
                       and rec.rate_outputs is not None)
    recon_note = None
    if not can_reconstruct:
        recon_note = ("not reconstructed: " + "; ".join(rec.notes) if rec.notes and reconstruct_disturbance
                      else "not asked for" if not reconstruct_disturbance else "not reconstructed: no ATT attitude")
        notes.append("no disturbance reconstruction: the simulated runs fly in still air, so their fidelity says "
                     "nothing about the controllers (" + recon_note + ")")
    flights = [fe.flight for fe in recorded.flights]
    bases = [plan.pairs[a].time_s for a in plan.needed]
    if can_reconstruct:
        bases += [rec.rates.time_s, rec.attitude.time_s]
        if plan.mode == "full" and rec.velocity is not None:
            bases.append(rec.velocity.time_s)
    chirps = sysid_segments(log)
    if flights or not log.armed_intervals():
        windows, wnotes = replay_windows(flights, bases, setpoint_span(plan.pairs, plan.needed),
                                         excluded=unreplayed_spans(chirps))
        notes += wnotes
    else:
        windows = []
        notes.append("the log was armed but no flight was found (a ground test): nothing to replay")
    if not flights and windows:
        notes.append("no flight found in the recorded log (and no arming records): the whole span of the "
                     "setpoints replayed as one window, ground time included")
    known, vehicle_source = _known_vehicle(log, vehicle)
    airborne = [(w.start_s, w.end_s) for w in windows]
    ident = identify(vrec, log.params, gains, airborne, frame_class_of(log)) if known is None else None
    if ident is not None and chirps:
        ident = with_sysid(ident, [e for e in (identify_segment(vrec, c) for c in chirps) if e is not None])
    if ident is not None:
        notes += list(ident.notes)
        by_flight: dict[int, list[tuple[float, float]]] = {}
        for w in windows:
            by_flight.setdefault(w.flight, []).append((w.start_s, w.end_s))
        notes += hover_throttle_changes(rec, by_flight)
    plant = _plant_of(known) if known is not None else _identified_plant(ident)
    refs = tuple(window_reference(log, plan, w, vrec, plant.vehicle, dt_s, gains) for w in windows)
    for ref in refs:
        notes += [n for n in ref.notes if n not in notes]

    corrections = (tuple(estimator_correction(vrec, r.reference.time_s) for r in refs)
                   if can_reconstruct and estimator else ())
    corr = corrections or None
    positions = (tuple(position_correction(recorded_position(plan, r.reference.time_s), rec.velocity,
                                           r.reference.time_s) for r in refs)
                 if can_reconstruct and navigation and plan.mode == "full" and rec.velocity is not None else ())
    pos = positions or None

    def recons_for(p: _Plant, corrected: bool = True) -> list[Reconstruction | None]:
        if not can_reconstruct:
            return [None] * len(refs)
        with_c = corrections if corrected and corrections else [None] * len(refs)
        return [reconstruct(vrec, (r.start_s, r.end_s), p.vehicle, p.effectiveness, p.hover_throttle,
                            translational=plan.mode == "full",
                            attitude_correction=(c.time_s, c.euler_rad) if c is not None else None,
                            unstabilized=_throttle_cut_span(r))
                for r, c in zip(refs, with_c)]

    if ident is not None and can_reconstruct and refs and identify_by_output_error:
        # identified without the estimator correction (with it the output error keeps the priors on
        # Erle-Brain3 and suweipeng: docs/replay_real_logs.md)
        ident = _output_error_effectiveness(ident, log, gains, rec, refs, lambda p: recons_for(p, False),
                                            disturbances, seed, dt_s)
        plant = _identified_plant(ident)

    recons = recons_for(plant)
    if not refs:
        return ReplayResult(log, plan.mode, mode, recorded, (), (), plant.vehicle, ident, vehicle_source, (),
                            recon_note, gains, tuple(dict.fromkeys(notes)),
                            disturbances.describe() if disturbances is not None else None, seed)
    eval_flights = _flights(recorded, refs[0].start_s, refs[-1].end_s)
    if not recorded.flights:
        recorded = dataclasses.replace(recorded, flights=_evaluate_over(recorded.pairs, eval_flights))
    per_flight_windows = _flight_windows(refs, eval_flights)
    all_windows = [(r.start_s, r.end_s) for r in refs]
    variant_plants = []
    if spreads and ident is not None:
        variant_plants = [(_identified_plant(ident, {key: end}), None) for key, end in VARIANTS]
        variant_plants = [(p, recons_for(p)) for p, _ in variant_plants]
    if tuning not in TUNINGS:
        raise UsageError(f"replay_log: unknown tuning {tuning!r}; known: {', '.join(TUNINGS)}")
    tuned = {}
    if tuning == "matched":
        env = tuning_env(tuning_environment)
        tuned = {name: matched_tuning(name, plant.vehicle, env) for name in names if name in TUNED_CONTROLLERS}
    runs = []
    for name in names:
        if name == "as_flown" and not can_reconstruct:
            notes.append("as_flown (self-replay) not run: it needs the reconstructed disturbance "
                         f"({recon_note})")
            continue
        ctrl = _controller(name, plant, log, gains, ident, tuned)
        results = _simulate_windows(ctrl, plant, refs, recons, disturbances, seed, dt_s, rec, corr, pos)
        run_log = _run_log(log, _replay_frames(results, refs, corr), f"<replay of {log.source.path} with {ctrl.name}>")
        pairs = _pairs_of(run_log, recorded.pairs)
        evaluation = Evaluation(log=run_log, flights=_evaluate_over(pairs, eval_flights), pairs=pairs,
                                phases_overridden=recorded.phases_overridden)
        flight_fid = tuple(compare(recorded.pairs, pairs, w) for w in per_flight_windows)
        stitched = stitch_results(results)
        outputs = stitched.output
        flight_out = tuple(output_fidelity(rec, stitched.time_s, outputs[:, O_OUT_ROLL:O_OUT_ROLL + 3],
                                           outputs[:, O_THROTTLE], w) for w in per_flight_windows)
        variant_fids = []
        for vplant, vrecons in variant_plants:
            vctrl = _controller(name, vplant, log, gains, ident, tuned)
            vresults = _simulate_windows(vctrl, vplant, refs, vrecons, disturbances, seed, dt_s, rec, corr, pos)
            vlog = _run_log(log, _replay_frames(vresults, refs, corr), f"<variant of {ctrl.name}>")
            vpairs = _pairs_of(vlog, recorded.pairs)
            variant_fids.append([compare(recorded.pairs, vpairs, w) for w in per_flight_windows])
        role = "still_air" if not can_reconstruct else ("self_replay" if name == "as_flown" else "counterfactual")
        warnings = _effort_warnings(ctrl.name, results, rec, all_windows) if role == "counterfactual" else []
        runs.append(ReplayRun(ctrl.name, results, run_log, evaluation, aggregate(flight_fid), role, flight_fid,
                              _aggregate_outputs(flight_out), flight_out, _spread(flight_fid, variant_fids),
                              tuple(warnings), controller_gains(ctrl),
                              (tuned[name] if name in tuned else as_logged(ctrl)).to_dict()))
        notes += [w for w in warnings if w not in notes]
        if role == "self_replay":
            notes += resolution_notes(rec, [(f.index, w) for f, w in zip(eval_flights, per_flight_windows)],
                                      [{a: fid.get(a, {}).get("baseline_rmse") for a in AXES} for fid in flight_fid])
    return ReplayResult(log, plan.mode, mode, recorded, tuple(runs), refs, plant.vehicle, ident, vehicle_source,
                        tuple(r for r in recons if r is not None), recon_note, gains, tuple(dict.fromkeys(notes)),
                        disturbances.describe() if disturbances is not None else None, seed, corrections, positions)


def _output_error_effectiveness(ident: IdentifiedVehicle, log: FlightLog, gains: AsFlownGains, rec: RecordedSignals,
                                refs: Sequence[LogReference], recons_for, disturbances, seed: int,
                                dt_s: float) -> IdentifiedVehicle:
    """:func:`flightlog.replay.output_error.refine_effectiveness` with as_flown self-replays."""
    windows = [(r.start_s, r.end_s) for r in refs]

    def ratios(b: tuple[float, float, float], damping: tuple[float, float, float]) -> list[float | None]:
        eff = {axis: dataclasses.replace(ident.effectiveness[axis], value=b[i], low=b[i], high=b[i])
               for i, axis in enumerate(AXES)}
        damp = {axis: dataclasses.replace(ident.rate_damping[axis], value=damping[i]) for i, axis in enumerate(AXES)}
        plant = _identified_plant(dataclasses.replace(ident, effectiveness=eff, rate_damping=damp))
        ctrl = _controller("as_flown", plant, log, gains, ident)
        results = _simulate_windows(ctrl, plant, refs, recons_for(plant), disturbances, seed, dt_s, rec)
        stitched = stitch_results(results)
        fid = output_fidelity(rec, stitched.time_s, stitched.output[:, O_OUT_ROLL:O_OUT_ROLL + 3],
                              stitched.output[:, O_THROTTLE], windows)
        return [fid.get(axis, {}).get("ratio") for axis in AXES]

    refined, _ = refine_effectiveness(ident, ratios)
    return refined


def _aggregate_outputs(per_flight: Sequence[dict]) -> dict:
    out = {}
    for axis in dict.fromkeys(a for f in per_flight for a in f):
        rows = [f[axis] for f in per_flight if axis in f and f[axis]["n"]]
        if not rows:
            continue
        n = sum(r["n"] for r in rows)
        rmse = math.sqrt(sum(r["rmse"] ** 2 * r["n"] for r in rows) / n)
        std = math.sqrt(sum(r["recorded_std"] ** 2 * r["n"] for r in rows) / n)
        out[axis] = {"rmse": rmse, "recorded_std": std, "ratio": rmse / std if std > 0 else None, "n": n, "unit": "1"}
    return out
