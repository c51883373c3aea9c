"""ArduPilot-structured cascade PID (AC_AttitudeControl / AC_PosControl, simplified).

* Attitude: angle P (ATC_ANG_*_P) -> body-rate target -> rate PID (ATC_RAT_*_P/I/D/IMAX/FF,
  target/error/derivative filters FLTT/FLTE/FLTD) -> normalised outputs -1..1, turned into
  torques the way ArduPilot's motor factors would (``torque_per_unit_output``).
* Horizontal position: PSC_POSXY_P -> velocity target (plus the reference velocity) ->
  velocity PID PSC_VELXY_P/I/D/IMAX (plus the reference acceleration) -> acceleration ->
  lean angles ``pitch = atan(-a_fwd / g)``, ``roll = atan(a_right cos(pitch) / g)``, limited
  to ANGLE_MAX.
* Altitude: PSC_POSZ_P -> climb-rate target (limited by WPNAV_SPEED_UP/DN) -> PSC_VELZ_P
  -> vertical acceleration target -> PSC_ACCZ_P/I/D on the acceleration error in cm/s^2,
  times 0.001, plus MOT_THST_HOVER -> throttle, with ArduPilot's angle boost.

Gains come from a log's PARM (:meth:`CascadeGains.from_params`), ArduPilot 4.5 defaults
where a parameter is absent. Simplifications: no input shaping / square-root controller,
no jerk limits, a linear throttle-to-thrust curve (MOT_THST_EXPO = 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import ClassVar, Mapping

import numpy as np

from flightlog.jit import njit

from flightlog.replay.controllers.base import (
    KERNEL_CASCADE_PID, M_ACC, MODE_ALTITUDE, MODE_IDLE, MODE_POSITION, O_AD_T, O_AE_T, O_AN_T,
    O_VD_T, O_VE_T, O_VN_T, R_AD, R_AN, R_PD, R_PN, R_PITCH, R_ROLL, R_THROTTLE, R_VD, R_VN, R_YAW,
    CompiledController, attitude_output, begin_step, cancelling_output, rate_integrators, rate_output,
    torque_per_unit_output,
)
from flightlog.replay.kernels import (
    PID_DERIV, PID_ERROR, PID_INTEG, PID_SLOTS, clamp, pid_step, rate_axis, wrap_pi,
)
from flightlog.replay.plant import S_PD, S_PN, S_ROLL, S_ROLL_RATE, S_VD, S_VN
from flightlog.replay.vehicle import GRAVITY_MPS2, VehicleParams

#: ArduPilot parameter -> (CascadeGains field, scale from parameter units to the field's units)
PARAM_MAP: dict[str, tuple[str, float]] = {
    "ATC_ANG_RLL_P": ("ang_rll_p", 1.0), "ATC_ANG_PIT_P": ("ang_pit_p", 1.0), "ATC_ANG_YAW_P": ("ang_yaw_p", 1.0),
    "ATC_RAT_RLL_P": ("rat_rll_p", 1.0), "ATC_RAT_RLL_I": ("rat_rll_i", 1.0), "ATC_RAT_RLL_D": ("rat_rll_d", 1.0),
    "ATC_RAT_RLL_IMAX": ("rat_rll_imax", 1.0), "ATC_RAT_RLL_FF": ("rat_rll_ff", 1.0),
    "ATC_RAT_RLL_FLTT": ("rat_rll_fltt_hz", 1.0), "ATC_RAT_RLL_FLTE": ("rat_rll_flte_hz", 1.0),
    "ATC_RAT_RLL_FLTD": ("rat_rll_fltd_hz", 1.0),
    "ATC_RAT_PIT_P": ("rat_pit_p", 1.0), "ATC_RAT_PIT_I": ("rat_pit_i", 1.0), "ATC_RAT_PIT_D": ("rat_pit_d", 1.0),
    "ATC_RAT_PIT_IMAX": ("rat_pit_imax", 1.0), "ATC_RAT_PIT_FF": ("rat_pit_ff", 1.0),
    "ATC_RAT_PIT_FLTT": ("rat_pit_fltt_hz", 1.0), "ATC_RAT_PIT_FLTE": ("rat_pit_flte_hz", 1.0),
    "ATC_RAT_PIT_FLTD": ("rat_pit_fltd_hz", 1.0),
    "ATC_RAT_YAW_P": ("rat_yaw_p", 1.0), "ATC_RAT_YAW_I": ("rat_yaw_i", 1.0), "ATC_RAT_YAW_D": ("rat_yaw_d", 1.0),
    "ATC_RAT_YAW_IMAX": ("rat_yaw_imax", 1.0), "ATC_RAT_YAW_FF": ("rat_yaw_ff", 1.0),
    "ATC_RAT_YAW_FLTT": ("rat_yaw_fltt_hz", 1.0), "ATC_RAT_YAW_FLTE": ("rat_yaw_flte_hz", 1.0),
    "ATC_RAT_YAW_FLTD": ("rat_yaw_fltd_hz", 1.0),
    "ATC_RATE_R_MAX": ("rate_r_max_deg_s", 1.0), "ATC_RATE_P_MAX": ("rate_p_max_deg_s", 1.0),
    "ATC_RATE_Y_MAX": ("rate_y_max_deg_s", 1.0),
    "PSC_POSXY_P": ("posxy_p", 1.0), "PSC_VELXY_P": ("velxy_p", 1.0), "PSC_VELXY_I": ("velxy_i", 1.0),
    "PSC_VELXY_D": ("velxy_d", 1.0), "PSC_VELXY_IMAX": ("velxy_imax_mps2", 0.01),
    "PSC_VELXY_FLTE": ("velxy_flte_hz", 1.0), "PSC_VELXY_FLTD": ("velxy_fltd_hz", 1.0),
    "PSC_POSZ_P": ("posz_p", 1.0), "PSC_VELZ_P": ("velz_p", 1.0), "PSC_VELZ_I": ("velz_i", 1.0),
    "PSC_VELZ_D": ("velz_d", 1.0), "PSC_VELZ_IMAX": ("velz_imax_mps2", 0.01),
    "PSC_ACCZ_P": ("accz_p", 1.0), "PSC_ACCZ_I": ("accz_i", 1.0), "PSC_ACCZ_D": ("accz_d", 1.0),
    "PSC_ACCZ_IMAX": ("accz_imax", 0.001), "PSC_ACCZ_FLTE": ("accz_flte_hz", 1.0),
    "PSC_ACCZ_FLTD": ("accz_fltd_hz", 1.0),
    "MOT_THST_HOVER": ("thr_hover", 1.0), "ANGLE_MAX": ("angle_max_deg", 0.01),
    "WPNAV_SPEED": ("speed_xy_mps", 0.01), "WPNAV_SPEED_UP": ("speed_up_mps", 0.01),
    "WPNAV_SPEED_DN": ("speed_dn_mps", 0.01),
}
#: older names (Copter 3.x) for the same gains
LEGACY_PARAM_MAP: dict[str, str] = {  # used only when the modern name is absent
    "STB_RLL_P": "ATC_ANG_RLL_P", "STB_PIT_P": "ATC_ANG_PIT_P", "STB_YAW_P": "ATC_ANG_YAW_P",
    "RATE_RLL_P": "ATC_RAT_RLL_P", "RATE_RLL_I": "ATC_RAT_RLL_I", "RATE_RLL_D": "ATC_RAT_RLL_D",
    "RATE_PIT_P": "ATC_RAT_PIT_P", "RATE_PIT_I": "ATC_RAT_PIT_I", "RATE_PIT_D": "ATC_RAT_PIT_D",
    "RATE_YAW_P": "ATC_RAT_YAW_P", "RATE_YAW_I": "ATC_RAT_YAW_I", "RATE_YAW_D": "ATC_RAT_YAW_D",
    "POS_XY_P": "PSC_POSXY_P", "VEL_XY_P": "PSC_VELXY_P", "VEL_XY_I": "PSC_VELXY_I",
    "POS_Z_P": "PSC_POSZ_P", "VEL_Z_P": "PSC_VELZ_P", "ACCEL_Z_P": "PSC_ACCZ_P", "ACCEL_Z_I": "PSC_ACCZ_I",
    "ACCEL_Z_D": "PSC_ACCZ_D", "ACCEL_Z_IMAX": "PSC_ACCZ_IMAX",
    # Copter 3.2-3.3 names
    "THR_ALT_P": "PSC_POSZ_P", "THR_RATE_P": "PSC_VELZ_P", "THR_ACCEL_P": "PSC_ACCZ_P",
    "THR_ACCEL_I": "PSC_ACCZ_I", "THR_ACCEL_D": "PSC_ACCZ_D", "THR_ACCEL_IMAX": "PSC_ACCZ_IMAX",
    "HLD_LAT_P": "PSC_POSXY_P", "LOITER_LAT_P": "PSC_VELXY_P", "LOITER_LAT_I": "PSC_VELXY_I",
    "LOITER_LAT_D": "PSC_VELXY_D",
}

# gains layout (G_*; per-axis gains take 3 slots: roll, pitch, yaw)
G_ANG_P, G_RAT_P, G_RAT_I, G_RAT_D, G_RAT_IMAX, G_RAT_FF = 0, 3, 6, 9, 12, 15
G_RAT_FLTT, G_RAT_FLTE, G_RAT_FLTD, G_RATE_MAX = 18, 21, 24, 27
(G_POSXY_P, G_VELXY_P, G_VELXY_I, G_VELXY_D, G_VELXY_IMAX, G_VELXY_FLTE, G_VELXY_FLTD,
 G_POSZ_P, G_VELZ_P, G_VELZ_I, G_VELZ_D, G_VELZ_IMAX, G_ACCZ_P, G_ACCZ_I, G_ACCZ_D, G_ACCZ_IMAX,
 G_ACCZ_FLTE, G_ACCZ_FLTD, G_THR_HOVER, G_ANGLE_MAX, G_SPEED_XY, G_SPEED_UP, G_SPEED_DN,
 G_TFULL, G_GRAVITY) = range(30, 55)
G_TAU_UNIT = 55
G_SIZE = 58

# memory layout (_MEM_*): PID blocks of PID_SLOTS each (flightlog.replay.kernels)
_MEM_RATE = 0  # 3 rate PID blocks (roll, pitch, yaw)
_MEM_RATE_TARGET = _MEM_RATE + 3 * PID_SLOTS  # filtered rate targets (3)
_MEM_VELXY = _MEM_RATE_TARGET + 3  # 2 velocity PID blocks (N, E)
_MEM_ACCZ = _MEM_VELXY + 2 * PID_SLOTS  # the vertical acceleration PID block
_MEM_VELZ_I = _MEM_ACCZ + PID_SLOTS  # climb-rate integrator
_MEM_INIT = _MEM_VELZ_I + 1


@dataclass(frozen=True)
class CascadeGains:
    """ArduPilot cascade gains in ArduPilot's own units (defaults: Copter 4.5).

    Angle P gains are 1/s; rate PID gains act on rad/s errors and give normalised outputs;
    IMAX for the rate loops is in output units; filters in Hz (0 = off). Position gains in
    1/s, velocity gains 1/s (I: 1/s^2, D: dimensionless); ``*_imax_mps2`` in m/s^2; the
    acceleration PID acts on cm/s^2 and its output times 0.001 is throttle (``accz_imax`` in
    throttle units, 0..1); ``thr_hover`` is MOT_THST_HOVER; ``angle_max_deg`` is ANGLE_MAX / 100;
    speeds in m/s; rate limits in deg/s (0 = none).
    """

    ang_rll_p: float = 4.5
    ang_pit_p: float = 4.5
    ang_yaw_p: float = 4.5
    rat_rll_p: float = 0.135
    rat_rll_i: float = 0.135
    rat_rll_d: float = 0.0036
    rat_rll_imax: float = 0.5
    rat_rll_ff: float = 0.0
    rat_rll_fltt_hz: float = 20.0
    rat_rll_flte_hz: float = 0.0
    rat_rll_fltd_hz: float = 20.0
    rat_pit_p: float = 0.135
    rat_pit_i: float = 0.135
    rat_pit_d: float = 0.0036
    rat_pit_imax: float = 0.5
    rat_pit_ff: float = 0.0
    rat_pit_fltt_hz: float = 20.0
    rat_pit_flte_hz: float = 0.0
    rat_pit_fltd_hz: float = 20.0
    rat_yaw_p: float = 0.18
    rat_yaw_i: float = 0.018
    rat_yaw_d: float = 0.0
    rat_yaw_imax: float = 0.5
    rat_yaw_ff: float = 0.0
    rat_yaw_fltt_hz: float = 20.0
    rat_yaw_flte_hz: float = 2.5
    rat_yaw_fltd_hz: float = 0.0
    rate_r_max_deg_s: float = 0.0
    rate_p_max_deg_s: float = 0.0
    rate_y_max_deg_s: float = 0.0
    posxy_p: float = 1.0
    velxy_p: float = 2.0
    velxy_i: float = 1.0
    velxy_d: float = 0.5
    velxy_imax_mps2: float = 10.0
    velxy_flte_hz: float = 5.0
    velxy_fltd_hz: float = 5.0
    posz_p: float = 1.0
    velz_p: float = 5.0
    velz_i: float = 0.0
    velz_d: float = 0.0
    velz_imax_mps2: float = 10.0
    accz_p: float = 0.5
    accz_i: float = 1.0
    accz_d: float = 0.0
    accz_imax: float = 0.8
    accz_flte_hz: float = 20.0
    accz_fltd_hz: float = 0.0
    thr_hover: float = 0.35
    angle_max_deg: float = 30.0
    speed_xy_mps: float = 10.0
    speed_up_mps: float = 2.5
    speed_dn_mps: float = 1.5

    @classmethod
    def from_params(cls, params: Mapping[str, float]) -> tuple["CascadeGains", list[str]]:
        """Gains from ArduPilot parameters; returns (gains, names of the parameters used)."""
        values: dict[str, float] = {}
        used: list[str] = []
        for legacy, modern in LEGACY_PARAM_MAP.items():
            if legacy in params and modern not in params:
                field_name, scale = PARAM_MAP[modern]
                values[field_name] = float(params[legacy]) * scale
                used.append(legacy)
        for name, (field_name, scale) in PARAM_MAP.items():
            if name in params:
                value = float(params[name])
                if math.isfinite(value):
                    values[field_name] = value * scale
                    used.append(name)
        return cls(**values), used

    def to_params(self) -> dict[str, float]:
        """The ArduPilot parameters that give these gains (inverse of :meth:`from_params`)."""
        out = {}
        for name, (field_name, scale) in PARAM_MAP.items():
            out[name] = getattr(self, field_name) / scale
        return out


def default_params() -> dict[str, float]:
    """ArduPilot 4.5 defaults of every parameter the cascade reads."""
    return CascadeGains().to_params()


@njit(cache=True)
def _velocity_axis(g, mem, axis, err, acc_ff, dt, first):
    """Velocity PID for one horizontal axis: acceleration target in m/s^2."""
    return pid_step(mem, _MEM_VELXY + axis * PID_SLOTS, err, g[G_VELXY_P], g[G_VELXY_I], g[G_VELXY_D],
                    g[G_VELXY_IMAX], g[G_VELXY_FLTE], g[G_VELXY_FLTD], 1.0, dt, first) + acc_ff


@njit(cache=True)
def cascade_step(g, mem, meas, ref, dt, out):
    """One step of the cascade PID (layouts in ``flightlog.replay.controllers.base``)."""
    mode = begin_step(mem, meas, ref, out)
    if mode == MODE_IDLE:
        return
    phi = meas[S_ROLL]
    theta = meas[S_ROLL + 1]
    psi = meas[S_ROLL + 2]
    grav = g[G_GRAVITY]
    first = mem[_MEM_INIT] == 0.0
    mem[_MEM_INIT] = 1.0
    # ------------------------------------------------------------- altitude
    if mode == MODE_POSITION or mode == MODE_ALTITUDE:
        up_err = meas[S_PD] - ref[R_PD]
        climb_t = clamp(g[G_POSZ_P] * up_err - ref[R_VD], -g[G_SPEED_DN], g[G_SPEED_UP])
        vz_err = climb_t + meas[S_VD]
        mem[_MEM_VELZ_I] = clamp(mem[_MEM_VELZ_I] + g[G_VELZ_I] * vz_err * dt, -g[G_VELZ_IMAX], g[G_VELZ_IMAX])
        acc_t = g[G_VELZ_P] * vz_err + mem[_MEM_VELZ_I] - ref[R_AD]
        acc_err_cms = (acc_t + meas[M_ACC + 2]) * 100.0
        # the acceleration PID acts on cm/s^2; its integrator is kept in throttle units (x 0.001)
        pid_step(mem, _MEM_ACCZ, acc_err_cms, g[G_ACCZ_P], g[G_ACCZ_I], g[G_ACCZ_D], g[G_ACCZ_IMAX],
                 g[G_ACCZ_FLTE], g[G_ACCZ_FLTD], 0.001, dt, first)
        thr = (g[G_THR_HOVER] + 0.001 * (g[G_ACCZ_P] * mem[_MEM_ACCZ + PID_ERROR]
                                         + g[G_ACCZ_D] * mem[_MEM_ACCZ + PID_DERIV])
               + mem[_MEM_ACCZ + PID_INTEG])
        tilt = math.cos(phi) * math.cos(theta)
        if tilt < 0.5:
            tilt = 0.5
        throttle = clamp(thr / tilt, 0.0, 1.0)
        out[O_VD_T] = -climb_t
        out[O_AD_T] = -acc_t
    else:
        throttle = clamp(ref[R_THROTTLE], 0.0, 1.0)
    # ------------------------------------------------------------- horizontal
    angle_max = g[G_ANGLE_MAX]
    if mode == MODE_POSITION:
        vt_n = g[G_POSXY_P] * (ref[R_PN] - meas[S_PN]) + ref[R_VN]
        vt_e = g[G_POSXY_P] * (ref[R_PN + 1] - meas[S_PN + 1]) + ref[R_VN + 1]
        speed = math.sqrt(vt_n * vt_n + vt_e * vt_e)
        if speed > g[G_SPEED_XY]:
            k = g[G_SPEED_XY] / speed
            vt_n *= k
            vt_e *= k
        acc_lim = grav * math.tan(angle_max)
        a_n = _velocity_axis(g, mem, 0, vt_n - meas[S_VN], ref[R_AN], dt, first)
        a_e = _velocity_axis(g, mem, 1, vt_e - meas[S_VN + 1], ref[R_AN + 1], dt, first)
        mag = math.sqrt(a_n * a_n + a_e * a_e)
        if mag > acc_lim:
            a_n *= acc_lim / mag
            a_e *= acc_lim / mag
        cpsi = math.cos(psi)
        spsi = math.sin(psi)
        a_fwd = a_n * cpsi + a_e * spsi
        a_right = -a_n * spsi + a_e * cpsi
        pitch_c = math.atan(-a_fwd / grav)
        roll_c = math.atan(a_right * math.cos(pitch_c) / grav)
        out[O_VN_T] = vt_n
        out[O_VE_T] = vt_e
        out[O_AN_T] = a_n
        out[O_AE_T] = a_e
    else:
        roll_c = ref[R_ROLL]
        pitch_c = ref[R_PITCH]
        out[O_VN_T] = ref[R_VN]
        out[O_VE_T] = ref[R_VN + 1]
    roll_c = clamp(roll_c, -angle_max, angle_max)
    pitch_c = clamp(pitch_c, -angle_max, angle_max)
    yaw_c = ref[R_YAW]
    # ------------------------------------------------------------- angle -> rate
    e_roll = roll_c - phi
    e_pitch = pitch_c - theta
    e_yaw = wrap_pi(yaw_c - psi)
    d_roll = g[G_ANG_P] * e_roll
    d_pitch = g[G_ANG_P + 1] * e_pitch
    d_yaw = g[G_ANG_P + 2] * e_yaw
    sphi = math.sin(phi)
    cphi = math.cos(phi)
    sth = math.sin(theta)
    cth = math.cos(theta)
    dphi = meas[S_ROLL_RATE]
    dth = meas[S_ROLL_RATE + 1]
    dpsi = meas[S_ROLL_RATE + 2]
    for axis in range(3):
        if axis == 0:
            target = d_roll - sth * d_yaw
            gyro = dphi - sth * dpsi
        elif axis == 1:
            target = cphi * d_pitch + cth * sphi * d_yaw
            gyro = cphi * dth + cth * sphi * dpsi
        else:
            target = -sphi * d_pitch + cth * cphi * d_yaw
            gyro = -sphi * dth + cth * cphi * dpsi
        lim = g[G_RATE_MAX + axis]
        if lim > 0.0:
            target = clamp(target, -lim, lim)
        u, tf = rate_axis(mem, _MEM_RATE_TARGET + axis, _MEM_RATE + axis * PID_SLOTS, target, gyro,
                          g[G_RAT_P + axis], g[G_RAT_I + axis], g[G_RAT_D + axis], g[G_RAT_FF + axis],
                          g[G_RAT_IMAX + axis], g[G_RAT_FLTT + axis], g[G_RAT_FLTE + axis], g[G_RAT_FLTD + axis],
                          dt, first, False)
        rate_output(out, axis, u, g[G_TAU_UNIT + axis], tf)
    attitude_output(out, roll_c, pitch_c, yaw_c, throttle, g[G_TFULL])


class CascadePID(CompiledController):
    """ArduPilot-structured cascade PID controller.

    Parameters
    ----------
    vehicle : VehicleParams
        Sets the thrust and torque a normalised output produces.
    gains : CascadeGains, optional
        ArduPilot 4.5 defaults when omitted; :meth:`from_log_params` reads them from PARM.
    """

    name: ClassVar[str] = "cascade_pid"
    kernel_id: ClassVar[int] = KERNEL_CASCADE_PID
    _kernel = staticmethod(cascade_step)

    def __init__(self, vehicle: VehicleParams, gains: CascadeGains | None = None):
        self.vehicle = vehicle
        # ArduPilot learns MOT_THST_HOVER in flight; without a log value use the vehicle's own
        self.gains = gains or CascadeGains(thr_hover=vehicle.hover_throttle)
        super().__init__()

    @classmethod
    def from_log_params(cls, vehicle: VehicleParams, params: Mapping[str, float]) -> "CascadePID":
        gains, _ = CascadeGains.from_params(params)
        return cls(vehicle, gains)

    def _pack(self) -> np.ndarray:
        k, v = self.gains, self.vehicle
        g = np.zeros(G_SIZE)
        g[G_ANG_P:G_ANG_P + 3] = (k.ang_rll_p, k.ang_pit_p, k.ang_yaw_p)
        g[G_RAT_P:G_RAT_P + 3] = (k.rat_rll_p, k.rat_pit_p, k.rat_yaw_p)
        g[G_RAT_I:G_RAT_I + 3] = (k.rat_rll_i, k.rat_pit_i, k.rat_yaw_i)
        g[G_RAT_D:G_RAT_D + 3] = (k.rat_rll_d, k.rat_pit_d, k.rat_yaw_d)
        g[G_RAT_IMAX:G_RAT_IMAX + 3] = (k.rat_rll_imax, k.rat_pit_imax, k.rat_yaw_imax)
        g[G_RAT_FF:G_RAT_FF + 3] = (k.rat_rll_ff, k.rat_pit_ff, k.rat_yaw_ff)
        g[G_RAT_FLTT:G_RAT_FLTT + 3] = (k.rat_rll_fltt_hz, k.rat_pit_fltt_hz, k.rat_yaw_fltt_hz)
        g[G_RAT_FLTE:G_RAT_FLTE + 3] = (k.rat_rll_flte_hz, k.rat_pit_flte_hz, k.rat_yaw_flte_hz)
        g[G_RAT_FLTD:G_RAT_FLTD + 3] = (k.rat_rll_fltd_hz, k.rat_pit_fltd_hz, k.rat_yaw_fltd_hz)
        g[G_RATE_MAX:G_RATE_MAX + 3] = np.radians((k.rate_r_max_deg_s, k.rate_p_max_deg_s, k.rate_y_max_deg_s))
        g[G_POSXY_P] = k.posxy_p
        g[G_VELXY_P] = k.velxy_p
        g[G_VELXY_I] = k.velxy_i
        g[G_VELXY_D] = k.velxy_d
        g[G_VELXY_IMAX] = k.velxy_imax_mps2
        g[G_VELXY_FLTE] = k.velxy_flte_hz
        g[G_VELXY_FLTD] = k.velxy_fltd_hz
        g[G_POSZ_P] = k.posz_p
        g[G_VELZ_P] = k.velz_p
        g[G_VELZ_I] = k.velz_i
        g[G_VELZ_D] = k.velz_d
        g[G_VELZ_IMAX] = k.velz_imax_mps2
        g[G_ACCZ_P] = k.accz_p
        g[G_ACCZ_I] = k.accz_i
        g[G_ACCZ_D] = k.accz_d
        g[G_ACCZ_IMAX] = k.accz_imax
        g[G_ACCZ_FLTE] = k.accz_flte_hz
        g[G_ACCZ_FLTD] = k.accz_fltd_hz
        g[G_THR_HOVER] = k.thr_hover
        g[G_ANGLE_MAX] = math.radians(k.angle_max_deg)
        g[G_SPEED_XY] = k.speed_xy_mps
        g[G_SPEED_UP] = k.speed_up_mps
        g[G_SPEED_DN] = k.speed_dn_mps
        g[G_TFULL] = v.max_thrust_n
        g[G_GRAVITY] = GRAVITY_MPS2
        g[G_TAU_UNIT:G_TAU_UNIT + 3] = torque_per_unit_output(v)
        return g

    def steady_memory(self, disturbance_rad_s2, effectiveness_rad_s2) -> np.ndarray:
        """Rate integrators holding the output ``-d / B`` that cancels a constant disturbance."""
        k = self.gains
        return rate_integrators(cancelling_output(disturbance_rad_s2, effectiveness_rad_s2),
                                (k.rat_rll_imax, k.rat_pit_imax, k.rat_yaw_imax), _MEM_RATE)

    def describe(self) -> dict:
        return {"controller": self.name, "gains": asdict(self.gains)}


CASCADE_FIELDS = tuple(f.name for f in fields(CascadeGains))
