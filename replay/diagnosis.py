"""Where a self-replay's residual comes from: the controller model, the plant, or the closed loop.

A self-replay (``flightlog.replay.log_replay``) closes the loop of three models: the as-flown
controller, the identified plant, and the reconstructed disturbance. When it does not reproduce
the flight, two open-loop checks tell which part is wrong:

* :func:`controller_on_recorded_state` -- the **controller model**. The as-flown kernel is stepped
  on the *recorded* attitude and body rates (interpolated onto the simulation grid) with the
  window's reference (without the kernel's own INS_GYRO_FILTER on an ArduPilot log: its RATE
  body rates are already the filtered gyro the rate loop read), and its rate targets and outputs are compared with RATE.RDes/PDes/YDes and
  RATE.ROut/POut/YOut: ``ratio = rmse / std(recorded)`` per axis. Zero means ArduPilot's
  controller, as modelled, computes what the autopilot computed from the same inputs (to the
  extent the logged state, sampled at the log's rate, is the state the autopilot saw).
* :func:`plant_on_recorded_outputs` -- the **plant and reconstruction**. The identified plant
  is driven by the *recorded* outputs (RATE outputs and throttle) plus the reconstructed
  disturbance, open loop, from the recorded attitude and rates at the start of every ``horizon_s``
  stretch (the rotor speeds, driven by the recorded outputs alone, run on continuously);
  its attitude is compared with the recorded one (``ratio = rmse / baseline_rmse``, the
  fidelity ratio's denominator: setpoint vs recorded). The reconstruction is built so that this
  is near zero except for sampling: what remains is what the plant does differently from the
  Euler-form model the reconstruction inverts (mixer limits, rotor dynamics) and the integration
  of interpolated signals.

Neither check enters the self-replay: they only explain it. The closed-loop self-replay's ratio is
the third number (``ReplayRun.flight_fidelity``).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from flightlog.replay import log_replay
from flightlog.replay.controllers.as_flown import AsFlown, as_flown_step
from flightlog.replay.controllers.base import (
    M_ACC, O_OUT_ROLL, O_PITCH_D, O_RATE_P_D, O_ROLL_D, O_SIZE, O_TAU_X, O_THROTTLE, O_THRUST, R_THROTTLE,
    ControlOutput, torque_per_unit_output,
)
from flightlog.replay.disturbances import DisturbanceSet
from flightlog.replay.frames import logs_plant_rates
from flightlog.replay.identify import AXES
from flightlog.replay.mixer import mix
from flightlog.replay.plant import S_PN, S_ROLL, S_VN, S_W0, PlantOptions, pack_plant
from flightlog.replay.recorded import Channel, RecordedSignals
from flightlog.replay.resolution import axis_check, kinematic_consistency, recorded_measurements
from flightlog.replay.simulate import Reference, simulate
from flightlog.replay.vehicle import MAX_MOTORS, VehicleParams


def _inside(channel: Channel, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    keep = np.zeros(len(channel.time_s), dtype=bool)
    for lo, hi in windows:
        keep |= (channel.time_s >= lo) & (channel.time_s <= hi)
    return keep


def step_on_recorded_state(ctrl: AsFlown, reference: Reference, rec: RecordedSignals,
                           memory0: np.ndarray | None = None) -> np.ndarray:
    """The as-flown kernel stepped on the recorded state over ``reference``'s grid: its outputs (n, O_SIZE)."""
    meas = recorded_measurements(rec, reference.time_s)
    gains = ctrl.packed_gains()
    mem = np.zeros_like(ctrl._mem) if memory0 is None else np.array(memory0, dtype=np.float64, copy=True)
    out = np.zeros(O_SIZE)
    outputs = np.zeros((len(reference.time_s), O_SIZE))
    dt = reference.dt_s
    values = np.ascontiguousarray(reference.values)
    for k in range(len(reference.time_s)):
        as_flown_step(gains, mem, meas[k], values[k], dt, out)
        outputs[k] = out
    return outputs


def controller_on_recorded_state(ctrl: AsFlown, references: Sequence[Reference], rec: RecordedSignals,
                                 memories: Sequence[np.ndarray | None] | None = None,
                                 gyro_filtered: bool = False) -> dict:
    """Output fidelity of the controller model on the recorded state (module docstring).

    ``gyro_filtered``: the recorded body rates are already the gyro the rate loop read (after
    INS_GYRO_FILTER: ArduPilot's RATE.R/P/Y), so the kernel steps without its own gyro filter;
    False for a plant's rates (the simulator's logs, :func:`flightlog.replay.frames.logs_plant_rates`).
    Returns ``{"output": {axis: AxisCheck}, "rate_target": {axis: AxisCheck}}`` over the
    references' windows; ``scale`` is the recorded signal's standard deviation there.
    """
    if gyro_filtered and ctrl.gains.gyro_filter_hz > 0.0:
        ctrl = AsFlown(ctrl.vehicle, dataclasses.replace(ctrl.gains, gyro_filter_hz=0.0))
    memories = memories or [None] * len(references)
    times, outs = [], []
    for ref, mem0 in zip(references, memories):
        times.append(ref.time_s)
        outs.append(step_on_recorded_state(ctrl, ref, rec, mem0))
    windows = [(float(r.time_s[0]), float(r.time_s[-1])) for r in references]
    result: dict = {"output": {}, "rate_target": {}}
    for key, channel, column0 in (("output", rec.rate_outputs, O_OUT_ROLL), ("rate_target", rec.rate_targets,
                                                                               O_RATE_P_D)):
        if channel is None:
            continue
        keep = _inside(channel, windows)
        t_rec = channel.time_s[keep]
        for i, axis in enumerate(AXES):
            sim = np.full(len(t_rec), np.nan)
            for t, o, (lo, hi) in zip(times, outs, windows):
                here = (t_rec >= lo) & (t_rec <= hi)
                sim[here] = np.interp(t_rec[here], t, o[:, column0 + i])
            recorded = channel.values[keep, i]
            result[key][axis] = axis_check(sim, recorded, float(np.std(recorded)))
    return result


class PlaybackOutputs:
    """A controller (Python, no kernel) that replays the recorded rate outputs and throttle as
    torque and thrust on a vehicle: the plant check's open-loop input."""

    name = "recorded_outputs"
    kernel_id = None

    def __init__(self, vehicle: VehicleParams, rec: RecordedSignals, time_s: np.ndarray,
                 unstabilized: np.ndarray | None = None):
        self._tau = torque_per_unit_output(vehicle)
        self._tfull = vehicle.max_thrust_n
        self._u = np.column_stack([rec.rate_outputs.at(time_s, i) for i in range(3)])
        if unstabilized is not None:  # the throttle cut: the outputs reached no motor (as reconstructed)
            self._u[unstabilized] = 0.0
        self._thr = rec.throttle.at(time_s) if rec.throttle is not None else np.full(len(time_s),
                                                                                     vehicle.hover_throttle)
        self._k = 0
        self._out = np.zeros(O_SIZE)

    def reset(self) -> None:
        self._k = 0

    def packed_gains(self) -> np.ndarray:
        return np.zeros(0)

    def describe(self) -> dict:
        return {"controller": self.name, "gains": {}}

    def step(self, dt_s: float, measurement: np.ndarray, reference: np.ndarray) -> ControlOutput:
        k = min(self._k, len(self._thr) - 1)
        self._k += 1
        out = self._out
        out[:] = 0.0
        out[O_THRUST] = self._thr[k] * self._tfull
        out[O_TAU_X:O_TAU_X + 3] = self._u[k] * self._tau
        out[O_OUT_ROLL:O_OUT_ROLL + 3] = self._u[k]
        return ControlOutput(float(out[O_THRUST]), out[O_TAU_X:O_TAU_X + 3].copy(), out.copy())


def steady_rotor_speeds(vehicle: VehicleParams, output: np.ndarray) -> np.ndarray:
    """Rotor speeds (rad/s, MAX_MOTORS) that deliver a controller output's thrust and torques
    in steady state (the mixer's commands), so a run starts without a motor-lag transient."""
    wcmd = np.zeros(MAX_MOTORS)
    mix(output[O_THRUST], output[O_TAU_X], output[O_TAU_X + 1], output[O_TAU_X + 2],
        pack_plant(vehicle, PlantOptions(ground=False)), wcmd, np.zeros(2 * MAX_MOTORS))
    return wcmd


def plant_on_recorded_outputs(vehicle: VehicleParams, references, reconstructions, rec: RecordedSignals,
                              horizon_s: float, baseline: dict[str, float],
                              disturbance_rate_hz: float | None = None) -> dict:
    """Attitude error of the plant driven open loop by the recorded outputs plus the reconstructed
    disturbance, restarted from the recorded attitude and rates every ``horizon_s`` (module docstring).

    ``references`` are :class:`~flightlog.replay.log_reference.LogReference` (x0, grid, plant
    options); ``baseline`` the fidelity ratio's denominator per axis (deg); ``disturbance_rate_hz``
    how often the disturbance is sampled (default: as the self-replay samples it). Returns
    ``{axis: AxisCheck}`` on the recorded ATT samples (deg).
    """
    att = rec.attitude
    t_all, sim_all = [], []
    rng = np.random.default_rng(0)
    for ref, recon in zip(references, reconstructions):
        grid = ref.reference.time_s
        dist = DisturbanceSet((recon.disturbance(vehicle),))
        start = 0
        rotors = None
        step = max(2, int(round(horizon_s / ref.reference.dt_s)))
        while start < len(grid) - 1:
            stop = min(len(grid), start + step)
            t = grid[start:stop]
            sub = Reference(t, ref.reference.values[start:stop], ref.reference.armed[start:stop])
            x0 = ref.x0.copy()
            meas = recorded_measurements(rec, t[:1])[0]
            x0[S_ROLL:S_ROLL + 6] = meas[S_ROLL:S_ROLL + 6]
            playback = PlaybackOutputs(vehicle, rec, t, sub.values[:, R_THROTTLE] < 0.0)
            if rotors is None:  # the window's start: in steady state, as the reconstruction starts
                rotors = steady_rotor_speeds(vehicle, playback.step(0.0, meas, sub.values[0]).values)
                playback.reset()
            x0[S_W0:S_W0 + MAX_MOTORS] = rotors
            rate_hz = disturbance_rate_hz or log_replay.reconstructed_disturbance_rate_hz(ref, recon)
            result = simulate(playback, vehicle, sub, x0=x0, disturbances=dist, rng=rng,
                              plant_options=ref.plant_options, disturbance_rate_hz=rate_hz)
            rotors = result.state[-1, S_W0:S_W0 + MAX_MOTORS].copy()  # driven by the outputs alone: continuous
            t_all.append(result.time_s)
            sim_all.append(result.state[:, S_ROLL:S_ROLL + 3])
            start = stop - 1 if stop < len(grid) else stop
    out = {}
    t_sim = np.concatenate(t_all)
    sim = np.concatenate(sim_all)
    order = np.argsort(t_sim, kind="stable")
    t_sim, sim = t_sim[order], sim[order]
    windows = [(r.start_s, r.end_s) for r in references]
    keep = _inside(att, windows)
    for i, axis in enumerate(AXES):
        simulated = np.interp(att.time_s[keep], t_sim, sim[:, i])
        err = np.degrees(simulated - att.values[keep, i])
        if axis == "yaw":
            err = (err + 180.0) % 360.0 - 180.0
        out[axis] = axis_check(err, np.zeros_like(err), baseline.get(axis, math.nan))
    return out


def diagnose(log, horizon_s: float = 1.0) -> dict | None:
    """The three checks of the module docstring for one log's attitude-mode self-replay.

    Returns per axis ``{ctrl_tgt, ctrl_out, kin, plant: AxisCheck, loop: float}`` (``loop`` the
    closed-loop fidelity ratio over all flights), or None when nothing was replayed or no
    disturbance could be reconstructed.
    """
    result = log_replay.replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
    if not result.runs or not result.reconstructions:
        return None
    run = result.runs[0]
    plant = log_replay.nominal_plant(result)
    ctrl = log_replay._controller("as_flown", plant, log, result.gains, result.identified)
    rec = log_replay.recorded_signals(log, result.gains.output_scale)
    memories = [log_replay._warm_memory(ctrl, recon, plant, rec) for recon in result.reconstructions]
    ctrl_check = controller_on_recorded_state(ctrl, [r.reference for r in result.references], rec, memories,
                                              gyro_filtered=not logs_plant_rates(log))
    baseline = {a: run.fidelity[a]["baseline_rmse"] for a in AXES if a in run.fidelity}
    # the plant and the log's kinematics on the vehicle's rates, as the reconstruction takes them
    vrec = rec.with_rates_advanced(log_replay.vehicle_rate_lead_s(log, result.gains))
    plant_check = plant_on_recorded_outputs(plant.vehicle, result.references, result.reconstructions, vrec,
                                            horizon_s, baseline)
    kin = kinematic_consistency(vrec, [(r.start_s, r.end_s) for r in result.references], horizon_s, baseline)
    out = {}
    for axis in AXES:
        out[axis] = {"ctrl_tgt": ctrl_check["rate_target"].get(axis), "ctrl_out": ctrl_check["output"].get(axis),
                     "kin": kin.get(axis), "plant": plant_check.get(axis),
                     "loop": run.fidelity.get(axis, {}).get("ratio")}
    return out


def position_controller_on_recorded_state(ctrl: AsFlown, result: "log_replay.ReplayResult", rec: RecordedSignals,
                                          plant: "log_replay._Plant | None" = None) -> dict:
    """Full mode's controller check: the as-flown kernel in ``MODE_POSITION`` stepped on the
    *recorded* position (the position pairs' actual), EKF velocity and its derivative, attitude
    and rates; its lean-angle targets vs ATT.DesRoll/DesPitch (deg) and its throttle vs the
    logged motor throttle, each an :class:`~flightlog.replay.resolution.AxisCheck` (``rmse / std(recorded)``), and under
    ``bias`` their mean differences (deg, throttle). The controller starts as the self-replay's
    does (``plant`` given: :func:`~flightlog.replay.log_replay._warm_memory`), else from zeros.
    ``result`` is a full-mode :class:`~flightlog.replay.log_replay.ReplayResult`; {} when it has
    no position windows, velocity or attitude targets."""
    if result.mode != "full" or rec.velocity is None or rec.attitude_target is None:
        return {}
    pairs = result.recorded.pairs
    vertical = "z" if "z" in pairs else "alt"
    sims, times = [], []
    for ref, recon in zip(result.references, result.reconstructions):
        t = ref.reference.time_s
        meas = recorded_measurements(rec, t)
        for col, axis in ((0, "x"), (1, "y"), (2, vertical)):
            pair = pairs[axis]
            ok = np.isfinite(pair.time_s) & np.isfinite(pair.actual)
            sign = -1.0 if col == 2 else 1.0
            meas[:, S_PN + col] = sign * np.interp(t, pair.time_s[ok], pair.actual[ok])
        vel = np.column_stack([rec.velocity.at(t, i) for i in range(3)])
        meas[:, S_VN:S_VN + 3] = vel
        meas[:, M_ACC:M_ACC + 3] = np.gradient(vel, t, axis=0)
        gains = ctrl.packed_gains()
        mem = (log_replay._warm_memory(ctrl, recon, plant, rec, ref) if plant is not None else None)
        mem = np.zeros_like(ctrl._mem) if mem is None else mem
        out = np.zeros(O_SIZE)
        rows = np.zeros((len(t), 3))
        values = np.ascontiguousarray(ref.reference.values)
        for k in range(len(t)):
            as_flown_step(gains, mem, meas[k], values[k], ref.reference.dt_s, out)
            rows[k] = (out[O_ROLL_D], out[O_PITCH_D], out[O_THROTTLE])
        sims.append(rows)
        times.append(t)
    windows = [(float(t[0]), float(t[-1])) for t in times]
    checks: dict = {"bias": {}}
    for name, channel, column, scale in (("roll_target", rec.attitude_target, 0, 180.0 / math.pi),
                                         ("pitch_target", rec.attitude_target, 1, 180.0 / math.pi),
                                         ("throttle", rec.throttle, 0, 1.0)):
        if channel is None:
            continue
        keep = _inside(channel, windows)
        t_rec = channel.time_s[keep]
        sim = np.full(len(t_rec), np.nan)
        for t, rows, (lo, hi) in zip(times, sims, windows):
            here = (t_rec >= lo) & (t_rec <= hi)
            sim[here] = np.interp(t_rec[here], t, rows[:, {"roll_target": 0, "pitch_target": 1,
                                                           "throttle": 2}[name]])
        recorded = channel.values[keep, column]
        checks[name] = axis_check(sim * scale, recorded * scale, float(np.std(recorded * scale)))
        ok = np.isfinite(sim)
        checks["bias"][name] = float(np.mean(sim[ok] - recorded[ok]) * scale) if ok.any() else math.nan
    return checks
