"""What a log can tell about its vehicle, each value with its provenance and a range.

:func:`identify` returns an :class:`IdentifiedVehicle`: every quantity the replay's plant needs as
an :class:`Estimate` (value, low, high, unit, provenance ``log`` | ``parameter`` | ``identified`` |
``prior``, source, note). Accelerations are all the replay needs, so mass and inertia are never
claimed: thrust enters per unit mass (the hover throttle gives ``T / m = g u / u_hover``) and
torque per unit inertia (the control effectiveness ``B``, angular acceleration per unit of the
rate controller's normalised output). :meth:`IdentifiedVehicle.vehicle` builds a
:class:`~flightlog.replay.vehicle.VehicleParams` that realises those accelerations through the
frame's motors (its inertia is chosen so that ``torque per unit output / I = B``).

Quantities:

* frame and motor count: FRAME_CLASS / FRAME_TYPE (4.x), FRAME (3.x) -- ``parameter``.
* hover throttle: the median of ``ThO cos(tilt)`` over steady hover (``identified``; range the
  10th-90th percentile), else CTUN.ThH (``log``), else MOT_THST_HOVER / THR_MID (``parameter``,
  +-25 %). The throttle the autopilot itself assumed (for the controller) is kept apart.
* thrust curve and battery: MOT_THST_EXPO, MOT_SPIN_MIN/MAX, MOT_BAT_VOLT_MAX/MIN with the
  logged voltage (``parameter`` / ``log``); reported, and used to say how much the thrust per
  throttle drifts over the flight when voltage compensation is off.
* control effectiveness ``B`` per axis: a ``prior`` from the tuned gains: a rate loop tuned to a
  crossover ``w_c`` implies ``B = w_c / |P + j w_c D|``, with ``w_c`` in
  :data:`CROSSOVER_PRIOR_RAD_S` (the range in which the flown gains keep the loop stable).
  ``flightlog.replay.output_error`` then claims (``identified``) the value whose self-replay
  reproduces the recorded outputs best, where that has a clear minimum. Least squares of the
  change of the body rate over one sample on the integral of the (lagged) output, high-pass
  filtered, on samples at >= :data:`MIN_IDENTIFY_RATE_HZ`, is reported in the note but not
  used: closed-loop data biases it (the disturbance and the output are correlated through the
  feedback; on known truth at 50 Hz it gave yaw 20.2 +- 1.5 rad/s^2 for a true 16.4).
  Where the log has a SYSTEMID chirp (SIDS / SIDD), ``flightlog.replay.sysid`` identifies the
  chirped axis's effectiveness from the frequency response against the logged chirp, which the
  disturbance does not bias (``identified``; the output error then leaves that axis alone).
* motor time constant: a ``prior`` of :data:`MOTOR_TAU_PRIOR_S` (it stands for the loop and ESC
  delay too), or ``identified`` by a SYSTEMID chirp; the least-squares fit's best lag is biased
  with its effectiveness.
* mass: a ``prior`` (it does not enter the accelerations; it only sizes the simulated rotors).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.ndimage import uniform_filter1d
from scipy.signal import lfilter

from flightlog.evaluation.flags import true_runs
from flightlog.replay.ardupilot_gains import AsFlownGains
from flightlog.replay.controllers.base import torque_per_unit_output
from flightlog.replay.recorded import RecordedSignals, gap_free_spans
from flightlog.replay.vehicle import FRAME_LAYOUTS, GRAVITY_MPS2, VehicleParams, ardupilot_frame, preset, vehicle_to_toml

PROVENANCES = ("log", "parameter", "identified", "prior")
AXES = ("roll", "pitch", "yaw")

#: rate-loop crossover assumed when no effectiveness keeps the flown gains stable, rad/s: (low, nominal, high)
CROSSOVER_PRIOR_RAD_S = {"roll": (15.0, 50.0, 200.0), "pitch": (15.0, 50.0, 200.0), "yaw": (1.0, 5.0, 25.0)}
#: margins a flown (tuned) loop is assumed to keep, for the effectiveness prior
MIN_PHASE_MARGIN_DEG = 20.0
MIN_GAIN_MARGIN_DB = 3.0
#: loop delay in the stability analysis (one 400 Hz step and the ESC), s
LOOP_DELAY_S = 0.0025
#: first-order motor lag prior, s: (low, nominal, high)
MOTOR_TAU_PRIOR_S = (0.02, 0.04, 0.08)
#: lags tried by the effectiveness fit, s
LAGS_S = (0.0, 0.01, 0.02, 0.03, 0.04, 0.06, 0.08)
#: the effectiveness is only identified from samples at least this fast, Hz
MIN_IDENTIFY_RATE_HZ = 20.0
#: ... and only claimed when the fit explains this much of the high-passed rate change
MIN_R2 = 0.6
#: ... and its standard error is at most this fraction of the value
MAX_REL_SE = 0.1
#: high-pass of the effectiveness fit: moving average removed over this window, s
HIGHPASS_WINDOW_S = 1.0
#: steady hover: |climb| and |vertical acceleration| and tilt below these
HOVER_CLIMB_MPS, HOVER_ACCEL_MPS2, HOVER_TILT_DEG = 0.3, 0.5, 20.0
#: fewest steady-hover samples for an identified hover throttle
MIN_HOVER_SAMPLES = 30
MASS_PRIOR_KG = (0.5, 1.5, 10.0)
@dataclass(frozen=True)
class Estimate:
    """One identified quantity.

    Attributes
    ----------
    value, low, high : float
        Best value and the range it is believed to lie in (``low <= value <= high``).
    unit : str
    provenance : str
        ``log`` (read from a logged signal), ``parameter`` (a PARM value), ``identified``
        (estimated from the flight data), ``prior`` (assumed, with a stated range).
    source : str
        Where exactly (field, parameter, method).
    note : str
    """

    value: float
    low: float
    high: float
    unit: str
    provenance: str
    source: str
    note: str = ""

    def __post_init__(self) -> None:
        if self.provenance not in PROVENANCES:
            raise ValueError(f"provenance must be one of {PROVENANCES}, got {self.provenance!r}")

    def at(self, end: str) -> float:
        """``value`` (``"nominal"``), ``low`` or ``high``."""
        return {"nominal": self.value, "low": self.low, "high": self.high}[end]

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class IdentifiedVehicle:
    """The plant a log supports (module docstring).

    Attributes
    ----------
    frame : str
    frame_source : str
    hover_throttle : Estimate
        Throttle (0..1) that carries the weight level; sets thrust per unit mass.
    controller_hover_throttle : Estimate
        The hover throttle the autopilot used (CTUN.ThH or MOT_THST_HOVER).
    effectiveness : dict of Estimate
        Per axis, angular acceleration per unit normalised output, rad/s^2.
    motor_time_constant : Estimate
        s.
    mass : Estimate
        kg (prior; sizes the simulated rotors only).
    thrust_curve : dict of Estimate
        MOT_THST_EXPO, MOT_SPIN_MIN, MOT_SPIN_MAX where logged.
    rate_damping : dict of Estimate
        Per axis, aerodynamic damping of the body rate, 1/s (``flightlog.replay.output_error``).
    battery : dict
        Voltage compensation and the logged voltage range.
    notes : tuple of str
    """

    frame: str
    frame_source: str
    hover_throttle: Estimate
    controller_hover_throttle: Estimate
    effectiveness: Mapping[str, Estimate]
    motor_time_constant: Estimate
    mass: Estimate
    thrust_curve: Mapping[str, Estimate] = field(default_factory=dict)
    battery: Mapping = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    rate_damping: Mapping[str, Estimate] = field(default_factory=lambda: {
        axis: Estimate(0.0, 0.0, 0.0, "1/s", "prior", "none assumed") for axis in AXES})

    def estimates(self) -> dict[str, Estimate]:
        """Every estimate by name (``effectiveness_roll`` ...)."""
        out = {"hover_throttle": self.hover_throttle, "controller_hover_throttle": self.controller_hover_throttle,
               "motor_time_constant_s": self.motor_time_constant, "mass_kg": self.mass}
        out.update({f"effectiveness_{axis}": est for axis, est in self.effectiveness.items()})
        out.update({f"rate_damping_{axis}": est for axis, est in self.rate_damping.items()})
        out.update(self.thrust_curve)
        return out

    def vehicle(self, ends: Mapping[str, str] | None = None, base: VehicleParams | None = None) -> VehicleParams:
        """A VehicleParams realising these accelerations.

        Parameters
        ----------
        ends : mapping, optional
            ``{"effectiveness": "low", "motor_time_constant": "high", "hover_throttle": "low"}``:
            which end of each range to use (``nominal`` where not given).
        base : VehicleParams, optional
            Geometry and rotor speeds (the ``generic-quad-x`` preset by default).
        """
        ends = dict(ends or {})
        base = base or preset("generic-quad-x")
        mass = self.mass.value
        hover = self.hover_throttle.at(ends.get("hover_throttle", "nominal"))
        n = len(FRAME_LAYOUTS[self.frame])
        k_t = mass * GRAVITY_MPS2 / (hover * n * base.rotor_speed_max_rad_s ** 2)
        ratio = base.torque_coeff_nm_s2 / base.thrust_coeff_n_s2
        draft = dataclasses.replace(
            base, name="identified from the log", frame=self.frame, mass_kg=mass, thrust_coeff_n_s2=k_t,
            torque_coeff_nm_s2=ratio * k_t, rotor_inertia_kg_m2=0.0, drag_coeff_n_s_m=0.0,
            motor_time_constant_s=self.motor_time_constant.at(ends.get("motor_time_constant", "nominal")))
        tau_unit = torque_per_unit_output(draft)
        end = ends.get("effectiveness", "nominal")
        inertia = tuple(float(tau_unit[i] / self.effectiveness[axis].at(end)) for i, axis in enumerate(AXES))
        damping = tuple(self.rate_damping[axis].value for axis in AXES)
        return dataclasses.replace(draft, inertia_kg_m2=inertia, rate_damping_per_s=damping)

    def vehicle_toml(self, source: str = "") -> str:
        """The nominal :meth:`vehicle` as a ``--vehicle`` TOML file, each value's provenance in a comment."""
        def text(est: Estimate) -> str:
            return f"{est.provenance}: {est.source} (range {est.low:.4g}-{est.high:.4g} {est.unit})"

        comments = {
            "frame": f"parameter: {self.frame_source}",
            "mass_kg": text(self.mass),
            "thrust_coeff_n_s2": "set so that the hover throttle carries the weight; hover throttle "
                                 + text(self.hover_throttle),
            "inertia_kg_m2": "torque per unit output / effectiveness; " + "; ".join(
                f"{axis} {text(est)}" for axis, est in self.effectiveness.items()),
            "motor_time_constant_s": text(self.motor_time_constant),
            "rate_damping_per_s": "; ".join(f"{axis} {text(est)}" for axis, est in self.rate_damping.items()),
            "drag_coeff_n_s_m": "0: drag is part of the reconstructed disturbance",
            "rotor_inertia_kg_m2": "0: not identifiable from a log",
        }
        header = "Vehicle identified from " + (source or "a log") + " by flightlog (flightlog replay --write-vehicle)."
        return vehicle_to_toml(self.vehicle(), comments, header)

    def to_dict(self) -> dict:
        return {"frame": self.frame, "frame_source": self.frame_source,
                "estimates": {name: est.to_dict() for name, est in self.estimates().items()},
                "battery": dict(self.battery), "notes": list(self.notes)}


# ----------------------------------------------------------------------------- frame


def _frame(params: Mapping[str, float], frame_class: tuple[int | None, str] | None = None
           ) -> tuple[str, str, list[str]]:
    """The frame layout: FRAME_CLASS and FRAME_TYPE (4.x), or the class the log implies
    (``frame_class``: :func:`flightlog.evaluation.motors.frame_class_of`, e.g. a 3.x banner's
    ``Frame: OCTA``) with FRAME as the orientation (3.x numbers it as FRAME_TYPE does); a quad
    when the log names no class."""
    notes: list[str] = []
    logged_class = params.get("FRAME_CLASS")
    has_class = logged_class is not None and math.isfinite(float(logged_class))
    if has_class:
        cls, cls_source = int(logged_class), f"FRAME_CLASS={int(logged_class)}"
    elif frame_class is not None and frame_class[0] is not None:
        cls, cls_source = frame_class
    else:
        cls, cls_source = 1, "a quad (the log names no frame class)"
    if logged_class is not None and not has_class:
        notes.append(f"FRAME_CLASS is {logged_class} in the log: not a frame class; {cls_source}")
    orientation_name = "FRAME_TYPE" if has_class else "FRAME"
    orientation = params.get(orientation_name)
    if orientation is None or not math.isfinite(float(orientation)):
        orientation_name, orientation = "X (no FRAME_TYPE / FRAME)", 1
    source = f"{cls_source}, {orientation_name}" + (f"={int(orientation)}" if orientation_name in ("FRAME", "FRAME_TYPE")
                                                      else "")
    frame = ardupilot_frame(cls, int(orientation))
    if frame is not None:
        if cls_source.startswith("a quad"):
            notes.append("the log names no frame class (no FRAME_CLASS, frame banner or MOT format): replayed as a quad")
        return frame, source, notes
    notes.append(f"frame {source} is not modelled: replayed as quad-x")
    return "quad-x", "prior (frame not modelled)", notes


# ----------------------------------------------------------------------------- hover


def _airborne_mask(t: np.ndarray, windows: Sequence[tuple[float, float]]) -> np.ndarray:
    mask = np.zeros(t.shape, dtype=bool)
    for lo, hi in windows:
        mask |= (t >= lo) & (t <= hi)
    return mask


def _steady_hover(rec: RecordedSignals, windows: Sequence[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """(mask on ``rec.throttle``'s time base of the steady-hover samples inside ``windows``: climb,
    vertical acceleration and tilt small; the throttle there x cos(tilt), the share that carries
    the weight)."""
    t = rec.throttle.time_s
    inside = _airborne_mask(t, windows)
    vd = rec.velocity.at(t, 2)
    dt = float(np.median(np.diff(rec.velocity.time_s))) if len(rec.velocity.time_s) > 1 else math.nan
    acc = np.gradient(uniform_filter1d(rec.velocity.values[:, 2], 5), rec.velocity.time_s)
    acc_t = np.interp(t, rec.velocity.time_s, acc)
    roll, pitch = rec.attitude.at(t, 0), rec.attitude.at(t, 1)
    cos_tilt = np.cos(roll) * np.cos(pitch)
    steady = (inside & (np.abs(vd) < HOVER_CLIMB_MPS) & (np.abs(acc_t) < HOVER_ACCEL_MPS2)
              & (cos_tilt > math.cos(math.radians(HOVER_TILT_DEG))) & np.isfinite(dt))
    values = rec.throttle.values[:, 0] * cos_tilt
    return steady & (values > 0.02) & (values < 0.98), values


#: steady hovers of at least this long are compared (:func:`hover_throttle_changes`), s
HOVER_SEGMENT_S = 3.0
#: a steady-hover throttle this many times another (between flights, or within one) is a change
#: of the vehicle's weight or thrust, not noise (the hovers of one flight agree within 10 % on the
#: shared logs)
HOVER_CHANGE_RATIO = 1.3


def hover_throttle_changes(rec: RecordedSignals, flights: Mapping[int, Sequence[tuple[float, float]]]) -> list[str]:
    """Notes where the steady-hover throttle (x cos tilt; hovers of :data:`HOVER_SEGMENT_S` or
    more) of the airborne windows ``flights`` (flight number -> windows, s since boot) differs by
    :data:`HOVER_CHANGE_RATIO` or more between flights or within one: the weight or the thrust per
    throttle changed (a payload picked up or dropped, another battery), and one identified plant
    per log cannot be right for all of them."""
    if rec.throttle is None or rec.velocity is None or rec.attitude is None or len(rec.throttle.time_s) < 2:
        return []
    t = rec.throttle.time_s
    hovers: dict[int, list[tuple[float, float, float]]] = {}
    for number, windows in flights.items():
        steady, values = _steady_hover(rec, windows)
        for a, b in true_runs(steady):
            if t[b] - t[a] >= HOVER_SEGMENT_S:
                hovers.setdefault(number, []).append((float(t[a]), float(t[b]), float(np.median(values[a:b + 1]))))
    notes = []
    medians = {n: float(np.median([h[2] for h in hs])) for n, hs in hovers.items()}
    if len(medians) > 1 and max(medians.values()) >= HOVER_CHANGE_RATIO * min(medians.values()):
        notes.append("the steady-hover throttle differs between flights (" + ", ".join(
            f"flight {n} {v:.2f}" for n, v in sorted(medians.items())) + "): the vehicle's weight or thrust per "
            "throttle changed between them (a payload, another battery); the replay identifies one plant per log, "
            "so in full mode the translational reconstruction carries the difference as a vertical disturbance")
    for n, hs in sorted(hovers.items()):
        values = [h[2] for h in hs]
        if len(values) > 1 and max(values) >= HOVER_CHANGE_RATIO * min(values):
            notes.append(f"flight {n}: the steady-hover throttle changes within the flight (" + ", ".join(
                f"{v:.2f} at {a:.0f}-{b:.0f} s" for a, b, v in hs) + "): its weight or thrust per throttle changed "
                "(a payload picked up or dropped); one identified plant cannot hold across it")
    return notes


def hover_throttle(rec: RecordedSignals, windows: Sequence[tuple[float, float]],
                   params: Mapping[str, float]) -> tuple[Estimate, Estimate]:
    """(physical hover throttle, the hover throttle the autopilot used) for the airborne ``windows``."""
    controller = _controller_hover(rec, windows, params)
    if rec.throttle is not None and rec.velocity is not None and rec.attitude is not None:
        steady, weight_share = _steady_hover(rec, windows)
        values = weight_share[steady]
        if values.size >= MIN_HOVER_SAMPLES:
            lo, mid, hi = np.percentile(values, [10, 50, 90])
            return Estimate(float(mid), float(lo), float(hi), "1", "identified",
                            f"median of {rec.throttle.source} x cos(tilt) over {values.size} steady-hover samples",
                            "range: 10th-90th percentile"), controller
    note = "no steady hover found in the data"
    if controller.provenance in ("log", "parameter"):
        value = controller.value
        return Estimate(value, 0.75 * value, 1.25 * value, "1", controller.provenance, controller.source,
                        note + "; +-25 %"), controller
    return Estimate(0.35, 0.2, 0.6, "1", "prior", "typical multirotor", note), controller


def _controller_hover(rec: RecordedSignals, windows, params) -> Estimate:
    if rec.hover_learned is not None:
        inside = _airborne_mask(rec.hover_learned.time_s, windows)
        values = rec.hover_learned.values[inside if inside.any() else slice(None), 0]
        values = values[(values > 0.02) & (values < 0.98)]
        if values.size:
            return Estimate(float(np.median(values)), float(values.min()), float(values.max()), "1", "log",
                            f"{rec.hover_learned.source} (learned by the autopilot)")
    for name, scale in (("MOT_THST_HOVER", 1.0), ("THR_MID", 0.001)):
        value = params.get(name)
        if value is not None and 0.05 <= float(value) * scale <= 0.95:
            v = float(value) * scale
            return Estimate(v, v, v, "1", "parameter", name)
    return Estimate(0.35, 0.35, 0.35, "1", "prior", "ArduPilot default MOT_THST_HOVER")


# ----------------------------------------------------------------------------- effectiveness


@dataclass(frozen=True)
class EffectivenessFit:
    """Result of :func:`fit_effectiveness` for one axis."""

    value: float
    standard_error: float
    r2: float
    lag_s: float
    n: int
    rate_hz: float


def _lagged(u: np.ndarray, t: np.ndarray, tau_s: float, sub: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """First-order lag of the linearly interpolated ``u`` and its integral over each sample
    interval (both on ``t``), computed on a grid ``sub`` times finer."""
    fine_t = np.linspace(t[0], t[-1], (len(t) - 1) * sub + 1)
    fine_u = np.interp(fine_t, t, u)
    if tau_s > 0.0:
        fine_u = first_order_lag(fine_u, fine_t[1] - fine_t[0], tau_s)
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (fine_u[1:] + fine_u[:-1]) * np.diff(fine_t))])
    return fine_u[::sub], np.diff(integral[::sub])


def first_order_lag(values: np.ndarray, dt_s: float, tau_s: float) -> np.ndarray:
    """``y += dt / (tau + dt) * (x - y)`` along ``values`` (starting at the first value)."""
    if tau_s <= 0.0 or values.size == 0:
        return np.asarray(values, dtype=np.float64).copy()
    a = dt_s / (tau_s + dt_s)
    return lfilter([a], [1.0, a - 1.0], values, zi=[values[0] * (1.0 - a)])[0]


def fit_effectiveness(time_s: np.ndarray, rate: np.ndarray, output: np.ndarray,
                      spans: Sequence[tuple[float, float]]) -> EffectivenessFit | None:
    """Fit ``rate' = B * lag(output) + (slow disturbance)`` on the gap-free ``spans``.

    Returns None when fewer than 50 samples are usable.
    """
    best = None
    rate_hz = 1.0 / float(np.median(np.diff(time_s))) if len(time_s) > 1 else float("nan")
    window = max(3, int(round(HIGHPASS_WINDOW_S * rate_hz)))
    for lag in LAGS_S:
        ys, us = [], []
        for lo, hi in spans:
            keep = (time_s >= lo) & (time_s <= hi)
            if keep.sum() < 2 * window:
                continue
            t, w, u = time_s[keep], rate[keep], output[keep]
            _, integral = _lagged(u, t, lag)
            y = np.diff(w)
            y = y - uniform_filter1d(y, window, mode="nearest")
            x = integral - uniform_filter1d(integral, window, mode="nearest")
            ys.append(y)
            us.append(x)
        if not ys:
            return None
        y, x = np.concatenate(ys), np.concatenate(us)
        if y.size < 50 or not np.any(x):
            return None
        b = float(np.dot(x, y) / np.dot(x, x))
        resid = y - b * x
        ss = float(np.dot(y, y))
        r2 = 1.0 - float(np.dot(resid, resid)) / ss if ss > 0 else 0.0
        se = math.sqrt(float(np.dot(resid, resid)) / max(y.size - 1, 1) / float(np.dot(x, x)))
        if best is None or r2 > best.r2:
            best = EffectivenessFit(b, se, r2, lag, int(y.size), rate_hz)
    return best


def _lowpass(w: np.ndarray, hz: float) -> np.ndarray:
    return np.ones_like(w, dtype=complex) if hz <= 0 else 1.0 / (1.0 + 1j * w / (2.0 * math.pi * hz))


def loop_margins(b: float, gains: AsFlownGains, axis: int, motor_tau_s: float,
                 delay_s: float = LOOP_DELAY_S) -> tuple[float, float, float, float]:
    """(phase margin deg, gain margin dB) of the rate loop and of the angle loop around it, for a
    plant ``B / s`` with a first-order motor lag and a delay, under ``gains`` (linearised: the
    angle controller's linear section, rate PID with its error and derivative filters)."""
    w = np.logspace(-1.0, 3.5, 3000)
    s = 1j * w
    e = _lowpass(w, gains.rat_flte_hz[axis])
    d = _lowpass(w, gains.rat_fltd_hz[axis])
    controller = (gains.rat_p[axis] + gains.rat_i[axis] / s) * e + gains.rat_d[axis] * s * e * d
    plant = b / s / (1.0 + s * motor_tau_s) * np.exp(-s * delay_s)
    rate_loop = controller * plant
    angle_loop = gains.ang_p[axis] * rate_loop / (1.0 + rate_loop) / s

    def margins(loop: np.ndarray) -> tuple[float, float]:
        mag, phase = np.abs(loop), np.unwrap(np.angle(loop))
        cross = np.nonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))[0]
        pm = min(float(np.degrees(phase[i])) + 180.0 for i in cross) if cross.size else 180.0
        flip = np.nonzero((phase[:-1] > -math.pi) & (phase[1:] <= -math.pi))[0]
        gm = min(-20.0 * math.log10(max(mag[i], 1e-12)) for i in flip) if flip.size else 99.0
        return pm, gm

    return (*margins(rate_loop), *margins(angle_loop))


def stable_effectiveness(axis: str, gains: AsFlownGains, motor_tau_s: float = MOTOR_TAU_PRIOR_S[1]
                         ) -> tuple[float, float, float] | None:
    """(low, nominal, high) effectiveness for which the flown gains give a stable attitude loop
    with margins (phase >= :data:`MIN_PHASE_MARGIN_DEG`, gain >= :data:`MIN_GAIN_MARGIN_DB`, both
    loops); nominal where the smaller phase margin is largest. None when no value qualifies."""
    i = AXES.index(axis)
    grid = np.logspace(0.0, 4.0, 81)
    ok, score = [], []
    for b in grid:
        pm_r, gm_r, pm_a, gm_a = loop_margins(float(b), gains, i, motor_tau_s)
        good = min(pm_r, pm_a) >= MIN_PHASE_MARGIN_DEG and min(gm_r, gm_a) >= MIN_GAIN_MARGIN_DB
        ok.append(good)
        score.append(min(pm_r, pm_a))
    ok = np.array(ok)
    if not ok.any():
        return None
    feasible = grid[ok]
    best = float(grid[ok][int(np.argmax(np.array(score)[ok]))])
    return float(feasible.min()), best, float(feasible.max())


def _prior_effectiveness(axis: str, gains: AsFlownGains) -> Estimate:
    stable = stable_effectiveness(axis, gains)
    why = ("the data cannot identify it in closed loop (output error may still find a clear minimum); a SYSTEMID "
           "chirp (SIDS/SIDD) logged with RATE at >= 50 Hz would")
    i = AXES.index(axis)
    if stable is not None:
        lo, mid, hi = stable
        return Estimate(mid, lo, hi, "rad/s^2", "prior",
                        f"the flown gains (rate P {gains.rat_p[i]:.4g}, I {gains.rat_i[i]:.4g}, D {gains.rat_d[i]:.4g}, "
                        f"angle P {gains.ang_p[i]:.3g}) keep the attitude loop stable with >= "
                        f"{MIN_PHASE_MARGIN_DEG:g} deg phase and {MIN_GAIN_MARGIN_DB:g} dB gain margin for this range "
                        "(motor lag 0.04 s); nominal: the largest margin", why)
    kp, kd = gains.rat_p[i], gains.rat_d[i]
    lo_w, mid_w, hi_w = CROSSOVER_PRIOR_RAD_S[axis]

    def at(w: float) -> float:
        return w / max(abs(complex(kp, w * kd)), 1e-6)

    values = sorted((at(lo_w), at(mid_w), at(hi_w)))
    return Estimate(values[1], values[0], values[2], "rad/s^2", "prior",
                    f"no effectiveness makes the flown gains stable in the linear model; a rate-loop crossover of "
                    f"{lo_w:g}-{hi_w:g} rad/s (nominal {mid_w:g}) with P {kp:.4g}, D {kd:.4g}: B = w_c / |P + j w_c D|",
                    why)


def effectiveness(rec: RecordedSignals, windows: Sequence[tuple[float, float]], gains: AsFlownGains
                  ) -> tuple[dict[str, Estimate], Estimate, list[str]]:
    """Per-axis effectiveness estimates, the motor time constant, and notes."""
    notes: list[str] = []
    out: dict[str, Estimate] = {}
    usable = rec.rates is not None and rec.rate_outputs is not None
    spans: list[tuple[float, float]] = []
    rate_hz = float("nan")
    if usable:
        rate_hz = rec.rates.rate_hz
        for lo, hi in windows:
            spans += gap_free_spans(rec.rates.time_s, lo, hi, min_length_s=5.0)
    for i, axis in enumerate(AXES):
        prior = _prior_effectiveness(axis, gains)
        fit = None
        if usable and spans and rate_hz >= MIN_IDENTIFY_RATE_HZ:
            t = rec.rates.time_s
            out_t = rec.rate_outputs.at(t, i)
            fit = fit_effectiveness(t, rec.rates.values[:, i], out_t, spans)
        if fit is not None and fit.value > 0 and fit.r2 >= MIN_R2 and fit.standard_error <= MAX_REL_SE * fit.value:
            # reported, not claimed: the feedback biases it (known truth at 50 Hz: yaw 20.2 +- 1.5 for a
            # true 16.4), so the prior stands until output error finds a clear minimum
            why = (f"least squares of high-passed RATE rate change on the lagged {rec.rate_outputs.source} gave "
                   f"{fit.value:.3g} rad/s^2 ({fit.n} samples at {fit.rate_hz:.0f} Hz, R^2 {fit.r2:.2f}, lag "
                   f"{fit.lag_s:g} s), not used: closed-loop least squares is biased by the feedback")
        else:
            if fit is not None:
                why = f"fit R^2 {fit.r2:.2f}, standard error {fit.standard_error / max(abs(fit.value), 1e-9):.0%}"
            elif not usable:
                why = "no RATE rates and outputs"
            elif rate_hz < MIN_IDENTIFY_RATE_HZ:
                why = f"RATE logged at {rate_hz:.0f} Hz"
            else:
                why = "too few airborne samples"
        out[axis] = dataclasses.replace(prior, note=f"{why}: {prior.note}")
    lo, mid, hi = MOTOR_TAU_PRIOR_S
    motor = Estimate(mid, lo, hi, "s", "prior", "typical multirotor motor and propeller (the loop and ESC "
                     "delay included)", "the lag of the least-squares fit is biased with its effectiveness and "
                     "is not used; the plant has no separate transport delay")
    return out, motor, notes


# ----------------------------------------------------------------------------- battery, thrust curve


def _thrust_curve(params: Mapping[str, float]) -> dict[str, Estimate]:
    out = {}
    for name, unit in (("MOT_THST_EXPO", "1"), ("MOT_SPIN_MIN", "1"), ("MOT_SPIN_MAX", "1")):
        value = params.get(name)
        if value is not None and math.isfinite(float(value)):
            v = float(value)
            out[name.lower()] = Estimate(v, v, v, unit, "parameter", name)
    return out


def _battery(rec: RecordedSignals, windows, params: Mapping[str, float]) -> dict:
    v_max, v_min = params.get("MOT_BAT_VOLT_MAX", params.get("MOT_THST_BAT_MAX")), params.get(
        "MOT_BAT_VOLT_MIN", params.get("MOT_THST_BAT_MIN"))
    enabled = bool(v_max and v_min and float(v_max) > float(v_min) > 0)
    out: dict = {"compensation": enabled, "volt_max": v_max, "volt_min": v_min}
    if rec.voltage is not None:
        inside = _airborne_mask(rec.voltage.time_s, windows)
        volts = rec.voltage.values[inside if inside.any() else slice(None), 0]
        volts = volts[volts > 1.0]
        if volts.size:
            out.update({"source": rec.voltage.source, "volt_start": float(volts[0]), "volt_end": float(volts[-1]),
                        "volt_min_flown": float(volts.min())})
            if not enabled and volts[0] > 0:
                out["thrust_drift"] = float(volts[-1] / volts[0] - 1.0)
                out["note"] = ("voltage compensation off: thrust per throttle falls roughly with the voltage "
                               f"({out['thrust_drift']:+.0%} over the flight); the reconstructed vertical "
                               "disturbance carries it")
    return out


# ----------------------------------------------------------------------------- all


def identify(rec: RecordedSignals, params: Mapping[str, float], gains: AsFlownGains,
             windows: Sequence[tuple[float, float]], frame_class: tuple[int | None, str] | None = None
             ) -> IdentifiedVehicle:
    """Identify the plant from a log's recorded signals over its airborne ``windows`` (s since boot);
    ``frame_class``: the log's FRAME_CLASS and its source where the parameters lack it (:func:`_frame`)."""
    frame, frame_source, notes = _frame(params, frame_class)
    hover, controller = hover_throttle(rec, windows, params)
    eff, motor, eff_notes = effectiveness(rec, windows, gains)
    lo, mid, hi = MASS_PRIOR_KG
    mass = Estimate(mid, lo, hi, "kg", "prior", "not in a log",
                    "accelerations need only thrust per mass and torque per inertia; mass sizes the simulated rotors")
    return IdentifiedVehicle(frame, frame_source, hover, controller, eff, motor, mass, _thrust_curve(params),
                             _battery(rec, windows, params), tuple(notes + eff_notes))
