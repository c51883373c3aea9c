"""ArduPilot's controllers as the log flew them (``as_flown``): AC_AttitudeControl + AC_PosControl.

The configuration comes from the log's PARM per firmware generation
(:func:`flightlog.replay.ardupilot_gains.as_flown_gains`). Structure, from ArduPilot's
``AC_AttitudeControl.cpp``, ``AC_AttitudeControl_Multi.cpp``, ``AC_PID.cpp`` and
``AC_PosControl.cpp``:

* **Attitude target.** In ``MODE_ATTITUDE`` / ``MODE_ALTITUDE`` the reference *is* the target
  (a log's ATT.Des* are logged after input shaping) with its Euler rates (``R_*_RATE``) as the
  feed-forward. In ``MODE_POSITION`` the position controller's lean angles are the desired
  attitude and, with ATC_RATE_FF_ENAB, the target follows them through input shaping: a
  square-root approach with time constant ATC_INPUT_TC (3.4-3.6: ``1 / (2 + RC_FEEL_RP/10)``),
  deceleration ATC_ACCEL_*_MAX, and its rate changing by at most ATC_ACCEL_*_MAX per second;
  the target's rate is the feed-forward. Without feed-forward the target jumps to the desired
  attitude and no rate is fed forward; so does 3.3 whatever ATC_RATE_FF_ENAB says
  (``position_lean_shaping`` off: its position modes call ``angle_ef_roll_pitch_rate_ef_yaw``).
  Only these computed lean angles are limited to the lean limit; a logged target is replayed as
  logged (ACRO's leaves ANGLE_MAX). In ``MODE_ATTITUDE`` on a 3.3 log the reference carries no
  roll/pitch rate in those modes either (``flightlog.replay.log_reference.lean_feedforward_off``).
* **Angle controller.** Body-frame angle error -> ``sqrt_controller(error, ATC_ANG_*_P,
  accel/2)`` (plain P when the acceleration limit is off) plus the target's body rates,
  limited by ATC_RATE_*_MAX; on 3.3 the roll and pitch errors are rotated with the body
  (``error_precession``: x += error_y * gyro_z, y -= error_x * gyro_z). 3.3 feeds the yaw target's rate forward even with
  ATC_RATE_FF_ENAB off (its ``angle_ef_roll_pitch_rate_ef_yaw`` adds the pilot's earth-frame
  yaw rate, converted to body rates at the target attitude; only roll and pitch lose theirs);
  3.4 and later feed nothing forward with it off.
* **Rate PID** per axis (AC_PID) on the gyro through INS_GYRO_FILTER's two-pole low-pass: target filter FLTT, error filter FLTE, derivative filter FLTD,
  integrator limited to IMAX and held while the output is saturated, plus FF x target; the
  output is limited to -1..1 and becomes a torque through the frame's motor factors.
* **Throttle cut** (``MODE_ATTITUDE`` with ``R_THROTTLE`` = ``THROTTLE_CUT``: the pilot's
  throttle at zero in 3.x STABILIZE / ACRO, e.g. through a flip): ArduPilot runs
  ``set_throttle_out_unstabilized(0, true)`` -- the rate targets are set to the gyro, the rate
  integrators reset and the motors stop stabilizing (3.3 ``relax_bf_rate_controller``, 3.4
  ``relax_attitude_controllers``). The kernel then outputs no torque, holds its rate targets on
  the measured rates and clears the rate PIDs.
* **Horizontal position.** ``sqrt_controller`` on the position error (PSC_POSXY_P, limited by
  the loiter/waypoint acceleration) plus the velocity feed-forward -> velocity PID
  (PSC_VELXY_*) plus the acceleration feed-forward -> acceleration limited by the lean limit ->
  lean angles ``pitch = atan(-a_fwd / g)``, ``roll = atan(a_right cos(pitch) / g)``. Up to 3.5
  (``AsFlownGains.velocity_target_ff``) the acceleration feed-forward is the derivative of the
  velocity target itself (position correction included; ``rate_to_accel_xy``), and 3.3-3.5's
  velocity controller is a PI (no PSC_VELXY_D).
* **Vertical.** ``sqrt_controller`` on the height error (PSC_POSZ_P) plus the climb
  feed-forward, limited to the climb speeds -> velocity PID (PSC_VELZ_*) plus the acceleration
  feed-forward -> acceleration PID on cm/s^2 (PSC_ACCZ_*), x 0.001, plus MOT_THST_HOVER ->
  throttle, with ATC_ANGLE_BOOST's ``1 / cos(tilt)``.

It reads only the simulated state (measurement) and the reference: never a recorded output.
Simplifications (documented, measured by the self-replay): Euler-angle errors instead of
ArduPilot's quaternion thrust/heading split, no gyro notch, no slew limiter (SMAX),
no D_FF, no 3.x acceleration filter / jerk limit in the position loop, no ATC_THR_MIX (the
mixer keeps roll/pitch first), no hold of the rate integrators on the motors' limit flags (only
on the output's own -1..1 limit), no throttle-zero debounce and no 4.x ground idle on a throttle
cut. The gyro filter acts on the measured rate: right for a plant's rates, twice on a log's
RATE gyro (``flightlog.replay.diagnosis`` steps without it there; docs/replay_real_logs.md).
"""

from __future__ import annotations

import math
from typing import ClassVar, Mapping

import numpy as np

from flightlog.jit import njit

from flightlog.replay.ardupilot_gains import AsFlownGains, as_flown_gains
from flightlog.replay.controllers.base import (
    KERNEL_AS_FLOWN, M_ACC, MODE_ALTITUDE, MODE_ATTITUDE, MODE_IDLE, MODE_POSITION, O_AD_T, O_AE_T, O_AN_T, O_VD_T,
    O_VE_T, O_VN_T, R_AD, R_AN, R_PD, R_PITCH, R_PITCH_RATE, R_PN, R_ROLL, R_ROLL_RATE, R_THROTTLE, R_VD,
    R_VN, R_YAW, R_YAW_RATE, CompiledController, attitude_output, begin_step, cancelling_output,
    flat_gains, rate_integrators, rate_output, torque_per_unit_output,
)
from flightlog.replay.kernels import (
    PID_DERIV, PID_ERROR, PID_INTEG, PID_SLOTS, clamp, lowpass2_step, pid_step, rate_axis, shape_angle, sqrt_controller, wrap_pi,
)
from flightlog.replay.plant import S_PD, S_PN, S_ROLL, S_ROLL_RATE, S_VD, S_VN
from flightlog.replay.vehicle import GRAVITY_MPS2, VehicleParams

# gains layout (G_*; per-axis entries take 3 slots: roll, pitch, yaw)
(G_ANG_P, G_ACC_MAX, G_ACC_CTRL, G_RATE_MAX, G_RAT_P, G_RAT_I, G_RAT_D, G_RAT_FF, G_RAT_IMAX,
 G_RAT_FLTT, G_RAT_FLTE, G_RAT_FLTD, G_TAU_UNIT) = range(0, 39, 3)
(G_INPUT_TC, G_FF_ENABLE, G_POSXY_P, G_VELXY_P, G_VELXY_I, G_VELXY_D, G_VELXY_FF, G_VELXY_IMAX,
 G_VELXY_FLTE, G_VELXY_FLTD, G_ACCEL_XY, G_POSZ_P, G_VELZ_P, G_VELZ_I, G_VELZ_D, G_VELZ_IMAX, G_ACCZ_P,
 G_ACCZ_I, G_ACCZ_D, G_ACCZ_IMAX, G_ACCZ_FLTE, G_ACCZ_FLTD, G_ACCEL_Z, G_THR_HOVER, G_ANGLE_MAX, G_SPEED_UP,
 G_SPEED_DN, G_ANGLE_BOOST, G_TFULL, G_GRAVITY, G_GYRO_FILT, G_YAW_FF_ALWAYS, G_VT_FF, G_POS_SHAPING,
 G_PRECESSION) = range(39, 74)
G_SIZE = 74

#: vertical acceleration limit of the height controller's square-root section, m/s^2
ACCEL_Z_MPS2 = 2.5

# memory layout (_MEM_*)
_MEM_RATE = 0  # 3 rate PID blocks
_MEM_RATE_TARGET = _MEM_RATE + 3 * PID_SLOTS  # filtered rate targets (3)
_MEM_VELXY = _MEM_RATE_TARGET + 3  # 2 velocity PID blocks (N, E)
_MEM_VELZ = _MEM_VELXY + 2 * PID_SLOTS  # climb-rate PID block
_MEM_ACCZ = _MEM_VELZ + PID_SLOTS  # vertical acceleration PID block
_MEM_TARGET = _MEM_ACCZ + PID_SLOTS  # shaped attitude target roll, pitch (rad)
_MEM_TARGET_RATE = _MEM_TARGET + 2  # its Euler rates roll, pitch (rad/s)
_MEM_SATURATED = _MEM_TARGET_RATE + 2  # last output saturated, per axis (0/1)
_MEM_GYRO = _MEM_SATURATED + 3  # gyro low-pass delay elements (2 per axis)
_MEM_INIT = _MEM_GYRO + 6
_MEM_VT_PREV = _MEM_INIT + 1  # last step's horizontal velocity target N, E (3.3-3.5 feed-forward)


@njit(cache=True, inline="always")
def _body_from_euler(phi, theta, x, y, z, axis):
    """Body-frame component ``axis`` of an Euler-rate-like vector (x, y, z) at attitude (phi, theta)."""
    if axis == 0:
        return x - math.sin(theta) * z
    if axis == 1:
        return math.cos(phi) * y + math.sin(phi) * math.cos(theta) * z
    return -math.sin(phi) * y + math.cos(theta) * math.cos(phi) * z


@njit(cache=True)
def as_flown_step(g, mem, meas, ref, dt, out):
    """One step of the as-flown ArduPilot controller (layouts in ``flightlog.replay.controllers.base``)."""
    mode = begin_step(mem, meas, ref, out)
    if mode == MODE_IDLE:
        return
    phi = meas[S_ROLL]
    theta = meas[S_ROLL + 1]
    psi = meas[S_ROLL + 2]
    grav = g[G_GRAVITY]
    first = mem[_MEM_INIT] == 0.0
    mem[_MEM_INIT] = 1.0
    ff_on = g[G_FF_ENABLE] > 0.5
    # ------------------------------------------------------------- vertical
    if mode == MODE_POSITION or mode == MODE_ALTITUDE:
        up_err = meas[S_PD] - ref[R_PD]
        climb_t = sqrt_controller(up_err, g[G_POSZ_P], g[G_ACCEL_Z], dt) - ref[R_VD]
        climb_t = clamp(climb_t, -g[G_SPEED_DN], g[G_SPEED_UP])
        acc_t = pid_step(mem, _MEM_VELZ, climb_t + meas[S_VD], g[G_VELZ_P], g[G_VELZ_I], g[G_VELZ_D],
                         g[G_VELZ_IMAX], 0.0, 0.0, 1.0, dt, first) - ref[R_AD]
        acc_err_cms = (acc_t + meas[M_ACC + 2]) * 100.0
        pid_step(mem, _MEM_ACCZ, acc_err_cms, g[G_ACCZ_P], g[G_ACCZ_I], g[G_ACCZ_D], g[G_ACCZ_IMAX],
                 g[G_ACCZ_FLTE], g[G_ACCZ_FLTD], 0.001, dt, first)
        thr = (g[G_THR_HOVER] + 0.001 * (g[G_ACCZ_P] * mem[_MEM_ACCZ] + g[G_ACCZ_D] * mem[_MEM_ACCZ + 1])
               + mem[_MEM_ACCZ + 2])
        if g[G_ANGLE_BOOST] > 0.5:
            cos_tilt = math.cos(phi) * math.cos(theta)
            thr = thr * clamp(10.0 * cos_tilt, 0.0, 1.0) / clamp(cos_tilt, 0.1, 1.0)
        throttle = clamp(thr, 0.0, 1.0)
        out[O_VD_T] = -climb_t
        out[O_AD_T] = -acc_t
    else:
        throttle = clamp(ref[R_THROTTLE], 0.0, 1.0)
    # ------------------------------------------------------------- attitude target
    yaw_t = ref[R_YAW]
    yaw_ff = ff_on or g[G_YAW_FF_ALWAYS] > 0.5
    yaw_rate_t = ref[R_YAW_RATE] if yaw_ff else 0.0
    if mode == MODE_POSITION:
        err_n = ref[R_PN] - meas[S_PN]
        err_e = ref[R_PN + 1] - meas[S_PN + 1]
        dist = math.sqrt(err_n * err_n + err_e * err_e)
        corr = sqrt_controller(dist, g[G_POSXY_P], g[G_ACCEL_XY], dt)
        k = corr / dist if dist > 1e-9 else g[G_POSXY_P]
        vt_n = k * err_n + ref[R_VN]
        vt_e = k * err_e + ref[R_VN + 1]
        ff_n = g[G_VELXY_FF] * vt_n + ref[R_AN]
        ff_e = g[G_VELXY_FF] * vt_e + ref[R_AN + 1]
        if g[G_VT_FF] > 0.5:  # 3.3-3.5: the velocity target's own derivative is fed forward
            if not first:
                ff_n = (vt_n - mem[_MEM_VT_PREV]) / dt
                ff_e = (vt_e - mem[_MEM_VT_PREV + 1]) / dt
            mem[_MEM_VT_PREV] = vt_n
            mem[_MEM_VT_PREV + 1] = vt_e
        a_n = (pid_step(mem, _MEM_VELXY, vt_n - meas[S_VN], g[G_VELXY_P], g[G_VELXY_I], g[G_VELXY_D],
                        g[G_VELXY_IMAX], g[G_VELXY_FLTE], g[G_VELXY_FLTD], 1.0, dt, first) + ff_n)
        a_e = (pid_step(mem, _MEM_VELXY + PID_SLOTS, vt_e - meas[S_VN + 1], g[G_VELXY_P], g[G_VELXY_I],
                        g[G_VELXY_D], g[G_VELXY_IMAX], g[G_VELXY_FLTE], g[G_VELXY_FLTD], 1.0, dt, first) + ff_e)
        acc_lim = grav * math.tan(g[G_ANGLE_MAX])
        mag = math.sqrt(a_n * a_n + a_e * a_e)
        if mag > acc_lim:
            a_n *= acc_lim / mag
            a_e *= acc_lim / mag
        a_fwd = a_n * math.cos(psi) + a_e * math.sin(psi)
        a_right = -a_n * math.sin(psi) + a_e * math.cos(psi)
        pitch_d = math.atan(-a_fwd / grav)
        roll_d = math.atan(a_right * math.cos(pitch_d) / grav)
        out[O_VN_T] = vt_n
        out[O_VE_T] = vt_e
        out[O_AN_T] = a_n
        out[O_AE_T] = a_e
        if first:
            mem[_MEM_TARGET] = phi
            mem[_MEM_TARGET + 1] = theta
        if ff_on and g[G_POS_SHAPING] > 0.5:
            for axis in range(2):
                desired = roll_d if axis == 0 else pitch_d
                rate = shape_angle(wrap_pi(desired - mem[_MEM_TARGET + axis]), g[G_INPUT_TC],
                                   g[G_ACC_MAX + axis], mem[_MEM_TARGET_RATE + axis], dt)
                mem[_MEM_TARGET_RATE + axis] = rate
                mem[_MEM_TARGET + axis] = mem[_MEM_TARGET + axis] + rate * dt
        else:
            mem[_MEM_TARGET] = roll_d
            mem[_MEM_TARGET + 1] = pitch_d
            mem[_MEM_TARGET_RATE] = 0.0
            mem[_MEM_TARGET_RATE + 1] = 0.0
        roll_t = mem[_MEM_TARGET]
        pitch_t = mem[_MEM_TARGET + 1]
        roll_rate_t = mem[_MEM_TARGET_RATE]
        pitch_rate_t = mem[_MEM_TARGET_RATE + 1]
    else:
        roll_t = ref[R_ROLL]
        pitch_t = ref[R_PITCH]
        roll_rate_t = ref[R_ROLL_RATE] if ff_on else 0.0
        pitch_rate_t = ref[R_PITCH_RATE] if ff_on else 0.0
        out[O_VN_T] = ref[R_VN]
        out[O_VE_T] = ref[R_VN + 1]
    if mode == MODE_POSITION:  # a logged target is already within the limit its mode has (none in ACRO)
        roll_t = clamp(roll_t, -g[G_ANGLE_MAX], g[G_ANGLE_MAX])
        pitch_t = clamp(pitch_t, -g[G_ANGLE_MAX], g[G_ANGLE_MAX])
    # ------------------------------------------------------------- angle -> rate -> output
    e_roll = wrap_pi(roll_t - phi)
    e_pitch = wrap_pi(pitch_t - theta)
    e_yaw = wrap_pi(yaw_t - psi)
    dphi = meas[S_ROLL_RATE]
    dth = meas[S_ROLL_RATE + 1]
    dpsi = meas[S_ROLL_RATE + 2]
    relaxed = mode == MODE_ATTITUDE and ref[R_THROTTLE] < 0.0  # THROTTLE_CUT
    err_x = _body_from_euler(phi, theta, e_roll, e_pitch, e_yaw, 0)
    err_y = _body_from_euler(phi, theta, e_roll, e_pitch, e_yaw, 1)
    err_z = _body_from_euler(phi, theta, e_roll, e_pitch, e_yaw, 2)
    gyro_x = lowpass2_step(mem, _MEM_GYRO, _body_from_euler(phi, theta, dphi, dth, dpsi, 0), g[G_GYRO_FILT], dt, first)
    gyro_y = lowpass2_step(mem, _MEM_GYRO + 2, _body_from_euler(phi, theta, dphi, dth, dpsi, 1), g[G_GYRO_FILT], dt,
                           first)
    gyro_z = lowpass2_step(mem, _MEM_GYRO + 4, _body_from_euler(phi, theta, dphi, dth, dpsi, 2), g[G_GYRO_FILT], dt,
                           first)
    for axis in range(3):
        err_b = err_x if axis == 0 else (err_y if axis == 1 else err_z)
        gyro = gyro_x if axis == 0 else (gyro_y if axis == 1 else gyro_z)
        target = sqrt_controller(err_b, g[G_ANG_P + axis], g[G_ACC_CTRL + axis], dt)
        if g[G_PRECESSION] > 0.5:  # the roll and pitch errors rotate with the body, not the target frame
            if axis == 0:
                target += err_y * gyro_z
            elif axis == 1:
                target -= err_x * gyro_z
        if ff_on:
            target += _body_from_euler(roll_t, pitch_t, roll_rate_t, pitch_rate_t, yaw_rate_t, axis)
        elif yaw_ff:
            target += _body_from_euler(roll_t, pitch_t, 0.0, 0.0, yaw_rate_t, axis)
        lim = g[G_RATE_MAX + axis]
        if lim > 0.0:
            target = clamp(target, -lim, lim)
        if relaxed:  # throttle at zero: rate loop relaxed onto the gyro, integrators reset, no torque
            at = _MEM_RATE + axis * PID_SLOTS
            mem[at + PID_ERROR] = 0.0
            mem[at + PID_DERIV] = 0.0
            mem[at + PID_INTEG] = 0.0
            mem[_MEM_RATE_TARGET + axis] = gyro
            mem[_MEM_SATURATED + axis] = 0.0
            rate_output(out, axis, 0.0, g[G_TAU_UNIT + axis], gyro)
            continue
        u, tf = rate_axis(mem, _MEM_RATE_TARGET + axis, _MEM_RATE + axis * PID_SLOTS, target, gyro,
                          g[G_RAT_P + axis], g[G_RAT_I + axis], g[G_RAT_D + axis], g[G_RAT_FF + axis],
                          g[G_RAT_IMAX + axis], g[G_RAT_FLTT + axis], g[G_RAT_FLTE + axis], g[G_RAT_FLTD + axis],
                          dt, first, mem[_MEM_SATURATED + axis] > 0.5)
        mem[_MEM_SATURATED + axis] = 1.0 if abs(u) >= 1.0 else 0.0
        rate_output(out, axis, u, g[G_TAU_UNIT + axis], tf)
    attitude_output(out, roll_t, pitch_t, yaw_t, throttle, g[G_TFULL])


class AsFlown(CompiledController):
    """ArduPilot's attitude and position controllers with the gains the log flew with.

    Parameters
    ----------
    vehicle : VehicleParams
        Sets the thrust and torque a normalised output produces (the frame's motor factors).
    gains : AsFlownGains, optional
        :func:`flightlog.replay.ardupilot_gains.as_flown_gains` of a log's PARM; ArduPilot 4.5
        defaults when omitted (MOT_THST_HOVER then from the vehicle).
    """

    name: ClassVar[str] = "as_flown"
    kernel_id: ClassVar[int] = KERNEL_AS_FLOWN
    _kernel = staticmethod(as_flown_step)

    def __init__(self, vehicle: VehicleParams, gains: AsFlownGains | None = None):
        self.vehicle = vehicle
        self.gains = gains or AsFlownGains(thr_hover=vehicle.hover_throttle)
        super().__init__()

    @classmethod
    def from_log_params(cls, vehicle: VehicleParams, params: Mapping[str, float],
                        version: tuple[int, int] | None = None) -> "AsFlown":
        return cls(vehicle, as_flown_gains(params, version))

    def _pack(self) -> np.ndarray:
        k, v = self.gains, self.vehicle
        g = np.zeros(G_SIZE)
        for start, values in ((G_ANG_P, k.ang_p), (G_ACC_MAX, k.accel_max_rad_s2),
                              (G_ACC_CTRL, k.accel_angle_controller_rad_s2), (G_RATE_MAX, k.rate_max_rad_s),
                              (G_RAT_P, k.rat_p), (G_RAT_I, k.rat_i), (G_RAT_D, k.rat_d), (G_RAT_FF, k.rat_ff),
                              (G_RAT_IMAX, k.rat_imax), (G_RAT_FLTT, k.rat_fltt_hz), (G_RAT_FLTE, k.rat_flte_hz),
                              (G_RAT_FLTD, k.rat_fltd_hz), (G_TAU_UNIT, torque_per_unit_output(v))):
            g[start:start + 3] = values
        scalars = {
            G_INPUT_TC: k.input_tc_s, G_FF_ENABLE: float(k.rate_ff_enable), G_POSXY_P: k.posxy_p,
            G_VELXY_P: k.velxy_p, G_VELXY_I: k.velxy_i, G_VELXY_D: k.velxy_d, G_VELXY_FF: k.velxy_ff,
            G_VELXY_IMAX: k.velxy_imax_mps2, G_VELXY_FLTE: k.velxy_flte_hz, G_VELXY_FLTD: k.velxy_fltd_hz,
            G_ACCEL_XY: k.accel_xy_mps2, G_POSZ_P: k.posz_p, G_VELZ_P: k.velz_p, G_VELZ_I: k.velz_i,
            G_VELZ_D: k.velz_d, G_VELZ_IMAX: k.velz_imax_mps2, G_ACCZ_P: k.accz_p, G_ACCZ_I: k.accz_i,
            G_ACCZ_D: k.accz_d, G_ACCZ_IMAX: k.accz_imax, G_ACCZ_FLTE: k.accz_flte_hz, G_ACCZ_FLTD: k.accz_fltd_hz,
            G_ACCEL_Z: ACCEL_Z_MPS2, G_THR_HOVER: k.thr_hover, G_ANGLE_MAX: k.angle_max_rad,
            G_SPEED_UP: k.speed_up_mps, G_SPEED_DN: k.speed_dn_mps, G_ANGLE_BOOST: float(k.angle_boost),
            G_TFULL: v.max_thrust_n, G_GRAVITY: GRAVITY_MPS2, G_GYRO_FILT: k.gyro_filter_hz,
            G_YAW_FF_ALWAYS: float(k.yaw_rate_ff_always), G_VT_FF: float(k.velocity_target_ff),
            G_POS_SHAPING: float(k.position_lean_shaping), G_PRECESSION: float(k.error_precession),
        }
        for index, value in scalars.items():
            g[index] = value
        return g

    def steady_memory(self, disturbance_rad_s2, effectiveness_rad_s2) -> np.ndarray:
        """Rate integrators holding the output ``-d / B`` that cancels a constant disturbance."""
        return self.integrator_memory(cancelling_output(disturbance_rad_s2, effectiveness_rad_s2))

    def integrator_memory(self, values) -> np.ndarray:
        """Memory with the rate integrators at ``values`` (normalised output units, within IMAX)."""
        return rate_integrators(values, self.gains.rat_imax, _MEM_RATE)

    def with_position_integrators(self, memory: np.ndarray, accel_ne_mps2, throttle: float) -> np.ndarray:
        """``memory`` (copied) with the horizontal velocity PIDs' integrators at ``accel_ne_mps2``
        (m/s^2, north and east, within PSC_VELXY_IMAX) and the vertical acceleration PID's at
        ``throttle`` (throttle units above MOT_THST_HOVER, within its IMAX)."""
        mem = np.array(memory, dtype=np.float64, copy=True)
        k = self.gains
        for axis in range(2):
            mem[_MEM_VELXY + axis * PID_SLOTS + PID_INTEG] = clamp(float(accel_ne_mps2[axis]), -k.velxy_imax_mps2,
                                                                   k.velxy_imax_mps2)
        mem[_MEM_ACCZ + PID_INTEG] = clamp(float(throttle), -k.accz_imax, k.accz_imax)
        return mem

    def describe(self) -> dict:
        return {"controller": self.name, "generation": self.gains.generation, "gains": flat_gains(self.gains),
                "sources": dict(self.gains.sources)}
