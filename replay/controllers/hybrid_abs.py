"""The paper's hybrid controller: adaptive backstepping attitude + PID position (DESIGN.md 6).

Attitude, per axis q in (roll, pitch, yaw)::

    e1 = q_d - q;  alpha = c1 e1 + q_d';  e2 = q' - alpha
    tau_q = I_q (e1 + alpha' - f_q - d_hat_q - c2 e2),  alpha' = c1 (q_d' - q') + q_d''
    d_hat_q' = beta e2

``q_d, q_d', q_d''`` come from a second-order command filter on the setpoint (natural
frequency ``filter_wn_rad_s``, damping ``filter_damping``). ``f_q`` are the plant's coupling
terms (gyroscopic and inertia products) computed from the controller's own vehicle model.

Position: a PID per NED axis plus the acceleration feed-forward gives ``a_d``; with
``A = g e3 - a_d``::

    T = m |A|,  phi_d = asin((A_x s(psi_d) - A_y c(psi_d)) / |A|),
    theta_d = atan2(A_x c(psi_d) + A_y s(psi_d), A_z)

with the tilt limited to ``tilt_max_deg`` and the thrust to a fraction of the maximum.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar

import numpy as np

from flightlog.jit import njit

from flightlog.replay.controllers.base import (
    KERNEL_HYBRID_ABS, MEM_SIZE, MODE_ALTITUDE, MODE_IDLE, MODE_POSITION, O_AD_T, O_AE_T, O_AN_T, O_DHAT,
    O_OUT_ROLL, O_RATE_P_D, O_RATE_Q_D, O_RATE_R_D, O_ROLL_D, O_TAU_X, O_THROTTLE, O_THRUST, O_VD_T,
    O_VE_T, O_VN_T, R_AN, R_PITCH, R_PN, R_ROLL, R_THROTTLE, R_VD, R_VE, R_VN, R_YAW,
    CompiledController, begin_step, torque_per_unit_output,
)
from flightlog.replay.kernels import clamp, wrap_pi
from flightlog.replay.plant import S_PN, S_ROLL, S_ROLL_RATE, S_VN, S_W0
from flightlog.replay.vehicle import GRAVITY_MPS2, MAX_MOTORS, VehicleParams

# gains layout
G_C1, G_C2, G_BETA, G_KP, G_KI, G_KD = 0, 3, 6, 9, 12, 15
G_WN, G_ZETA, G_TILT, G_TMIN, G_TMAX, G_IMAX, G_DHAT_MAX, G_KFF = range(18, 26)
G_MASS, G_IX, G_IY, G_IZ, G_JR, G_GRAVITY, G_NMOT = range(26, 33)
G_SPIN = 33  # MAX_MOTORS values
G_TAU_UNIT = G_SPIN + MAX_MOTORS  # 3 values
G_TFULL = G_TAU_UNIT + 3  # the vehicle's full thrust, N
G_SIZE = G_TFULL + 1

#: dataclass-field metadata of the position gains (per NED axis, not per attitude axis)
NED_AXES = {"axes": ("n", "e", "d")}

# memory layout
_MEM_QF, _MEM_QFD, _MEM_DHAT, _MEM_INT, _MEM_INIT = 0, 3, 6, 9, 12


@dataclass(frozen=True)
class HybridGains:
    """Gains of the hybrid adaptive-backstepping controller (DESIGN.md section 6 defaults).

    Attributes
    ----------
    c1, c2 : tuple of 3 floats
        Backstepping gains for (roll, pitch, yaw), 1/s.
    beta : tuple of 3 floats
        Adaptation gains for (roll, pitch, yaw), 1/s^2 per rad (d_hat' = beta e2, d_hat in rad/s^2).
    kp : tuple of 3 floats
        Position proportional gains (N, E, D), 1/s^2.
    ki : tuple of 3 floats
        Position integral gains (N, E, D), 1/s^3.
    kd : tuple of 3 floats
        Position derivative (velocity error) gains (N, E, D), 1/s.
    feedforward : float
        Gain on the reference acceleration (the paper's K_dd), dimensionless.
    filter_wn_rad_s : float
        Command-filter natural frequency, rad/s.
    filter_damping : float
        Command-filter damping ratio.
    tilt_max_deg : float
        Largest commanded tilt, deg.
    thrust_min_fraction, thrust_max_fraction : float
        Thrust limits as fractions of the vehicle's maximum thrust.
    integral_limit_mps2 : float
        Largest acceleration the position integrators may contribute, m/s^2.
    dhat_limit_rad_s2 : float
        Largest magnitude of the adaptive disturbance estimate, rad/s^2.
    """

    c1: tuple[float, float, float] = (8.0, 8.0, 4.0)
    c2: tuple[float, float, float] = (8.0, 8.0, 4.0)
    beta: tuple[float, float, float] = (20.0, 20.0, 10.0)
    kp: tuple[float, float, float] = field(default=(1.2, 1.2, 2.0), metadata=NED_AXES)
    ki: tuple[float, float, float] = field(default=(0.2, 0.2, 0.5), metadata=NED_AXES)
    kd: tuple[float, float, float] = field(default=(1.8, 1.8, 2.5), metadata=NED_AXES)
    feedforward: float = 1.0
    filter_wn_rad_s: float = 25.0
    filter_damping: float = 1.0
    tilt_max_deg: float = 35.0
    thrust_min_fraction: float = 0.05
    thrust_max_fraction: float = 0.95
    integral_limit_mps2: float = 3.0
    dhat_limit_rad_s2: float = 100.0


@njit(cache=True)
def hybrid_step(g, mem, meas, ref, dt, out):
    """One step of the hybrid controller (layouts in ``flightlog.replay.controllers.base``)."""
    mode = begin_step(mem, meas, ref, out)
    if mode == MODE_IDLE:
        return
    phi = meas[S_ROLL]
    theta = meas[S_ROLL + 1]
    mass = g[G_MASS]
    grav = g[G_GRAVITY]
    t_max = g[G_TMAX]
    t_min = g[G_TMIN]
    psi_d = ref[R_YAW]
    # ----------------------------------------------------------- outer loop
    a_d_n = 0.0
    a_d_e = 0.0
    a_d_d = 0.0
    if mode == MODE_POSITION or mode == MODE_ALTITUDE:
        first = 2 if mode == MODE_ALTITUDE else 0
        for axis in range(first, 3):
            err = ref[R_PN + axis] - meas[S_PN + axis]
            integ = mem[_MEM_INT + axis] + g[G_KI + axis] * err * dt
            lim = g[G_IMAX]
            mem[_MEM_INT + axis] = clamp(integ, -lim, lim)
            acc = (g[G_KP + axis] * err + mem[_MEM_INT + axis]
                   + g[G_KD + axis] * (ref[R_VN + axis] - meas[S_VN + axis])
                   + g[G_KFF] * ref[R_AN + axis])
            if axis == 0:
                a_d_n = acc
            elif axis == 1:
                a_d_e = acc
            else:
                a_d_d = acc
    if mode == MODE_POSITION:
        a_x = -a_d_n
        a_y = -a_d_e
        a_z = grav - a_d_d
        a_z_floor = t_min / mass
        if a_z < a_z_floor:
            a_z = a_z_floor
        horiz = math.sqrt(a_x * a_x + a_y * a_y)
        horiz_max = a_z * math.tan(g[G_TILT])
        if horiz > horiz_max:
            k = horiz_max / horiz
            a_x *= k
            a_y *= k
        norm = math.sqrt(a_x * a_x + a_y * a_y + a_z * a_z)
        thrust = clamp(mass * norm, t_min, t_max)
        cpsi = math.cos(psi_d)
        spsi = math.sin(psi_d)
        phi_c = math.asin(clamp((a_x * spsi - a_y * cpsi) / norm, -1.0, 1.0))
        theta_c = math.atan2(a_x * cpsi + a_y * spsi, a_z)
        out[O_AN_T] = -a_x
        out[O_AE_T] = -a_y
        out[O_AD_T] = grav - a_z
    elif mode == MODE_ALTITUDE:
        phi_c = ref[R_ROLL]
        theta_c = ref[R_PITCH]
        tilt = math.cos(phi) * math.cos(theta)
        if tilt < 0.5:
            tilt = 0.5
        thrust = clamp(mass * (grav - a_d_d) / tilt, t_min, t_max)
        out[O_AD_T] = a_d_d
    else:
        phi_c = ref[R_ROLL]
        theta_c = ref[R_PITCH]
        thrust = clamp(ref[R_THROTTLE] * g[G_TFULL], 0.0, t_max)
    tilt_lim = g[G_TILT]
    phi_c = clamp(phi_c, -tilt_lim, tilt_lim)
    theta_c = clamp(theta_c, -tilt_lim, tilt_lim)
    # ----------------------------------------------------------- command filter
    wn = g[G_WN]
    zeta = g[G_ZETA]
    if mem[_MEM_INIT] == 0.0:
        mem[_MEM_QF] = phi_c
        mem[_MEM_QF + 1] = theta_c
        mem[_MEM_QF + 2] = psi_d
        mem[_MEM_QFD] = 0.0
        mem[_MEM_QFD + 1] = 0.0
        mem[_MEM_QFD + 2] = 0.0
        mem[_MEM_INIT] = 1.0
    # ----------------------------------------------------------- backstepping
    omega_r = 0.0
    n_mot = int(g[G_NMOT])
    for i in range(n_mot):
        omega_r += g[G_SPIN + i] * meas[S_W0 + i]
    ix = g[G_IX]
    iy = g[G_IY]
    iz = g[G_IZ]
    jr = g[G_JR]
    dphi = meas[S_ROLL_RATE]
    dth = meas[S_ROLL_RATE + 1]
    dpsi = meas[S_ROLL_RATE + 2]
    f0 = dth * dpsi * (iy - iz) / ix + jr * dth * omega_r / ix
    f1 = dphi * dpsi * (iz - ix) / iy - jr * dphi * omega_r / iy
    f2 = dphi * dth * (ix - iy) / iz
    dphi_d = 0.0
    dth_d = 0.0
    dpsi_d = 0.0
    for axis in range(3):
        if axis == 0:
            q_cmd = phi_c
            f_q = f0
            inertia = ix
        elif axis == 1:
            q_cmd = theta_c
            f_q = f1
            inertia = iy
        else:
            q_cmd = psi_d
            f_q = f2
            inertia = iz
        qf = mem[_MEM_QF + axis]
        qfd = mem[_MEM_QFD + axis]
        diff = q_cmd - qf
        if axis == 2:
            diff = wrap_pi(diff)
        qfdd = wn * wn * diff - 2.0 * zeta * wn * qfd
        qfd = qfd + qfdd * dt
        qf = qf + qfd * dt
        if axis == 2:
            qf = wrap_pi(qf)
        diff = q_cmd - qf
        if axis == 2:
            diff = wrap_pi(diff)
        qfdd = wn * wn * diff - 2.0 * zeta * wn * qfd
        mem[_MEM_QF + axis] = qf
        mem[_MEM_QFD + axis] = qfd
        q = meas[S_ROLL + axis]
        dq = meas[S_ROLL_RATE + axis]
        e1 = wrap_pi(qf - q)
        alpha = g[G_C1 + axis] * e1 + qfd
        e2 = dq - alpha
        dalpha = g[G_C1 + axis] * (qfd - dq) + qfdd
        dhat = mem[_MEM_DHAT + axis]
        tau = inertia * (e1 + dalpha - f_q - dhat - g[G_C2 + axis] * e2)
        lim = g[G_DHAT_MAX]
        mem[_MEM_DHAT + axis] = clamp(dhat + g[G_BETA + axis] * e2 * dt, -lim, lim)
        out[O_TAU_X + axis] = tau
        out[O_ROLL_D + axis] = qf
        out[O_DHAT + axis] = mem[_MEM_DHAT + axis]
        out[O_OUT_ROLL + axis] = tau / g[G_TAU_UNIT + axis]
        if axis == 0:
            dphi_d = qfd
        elif axis == 1:
            dth_d = qfd
        else:
            dpsi_d = qfd
    out[O_THRUST] = thrust
    out[O_THROTTLE] = thrust / g[G_TFULL]
    # desired body rates from the desired Euler rates (paper eq. 3) at the current attitude
    out[O_RATE_P_D] = dphi_d - math.sin(theta) * dpsi_d
    out[O_RATE_Q_D] = math.cos(phi) * dth_d + math.cos(theta) * math.sin(phi) * dpsi_d
    out[O_RATE_R_D] = -math.sin(phi) * dth_d + math.cos(theta) * math.cos(phi) * dpsi_d
    out[O_VN_T] = ref[R_VN]
    out[O_VE_T] = ref[R_VE]
    out[O_VD_T] = ref[R_VD]


class HybridABS(CompiledController):
    """Adaptive backstepping attitude + PID position controller (the paper's, corrected).

    Parameters
    ----------
    vehicle : VehicleParams
        The controller's model of the vehicle (mass, inertia, rotor inertia, frame).
    gains : HybridGains, optional
        Defaults are DESIGN.md section 6's starting values.
    """

    name: ClassVar[str] = "hybrid"
    kernel_id: ClassVar[int] = KERNEL_HYBRID_ABS
    _kernel = staticmethod(hybrid_step)

    def __init__(self, vehicle: VehicleParams, gains: HybridGains | None = None):
        self.vehicle = vehicle
        self.gains = gains or HybridGains()
        super().__init__()

    def _pack(self) -> np.ndarray:
        v, k = self.vehicle, self.gains
        g = np.zeros(G_SIZE)
        g[G_C1:G_C1 + 3] = k.c1
        g[G_C2:G_C2 + 3] = k.c2
        g[G_BETA:G_BETA + 3] = k.beta
        g[G_KP:G_KP + 3] = k.kp
        g[G_KI:G_KI + 3] = k.ki
        g[G_KD:G_KD + 3] = k.kd
        g[G_WN] = k.filter_wn_rad_s
        g[G_ZETA] = k.filter_damping
        g[G_TILT] = math.radians(k.tilt_max_deg)
        g[G_TMIN] = k.thrust_min_fraction * v.max_thrust_n
        g[G_TMAX] = k.thrust_max_fraction * v.max_thrust_n
        g[G_IMAX] = k.integral_limit_mps2
        g[G_DHAT_MAX] = k.dhat_limit_rad_s2
        g[G_KFF] = k.feedforward
        g[G_MASS] = v.mass_kg
        g[G_IX:G_IZ + 1] = v.inertia_kg_m2
        g[G_JR] = v.rotor_inertia_kg_m2
        g[G_GRAVITY] = GRAVITY_MPS2
        g[G_NMOT] = v.n_motors
        _, _, spin = v.motor_geometry()
        g[G_SPIN:G_SPIN + v.n_motors] = spin
        g[G_TAU_UNIT:G_TAU_UNIT + 3] = torque_per_unit_output(v)
        g[G_TFULL] = v.max_thrust_n
        return g

    def steady_memory(self, disturbance_rad_s2, effectiveness_rad_s2) -> np.ndarray:
        """The adaptive estimate already converged on a constant disturbance: ``d_hat = d``."""
        mem = np.zeros(MEM_SIZE)
        lim = self.gains.dhat_limit_rad_s2
        mem[_MEM_DHAT:_MEM_DHAT + 3] = np.clip(np.asarray(disturbance_rad_s2, dtype=np.float64), -lim, lim)
        return mem

    @property
    def memory(self) -> np.ndarray:
        """The controller's internal state (command filter, d_hat, integrators); a copy."""
        return self._mem.copy()

    @property
    def disturbance_estimate_rad_s2(self) -> np.ndarray:
        """The adaptive estimate d_hat per axis (roll, pitch, yaw), rad/s^2."""
        return self._mem[_MEM_DHAT:_MEM_DHAT + 3].copy()

    def describe(self) -> dict:
        return {"controller": self.name, "gains": asdict(self.gains)}
