"""What a recorded log asks the simulated vehicle to do, window by window.

:func:`plan_replay` decides the mode a log supports (``attitude``: the logged attitude targets and
throttle drive the attitude loop; ``full``: the logged position and height targets drive the
whole stack, falling back to attitude when the log has none) and finds its signal pairs.
:func:`replay_windows` cuts each recorded flight down to what is replayed: the airborne interval
(liftoff to touchdown) without the flight's unscored windows (crash) and split at logging gaps
of the signals the replay reads. :func:`window_reference` builds one window's
:class:`~flightlog.replay.simulate.Reference` and initial state from the recorded state at its
start.

Reference channels: the attitude targets (ATT DesRoll/DesPitch/DesYaw, after ArduPilot's input
shaping) with their Euler rates (the smoothed derivative) as the feed-forward (the yaw target's
discontinuities -- EKF yaw resets, the 3.x overshoot limit -- left out: :func:`yaw_target_steps`;
no roll/pitch rate where 3.3 feeds none forward: :func:`lean_feedforward_off`); the logged motor
throttle, ``THROTTLE_CUT`` where a 3.x pilot's throttle is at zero in STABILIZE / ACRO (:func:`throttle_cut`); in full mode the position targets (PSCN/E/D TP*, PSC, NTUN, CTUN DAlt) with DV*/DA*
as velocity and acceleration feed-forward where logged, else the derivatives of the smoothed
target.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.ndimage import gaussian_filter1d

from flightlog.errors import MissingMessageError, UsageError
from flightlog.evaluation.phases import Flight
from flightlog.ardupilot import NAVIGATION_MODES
from flightlog.evaluation.signals import SignalPair, mode_mask, signal_pairs, wrap_deg
from flightlog.log import FlightLog
from flightlog.replay.ardupilot_gains import AsFlownGains, generation_of
from flightlog.replay.controllers.as_flown import ACCEL_Z_MPS2
from flightlog.replay.controllers.base import (
    MODE_ATTITUDE, MODE_POSITION, R_AN, R_MODE, R_PITCH, R_PN, R_ROLL, R_ROLL_RATE, R_SIZE, R_THROTTLE, R_VN,
    R_YAW, THROTTLE_CUT,
)
from flightlog.replay.kernels import sqrt_controller
from flightlog.replay.plant import S_ROLL_RATE, PlantOptions, initial_state
from flightlog.replay.reconstruct import euler_rates
from flightlog.replay.recorded import RecordedSignals, gap_free_spans
from flightlog.replay.simulate import Reference
from flightlog.replay.vehicle import VehicleParams

ATTITUDE_AXES = ("roll", "pitch", "yaw")
POSITION_AXES = ("x", "y", "z", "alt")
#: a window shorter than this is not replayed, s
MIN_WINDOW_S = 5.0
#: the replay starts this long after liftoff and ends this long before touchdown (ground contact), s
AIRBORNE_MARGIN_S = 2.0
#: a crash flight is replayed up to this long before its detected loss of control, s: on the shared
#: logs' six judged crashes the detector's onset lies -0.03 to +0.25 s from the judged one
#: (tests/test_detector_vs_truth.py); twice the latest of them
CRASH_LEAD_S = 0.5
#: smoothing of targets before differentiating them (feed-forward), s
FF_SMOOTH_S = 1.0
#: the pilot's largest yaw-rate command when the log does not say (PILOT_Y_RATE / ACRO_YAW_P x 45), deg/s
PILOT_YAW_RATE_DEG_S = 202.5
#: a logged yaw-target step faster than this many times the pilot's largest command is a
#: discontinuity, not commanded motion (margin for timestamp jitter)
YAW_STEP_MARGIN = 1.5


@dataclass(frozen=True)
class ReplayPlan:
    """The mode a log's replay uses, its signal pairs and why it differs from the one asked."""

    mode: str
    requested_mode: str
    pairs: dict
    vertical: str | None
    needed: tuple[str, ...]
    notes: tuple[str, ...] = ()


def check_mode(mode: str) -> None:
    """Raise :class:`~flightlog.errors.UsageError` unless ``mode`` is ``attitude`` or ``full``."""
    if mode not in ("attitude", "full"):
        raise UsageError(f"replay mode must be attitude or full, got {mode!r}")


def plan_replay(log: FlightLog, mode: str, pairs: dict[str, SignalPair] | None = None) -> ReplayPlan:
    """The mode, setpoint pairs and notes of a replay of ``log`` asked in ``mode`` (``pairs``: the
    log's already extracted pairs, else they are extracted here).

    Raises
    ------
    flightlog.errors.UsageError
        ``mode`` is not ``attitude`` or ``full``.
    flightlog.errors.MissingMessageError
        The log has no roll and pitch setpoints.
    """
    check_mode(mode)
    wanted = ATTITUDE_AXES + POSITION_AXES
    pairs = signal_pairs(log, wanted) if pairs is None else {a: pairs[a] for a in wanted if a in pairs}
    if "roll" not in pairs or "pitch" not in pairs:
        raise MissingMessageError(["ATT (DesRoll, DesPitch)"], log.messages.keys(),
                                  what=f"{log.source.path}: replay needs attitude setpoints")
    notes: tuple[str, ...] = ()
    used = mode
    vertical = "z" if "z" in pairs else ("alt" if "alt" in pairs else None)
    if mode == "full" and not ("x" in pairs and "y" in pairs and vertical is not None):
        missing = [a for a in ("x", "y") if a not in pairs] + ([] if vertical else ["z/alt"])
        notes = ("full replay needs position and height targets (PSCN/PSCE/PSCD TP*, PSC TPX/TPY, "
                 f"NTUN DPosX/DPosY, CTUN DAlt); this log has none for {', '.join(missing)}: "
                 "replayed in attitude mode",)
        used = "attitude"
    needed = ("roll", "pitch") + (("x", "y", vertical) if used == "full" else ())
    return ReplayPlan(used, mode, pairs, vertical, needed, notes)


# ----------------------------------------------------------------------------- windows


def airborne_interval(flight: Flight) -> tuple[float, float]:
    """Liftoff to touchdown where known, else the takeoff phase's start to the land phase's end,
    else the flight (s since boot), each end moved :data:`AIRBORNE_MARGIN_S` inwards (out of
    ground contact). A flight ending in a crash ends :data:`CRASH_LEAD_S` before its loss of control
    (the crash window's start, met in the air: no ground margin)."""
    lo = flight.liftoff_s if math.isfinite(flight.liftoff_s) else _phase_edge(flight, "takeoff", 0, "start_s")
    crash = getattr(flight, "crash_window", None)
    if math.isfinite(flight.touchdown_s):
        hi = flight.touchdown_s - AIRBORNE_MARGIN_S
    elif crash is not None:
        hi = float(crash.start_s) - CRASH_LEAD_S
    else:
        hi = _phase_edge(flight, "land", -1, "end_s") - AIRBORNE_MARGIN_S
    return max(lo, flight.start_s) + AIRBORNE_MARGIN_S, min(hi, flight.end_s - AIRBORNE_MARGIN_S)


def _phase_edge(flight: Flight, name: str, fallback: int, edge: str) -> float:
    """``edge`` of the named phase, else of the first / last phase, else of the flight."""
    phase = flight.phase(name) or (flight.phases[fallback] if flight.phases else None)
    return float(getattr(phase if phase is not None else flight, edge))


def unscored_windows(flight: Flight) -> tuple[tuple[float, float], ...]:
    """The flight's windows that are neither scored nor replayed (a crash), s since boot."""
    return tuple((float(w.start_s), float(w.end_s)) for w in getattr(flight, "unscored", ()) if w is not None)


def _subtract(span: tuple[float, float], holes: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    pieces = [span]
    for lo, hi in holes:
        nxt = []
        for a, b in pieces:
            if hi <= a or lo >= b:
                nxt.append((a, b))
                continue
            if lo > a:
                nxt.append((a, lo))
            if hi < b:
                nxt.append((hi, b))
        pieces = nxt
    return pieces


@dataclass(frozen=True)
class ReplayWindow:
    """One stretch simulated in one go: seconds since boot and the flight it belongs to (1-based;
    0 for a log without flights)."""

    start_s: float
    end_s: float
    flight: int = 0


def replay_windows(flights: Sequence[Flight], time_bases: Sequence[np.ndarray],
                   span_s: tuple[float, float], min_length_s: float = MIN_WINDOW_S,
                   excluded: Sequence[tuple[float, float, str]] = ()) -> tuple[list[ReplayWindow], list[str]]:
    """The windows of each flight that are replayed (module docstring), and notes.

    Parameters
    ----------
    flights : sequence of Flight
        Empty: one window over ``span_s``.
    time_bases : sequence of arrays
        Sample times of every signal the replay reads; a logging gap in any of them splits.
    span_s : (start, end)
        Where the needed setpoints exist.
    excluded : sequence of (start_s, end_s, reason)
        Further stretches not replayed (a SYSTEMID chirp the model cannot fly), each noted.
    """
    notes: list[str] = []
    pieces: list[tuple[float, float, int]] = []
    if flights:
        for flight in sorted(flights, key=lambda f: f.start_s):
            lo, hi = airborne_interval(flight)
            holes = unscored_windows(flight)
            if holes:
                notes.append(f"flight {flight.index}: {', '.join(f'{a:.1f}-{b:.1f}' for a, b in holes)} s not replayed "
                             "(crash window)")
            pieces += [(a, b, flight.index) for a, b in _subtract((max(lo, span_s[0]), min(hi, span_s[1])), holes)]
    else:
        pieces = [(span_s[0], span_s[1], 0)]
    for lo, hi, why in excluded:
        if any(a < hi and b > lo for a, b, _ in pieces):
            notes.append(f"{lo:.1f}-{hi:.1f} s not replayed: {why}")
            pieces = [(a, b, index) for a0, b0, index in pieces for a, b in _subtract((a0, b0), [(lo, hi)])]
    windows: list[ReplayWindow] = []
    for lo, hi, index in pieces:
        spans = [(lo, hi)]
        for t in time_bases:
            spans = [s for a, b in spans for s in gap_free_spans(t, a, b)]
        windows += [ReplayWindow(a, b, index) for a, b in spans if b - a >= min_length_s]
    if not windows:
        what = "airborne stretch" if flights else "stretch of setpoints"
        notes.append(f"no {what} of at least {min_length_s:g} s without logging gaps: nothing replayed")
    return windows, notes


def setpoint_span(pairs: dict, axes: Sequence[str]) -> tuple[float, float]:
    """Where every needed setpoint has samples (s since boot)."""
    spans = []
    for axis in axes:
        t, _, _ = finite_samples(pairs[axis])
        if t.size:
            spans.append((float(t[0]), float(t[-1])))
    if not spans:
        return (math.nan, math.nan)
    return max(s[0] for s in spans), min(s[1] for s in spans)


# ----------------------------------------------------------------------------- references


@dataclass(frozen=True)
class LogReference:
    """The reference of one window.

    Attributes
    ----------
    mode : str
    window : ReplayWindow
    reference : Reference
    x0 : ndarray
        Initial plant state from the recorded state at the window start.
    plant_options : PlantOptions
    sources : dict
        Which log fields gave each reference channel.
    notes : list of str
    """

    mode: str
    window: ReplayWindow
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


def finite_samples(pair: SignalPair) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, desired, actual) of the samples with a finite time and desired value, unique times."""
    ok = np.isfinite(pair.time_s) & np.isfinite(pair.desired)
    t, idx = np.unique(pair.time_s[ok], return_index=True)
    return t, pair.desired[ok][idx], pair.actual[ok][idx]


def _actual_at(times_s, t: np.ndarray, act: np.ndarray, des: np.ndarray, angle: bool = False):
    """The logged actual at ``times_s`` (the desired where no actual is finite)."""
    ok = np.isfinite(act)
    t_use, v_use = (t[ok], act[ok]) if ok.any() else (t, des)
    if angle:
        v_use = np.degrees(np.unwrap(np.radians(v_use)))
    return np.interp(times_s, t_use, v_use)


def _on_grid(t_grid: np.ndarray, t: np.ndarray, values: np.ndarray, angle: bool = False) -> np.ndarray:
    if angle:
        values = np.degrees(np.unwrap(np.radians(values)))
    return np.interp(t_grid, t, values)


def _derivative(values: np.ndarray, dt_s: float, smooth_s: float) -> np.ndarray:
    smoothed = gaussian_filter1d(values, smooth_s / dt_s, mode="nearest") if smooth_s > 0 else values
    return np.gradient(smoothed, dt_s)


def _logged_samples(log: FlightLog, message: str, cols: Sequence[str], min_samples: int = 1
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """(time_s, (n, k) values) of ``message``'s ``cols`` on the rows where the time and every
    column are finite, one row per time stamp (the first); None without the columns or with fewer
    than ``min_samples`` such rows."""
    frame = log.messages.get(message)
    if frame is None or "time_s" not in frame.columns or any(c not in frame.columns for c in cols):
        return None
    t = frame["time_s"].to_numpy(dtype=np.float64)
    v = np.column_stack([frame[c].to_numpy(dtype=np.float64) for c in cols])
    ok = np.isfinite(t) & np.all(np.isfinite(v), axis=1)
    t, idx = np.unique(t[ok], return_index=True)
    return (t, v[ok][idx]) if len(t) >= max(1, min_samples) else None


def _column(log: FlightLog, message: str, column: str) -> tuple[np.ndarray, np.ndarray] | None:
    found = _logged_samples(log, message, (column,))
    return (found[0], found[1][:, 0]) if found is not None else None


def target_offset_rates(log: FlightLog, letter: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(time_s, velocity, acceleration) of the position target's offset on one axis of a log whose
    PSCN/PSCE/PSCD carry both DP* and TP* (4.x with position offsets, e.g. the 4.7-dev
    ``andy8901`` log), None without both.

    Such a log's AC_PosControl logs the desired position, velocity and acceleration (DP*, DV*, DA*:
    the path the mode asked for) and the target position (TP* = DP* + the offset, e.g. the
    rangefinder's surface-tracking offset on the vertical, logged on its own as PSOT), and its
    velocity target adds the offset's velocity to DV* (TV* = DV* + offset velocity + the position
    correction; likewise the acceleration). The offset's velocity is ``d(TP*)/dt - DV*``, from the
    logged samples (TP* is continuous where DP* and the offset jump against each other when the
    offset is reset), its acceleration the derivative of that. Zero where DP* = TP*."""
    frame = log.messages.get(f"PSC{letter}")
    if frame is None or f"DP{letter}" not in frame.columns:
        return None
    found = _logged_samples(log, f"PSC{letter}", (f"TP{letter}", f"DV{letter}"), min_samples=3)
    if found is None:
        return None
    t, (tp, dv) = found[0], found[1].T
    vel = np.gradient(tp, t) - dv
    return t, vel, np.gradient(vel, t)


#: NTUN (3.x) logs positions and velocities in cm and cm/s; CTUN.DCRt is cm/s
NTUN_SCALE = 0.01
#: a desired velocity recovered from a 3.x log is kept only where it agrees with the derivative
#: of the logged target to this fraction of its rms (else the log's columns are not the 3.x
#: position controller's, and the smoothed derivative is used)
DESIRED_VELOCITY_TOLERANCE = 0.25


def desired_velocity(t: np.ndarray, target: np.ndarray, actual: np.ndarray, vel_target: np.ndarray,
                     p: float, accel_limit: float) -> tuple[np.ndarray, np.ndarray]:
    """(the desired velocity (n, k) a 3.x position controller moved its target with, the target's
    own derivative (n, k)) from its logged target, position and velocity target:
    ``vel_target - sqrt_controller(|target - actual|)`` along the error (``pos_to_rate_xy`` /
    ``pos_to_rate_z``: the velocity target is the square-root controller on the position error
    plus the desired velocity, and ``pos_target += vel_desired dt``, so the two agree where the
    columns are that controller's: :func:`fits`)."""
    err = target - actual
    dist = np.sqrt(np.sum(err * err, axis=1))
    corr = np.array([sqrt_controller(float(d), p, accel_limit, 0.0) for d in dist])
    k = np.where(dist > 1e-9, corr / np.maximum(dist, 1e-9), p)
    derivative = np.column_stack([np.gradient(target[:, i], t) for i in range(target.shape[1])])
    return vel_target - k[:, None] * err, derivative


def fits(t: np.ndarray, desired: np.ndarray, derivative: np.ndarray, start_s: float, end_s: float) -> float | None:
    """The rms distance (m/s) of ``desired`` from ``derivative`` over ``[start_s, end_s]`` where it is
    within :data:`DESIRED_VELOCITY_TOLERANCE` of the desired velocity's rms there, else None."""
    inside = (t >= start_s) & (t <= end_s)
    if inside.sum() < 5:
        return None
    d, g = desired[inside], derivative[inside]
    spread = float(np.sqrt(np.mean(d ** 2)))
    miss = float(np.sqrt(np.mean((d - g) ** 2)))
    return miss if miss <= DESIRED_VELOCITY_TOLERANCE * max(spread, 1e-6) else None


def ntun_desired_velocity(log: FlightLog, posxy_p: float, accel_xy_mps2: float
                          ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(time_s, desired, derivative), each (n, 2) north/east m/s: a 3.x log's desired horizontal
    velocity -- the feed-forward its position target moves with -- from NTUN's target
    (DPosX/Y), position (PosX/Y) and velocity target (DVelX/Y), by :func:`desired_velocity` with
    POS_XY_P, and the target's derivative; None without them. On ``dronekitla`` the two agree to
    0.09 m/s rms against 3.4 m/s of motion, where a 1 s smoothed derivative is 1.0 m/s off."""
    found = _logged_samples(log, "NTUN", ("DPosX", "DPosY", "PosX", "PosY", "DVelX", "DVelY"), min_samples=5)
    if found is None:
        return None
    t, v = found
    v = v * NTUN_SCALE
    return (t, *desired_velocity(t, v[:, 0:2], v[:, 2:4], v[:, 4:6], posxy_p, accel_xy_mps2))


def ctun_desired_climb(log: FlightLog, posz_p: float, accel_z_mps2: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(time_s, desired, derivative), each (n, 1) m/s up: a 3.x log's desired climb rate from
    CTUN's altitude target (DAlt, m), altitude (Alt, m) and climb-rate target (DCRt, cm/s), by
    :func:`desired_velocity` with POS_Z_P; None without them (``dronekitla``: 0.007 m/s rms from
    d(DAlt)/dt in flight against 0.41 m/s, where a 1 s smoothed derivative is 0.19 m/s off)."""
    found = _logged_samples(log, "CTUN", ("DAlt", "Alt", "DCRt"), min_samples=5)
    if found is None:
        return None
    t, v = found
    return (t, *desired_velocity(t, v[:, 0:1], v[:, 1:2], v[:, 2:3] * NTUN_SCALE, posz_p, accel_z_mps2))


def _feedforward(log: FlightLog, t_grid: np.ndarray, pos: np.ndarray, letter: str, dt_s: float,
                 sources: dict, desired: tuple[np.ndarray, np.ndarray, str] | None = None
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration feed-forward: PSC DV*/DA* when logged (plus the target offset's
    rates where DP* and TP* are both logged, :func:`target_offset_rates`), else derivatives of the smoothed target (NED
    signs as ``pos``)."""
    dv = _column(log, f"PSC{letter}", f"DV{letter}")
    da = _column(log, f"PSC{letter}", f"DA{letter}")
    if dv is not None and da is not None:
        vel, acc = np.interp(t_grid, *dv), np.interp(t_grid, *da)
        sources[f"feedforward_{letter}"] = f"PSC{letter}.DV{letter}/DA{letter}"
        offset = target_offset_rates(log, letter)
        if offset is not None:
            t, o_vel, o_acc = offset
            vel = vel + np.interp(t_grid, t, o_vel)
            acc = acc + np.interp(t_grid, t, o_acc)
            sources[f"feedforward_{letter}"] += f" + the target offset's rates (d(TP{letter})/dt - DV{letter})"
        return vel, acc
    if desired is not None:  # (time_s, NED velocity on this axis, how): the 3.x desired velocity
        t, velocity, how = desired
        vel = np.interp(t_grid, t, velocity)
        sources[f"feedforward_{letter}"] = how + "; acceleration its smoothed derivative"
        return vel, _derivative(vel, dt_s, FF_SMOOTH_S)
    vel = _derivative(pos, dt_s, FF_SMOOTH_S)
    sources[f"feedforward_{letter}"] = "derivatives of the smoothed target"
    return vel, _derivative(vel, dt_s, FF_SMOOTH_S)


#: copter modes whose pilot throttle at zero stops stabilizing (3.x): STABILIZE, ACRO
THROTTLE_CUT_MODES = (0, 1)


def throttle_cut(log: FlightLog, t_grid: np.ndarray) -> np.ndarray:
    """Where the pilot's throttle input is at zero in STABILIZE or ACRO on a 3.x log (CTUN.ThI,
    3.3 ThrIn; the nearest sample): ArduPilot's ``throttle_zero``, which there calls
    ``set_throttle_out_unstabilized(0, true)`` -- zero throttle, rate loop relaxed onto the gyro,
    integrators reset, no stabilization (a flip's free fall). 4.x spools to ground idle instead
    and is left alone."""
    cut = np.zeros(len(t_grid), dtype=bool)
    fw = log.firmware
    if fw is None or getattr(fw, "major", None) is None or fw.major >= 4:
        return cut
    column = _column(log, "CTUN", "ThI") or _column(log, "CTUN", "ThrIn")
    if column is None:
        return cut
    t, pilot = column
    nearest = np.clip(np.searchsorted(t, t_grid), 1, len(t) - 1)
    nearest = np.where(np.abs(t[nearest - 1] - t_grid) <= np.abs(t[nearest] - t_grid), nearest - 1, nearest)
    zero = pilot[nearest] <= 0.0
    return zero & mode_mask(log, t_grid, THROTTLE_CUT_MODES)


#: copter modes whose lean angles come from the position controller (AUTO, GUIDED, LOITER, RTL,
#: CIRCLE, LAND, BRAKE, and POSHOLD's mix of pilot and brake): 3.3 and earlier fly them through
#: ``angle_ef_roll_pitch_rate_ef_yaw`` (or ``angle_ef_roll_pitch_yaw`` with an automatic heading)
LEAN_TARGET_MODES = NAVIGATION_MODES | frozenset({16})


def lean_feedforward_off(log: FlightLog, t_grid: np.ndarray) -> np.ndarray:
    """Where a 3.3 (or earlier) log flies a mode that feeds no roll or pitch rate forward
    (:data:`LEAN_TARGET_MODES`). There 3.3 calls ``angle_ef_roll_pitch_rate_ef_yaw``: the roll and
    pitch targets are the lean angles themselves (no input shaping) and only the earth-frame yaw
    rate is fed forward, whatever ATC_RATE_FF_ENAB says; the shaped targets and their rates
    (``angle_ef_roll_pitch_rate_ef_yaw_smooth``) are STABILIZE's, ALT_HOLD's and DRIFT's, and
    ACRO / SPORT feed the pilot's rates forward. (Read in the 3.3-era source for LOITER, AUTO and
    LAND; the other position modes are taken to do the same.) 3.4 and later shape every mode's
    lean angles (``input_euler_angle_roll_pitch_euler_rate_yaw``): nothing is marked."""
    off = np.zeros(len(t_grid), dtype=bool)
    if log.vehicle not in ("copter", "unknown"):
        return off
    version = log.firmware.major_minor if log.firmware is not None else None
    if generation_of(log.params or {}, version) != "3.3":
        return off
    return mode_mask(log, t_grid, LEAN_TARGET_MODES)


def pilot_yaw_rate_deg_s(params) -> float:
    """The largest yaw rate the pilot's stick commands, deg/s: PILOT_Y_RATE (4.x), else
    ACRO_YAW_P x 45 deg/s (3.x: STABILIZE / ALT_HOLD scale the stick's 4500 cdeg by ACRO_YAW_P),
    else :data:`PILOT_YAW_RATE_DEG_S`."""
    for name, scale in (("PILOT_Y_RATE", 1.0), ("ACRO_YAW_P", 45.0)):
        value = params.get(name) if params else None
        if value is not None and math.isfinite(float(value)) and float(value) > 0.0:
            return float(value) * scale
    return PILOT_YAW_RATE_DEG_S


def yaw_target_steps(t: np.ndarray, target_deg: np.ndarray, bound_deg_s: float) -> np.ndarray:
    """The logged yaw target (deg, unwrapped) without its discontinuities: each step between two
    samples faster than ``bound_deg_s`` is removed (the target held across it).

    ArduPilot moves its yaw target at the commanded rate, except when it shifts the target at
    once: by the EKF's yaw reset (the heading and the target jump together; ``check_ekf_yaw_reset``
    -> ``shift_ef_yaw_target``) and, in 3.x, when the heading runs away and the overshoot limit drags
    the target to within its angle of the heading. Those steps are not a commanded rate, and the
    feed-forward (the target's derivative) must not see them; the target angle itself keeps them.
    """
    if len(t) < 2:
        return target_deg
    step = np.diff(target_deg)
    dt = np.diff(t)
    fast = np.abs(step) > bound_deg_s * np.where(dt > 0.0, dt, np.inf)
    return target_deg - np.concatenate([[0.0], np.cumsum(np.where(fast, step, 0.0))])


def _attitude_channels(values: np.ndarray, pairs: dict, t_grid: np.ndarray, dt_s: float, sources: dict,
                       notes: list[str], params=None) -> tuple[float, float, float]:
    """Attitude targets (rad) and their Euler rates; returns the logged attitude at the start (rad).
    The yaw feed-forward leaves out the target's discontinuities (:func:`yaw_target_steps`)."""
    start = float(t_grid[0])
    euler0 = []
    for i, (axis, col) in enumerate((("roll", R_ROLL), ("pitch", R_PITCH), ("yaw", R_YAW))):
        if axis not in pairs or not finite_samples(pairs[axis])[0].size:
            euler0.append(0.0)
            notes.append("no yaw setpoint: yaw held at 0")
            continue
        t, des, act = finite_samples(pairs[axis])
        angle = axis == "yaw"
        target = np.radians(_on_grid(t_grid, t, des, angle=angle))
        moving = target
        if angle:
            bound = YAW_STEP_MARGIN * pilot_yaw_rate_deg_s(params)
            moving = np.radians(np.interp(t_grid, t, yaw_target_steps(
                t, np.degrees(np.unwrap(np.radians(des))), bound)))
        values[:, R_ROLL_RATE + i] = _derivative(moving, dt_s, 1.0 / max(pairs[axis].rate_hz, 1.0))
        values[:, col] = np.radians(wrap_deg(np.degrees(target))) if angle else target
        a0 = float(_actual_at(start, t, act, des, angle=angle))
        euler0.append(math.radians(float(wrap_deg(a0)) if angle else a0))
        sources[axis] = pairs[axis].spec.desired
    return euler0[0], euler0[1], euler0[2]


def _position_channels(log: FlightLog, values: np.ndarray, plan: ReplayPlan, t_grid: np.ndarray, dt_s: float,
                       sources: dict, gains: AsFlownGains | None = None) -> tuple[float, float, float]:
    """Position targets and feed-forward (NED); returns the recorded position at the start (NED).
    ``gains``: the position controller's (POS_XY_P, POS_Z_P, acceleration limits) for the 3.x
    desired velocities from NTUN and CTUN (:func:`ntun_desired_velocity`,
    :func:`ctun_desired_climb`), used in a window only where they fit (:func:`fits`)."""
    start, end = float(t_grid[0]), float(t_grid[-1])
    pos0 = []
    desired: dict[int, tuple[np.ndarray, np.ndarray, str] | None] = {0: None, 1: None, 2: None}
    if gains is not None and plan.pairs["x"].spec.desired.startswith("NTUN"):
        found = ntun_desired_velocity(log, gains.posxy_p, gains.accel_xy_mps2)
        miss = fits(*found, start, end) if found is not None else None
        if miss is not None:
            how = (f"NTUN.DVelX/Y - sqrt_controller(DPos - Pos) (the 3.x desired velocity; {miss:.2f} m/s rms "
                   "from d(DPos)/dt in the window)")
            desired[0] = (found[0], found[1][:, 0], how)
            desired[1] = (found[0], found[1][:, 1], how)
    if gains is not None and plan.pairs[plan.vertical].spec.desired == "CTUN.DAlt":
        found = ctun_desired_climb(log, gains.posz_p, ACCEL_Z_MPS2)
        miss = fits(*found, start, end) if found is not None else None
        if miss is not None:
            desired[2] = (found[0], -found[1][:, 0], f"CTUN.DCRt - sqrt_controller(DAlt - Alt) (the 3.x desired "
                                                      f"climb rate; {miss:.3f} m/s rms from d(DAlt)/dt in the window)")
    for axis, col, letter in (("x", 0, "N"), ("y", 1, "E"), (plan.vertical, 2, "D")):
        t, des, act = finite_samples(plan.pairs[axis])
        sign = -1.0 if col == 2 else 1.0  # heights are up-positive
        values[:, R_PN + col] = sign * _on_grid(t_grid, t, des)
        pos0.append(sign * float(_actual_at(start, t, act, des)))
        sources["z" if col == 2 else axis] = plan.pairs[axis].spec.desired
        vel, acc = _feedforward(log, t_grid, values[:, R_PN + col], letter, dt_s, sources, desired[col])
        values[:, R_VN + col] = vel
        values[:, R_AN + col] = acc
    return pos0[0], pos0[1], pos0[2]


def recorded_position(plan: ReplayPlan, t_grid: np.ndarray) -> np.ndarray:
    """The logged position the full-mode reference is compared with (the actuals of the x, y and
    vertical pairs, as the window's initial state takes them), NED m, on ``t_grid``."""
    out = np.zeros((len(t_grid), 3))
    for col, axis in enumerate(("x", "y", plan.vertical)):
        t, des, act = finite_samples(plan.pairs[axis])
        out[:, col] = (-1.0 if col == 2 else 1.0) * _actual_at(t_grid, t, act, des)
    return out


def window_reference(log: FlightLog, plan: ReplayPlan, window: ReplayWindow, rec: RecordedSignals,
                     vehicle: VehicleParams, dt_s: float, gains: AsFlownGains | None = None) -> LogReference:
    """The reference of one window and the recorded state at its start (module docstring);
    ``gains``: the log's as-flown gains (the 3.x NTUN feed-forward needs the position P)."""
    notes: list[str] = []
    sources: dict = {}
    start, end = window.start_s, window.end_s
    t_grid = start + np.arange(int(math.floor((end - start) / dt_s)) + 1) * dt_s
    values = np.zeros((len(t_grid), R_SIZE))
    euler0 = _attitude_channels(values, plan.pairs, t_grid, dt_s, sources, notes, log.params)
    no_ff = lean_feedforward_off(log, t_grid)
    if no_ff.any():
        values[no_ff, R_ROLL_RATE:R_ROLL_RATE + 2] = 0.0
        sources["lean_feedforward"] = ("none in 3.3 position-controller modes (angle_ef_roll_pitch_rate_ef_yaw) "
                                       f"for {no_ff.mean() * 100:.0f} % of the window")
    if rec.throttle is not None:
        values[:, R_THROTTLE] = np.clip(rec.throttle.at(t_grid), 0.0, 1.0)
        sources["throttle"] = rec.throttle.source
        cut = throttle_cut(log, t_grid)
        if cut.any():
            values[cut, R_THROTTLE] = THROTTLE_CUT
            notes.append(f"throttle cut by the pilot (STABILIZE/ACRO, throttle input 0) for {cut.mean() * 100:.0f} % "
                         "of the window: rate loop relaxed, no stabilization")
    else:
        values[:, R_THROTTLE] = vehicle.hover_throttle
        notes.append("no logged throttle (CTUN.ThO/ThrOut, RATE.AOut): hover thrust assumed")
        sources["throttle"] = "hover thrust (assumed)"
    if plan.mode == "full":
        values[:, R_MODE] = MODE_POSITION
        pos0 = _position_channels(log, values, plan, t_grid, dt_s, sources, gains)
    else:
        values[:, R_MODE] = MODE_ATTITUDE
        pos0 = (0.0, 0.0, -100.0)
    vel0 = (0.0, 0.0, 0.0)
    if rec.velocity is not None and plan.mode == "full":
        vel0 = tuple(float(rec.velocity.at(np.array([start]), i)[0]) for i in range(3))
    x0 = initial_state(pos0, euler0, velocity_ned_mps=vel0, rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    if rec.rates is not None:
        body = np.array([[float(rec.rates.at(np.array([start]), i)[0]) for i in range(3)]])
        x0[S_ROLL_RATE:S_ROLL_RATE + 3] = euler_rates(np.array([euler0[0]]), np.array([euler0[1]]), body)[0]
    reference = Reference(t_grid, values, np.ones(len(t_grid), dtype=bool))
    return LogReference(plan.mode, window, reference, x0, PlantOptions(ground=False), sources, notes)
