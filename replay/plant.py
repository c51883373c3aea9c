"""Rigid-body multirotor plant (DESIGN.md section 6, the paper's eq. 4-6 corrected), NED / FRD.

Translational::

    m a = -T R e3 + m g e3 - K_f (v - w) + F_ext

Rotational (Euler-angle form of the paper, ``d`` the disturbance torque)::

    I_x phi''   = theta' psi' (I_y - I_z) + J_r theta' Omega_r + tau_phi   - d_phi   - I_x a_x phi'
    I_y theta'' = phi' psi' (I_z - I_x)   - J_r phi' Omega_r   + tau_theta - d_theta - I_y a_y theta'
    I_z psi''   = phi' theta' (I_x - I_y)                      + tau_psi   - d_psi   - I_z a_z psi'

(``a`` the vehicle's ``rate_damping_per_s``, 0 by default)

Rotor aerodynamics (all 0 by default; :mod:`flightlog.replay.aero` explains the models), with
``v_r = v - w`` the air-relative velocity in body axes (``b_x, b_y, b_z``) and ``S = sum(w_i)``:

* rotor drag (H-force) ``F_b = -k_h S (b_x, b_y, 0)``, added to ``K_f``'s drag on the centre of mass;
* its moment about the centre of mass from the rotor plane ``h`` above it, plus the blade-flapping
  hub moment: ``M_b = (h k_h + k_b) S (-b_y, b_x, 0)`` (the vehicle tilts away from the relative wind);
* axial inflow: rotor thrust and torques times ``1 + k_in b_z`` (limited to 0.7..1.3).

with ``Omega_r = sum(spin_i * w_i)`` (spin +1 for rotors turning counter-clockwise seen
from above; the paper's eq. 6 ``-w1 + w2 - w3 + w4`` in its own motor numbering) and rotor
speeds following their commands with a first-order lag. Integration: classic fixed-step RK4
(the rotor command is held over the step), then a simple ground contact (the vehicle rests
level on the ground while thrust cannot lift it).

Everything here works on packed float64 arrays so the numba-compiled loop can call it:
the state layout is ``S_*``, the parameter layout ``P_*`` (built by :func:`pack_plant`),
the per-step exogenous input ``E_*`` (wind, disturbance torque and force, thrust scale).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightlog.jit import njit

from flightlog.replay.aero import INFLOW_FACTOR_LIMIT
from flightlog.replay.vehicle import GRAVITY_MPS2, MAX_MOTORS, VehicleParams

# ------------------------------------------------------------------ state layout
S_PN, S_PE, S_PD = 0, 1, 2  # position NED, m
S_VN, S_VE, S_VD = 3, 4, 5  # velocity NED, m/s
S_ROLL, S_PITCH, S_YAW = 6, 7, 8  # ZYX Euler angles, rad
S_ROLL_RATE, S_PITCH_RATE, S_YAW_RATE = 9, 10, 11  # Euler angle rates, rad/s
S_W0 = 12  # rotor speeds (MAX_MOTORS of them), rad/s
S_SIZE = S_W0 + MAX_MOTORS

# ------------------------------------------------------------------ parameter layout
P_MASS, P_G, P_IX, P_IY, P_IZ, P_JR, P_KF, P_KT, P_KQ, P_TAU = range(10)
P_WMIN, P_WMAX, P_NMOT, P_GROUND_D, P_GROUND_ON, P_GE_R, P_GE_H0 = range(10, 17)
P_MX = 17  # motor x positions (MAX_MOTORS), m
P_MY = P_MX + MAX_MOTORS  # motor y positions, m
P_SPIN = P_MY + MAX_MOTORS  # spin signs
P_ALLOC = P_SPIN + MAX_MOTORS  # allocation matrix, MAX_MOTORS x 4, row-major
P_DAMP = P_ALLOC + 4 * MAX_MOTORS  # body-rate damping roll, pitch, yaw (3), 1/s
# rotor aerodynamics: on/off, k_h (N/((rad/s)(m/s))), moment coefficient h k_h + k_b (N m/((rad/s)(m/s))), k_in (1/(m/s))
P_AERO_ON, P_RDRAG, P_AERO_MOMENT, P_INFLOW = P_DAMP + 3, P_DAMP + 4, P_DAMP + 5, P_DAMP + 6
P_SIZE = P_DAMP + 7

# ------------------------------------------------------------------ exogenous input layout
E_WIND = 0  # air velocity NED (3), m/s
E_TORQUE = 3  # disturbance torque d (3), N m, subtracted as in eq. 5
E_FORCE = 6  # extra force NED (3), N
E_THRUST_SCALE = 9  # multiplies rotor thrust and torque (recirculation losses), 1 = none
E_SIZE = 10

#: rotor height above the ground when the vehicle rests on its legs (ground effect), m
ROTOR_HEIGHT_ON_GROUND_M = 0.3
#: the ground-effect thrust gain is capped at this factor
GROUND_EFFECT_MAX = 1.3


@dataclass(frozen=True)
class PlantOptions:
    """How the plant is set up around the vehicle.

    Attributes
    ----------
    ground : bool
        Model a flat ground at ``ground_down_m`` (the vehicle rests there while thrust is
        below weight). Off for attitude replay, which has no meaningful height.
    ground_down_m : float
        Ground level as an NED down coordinate, m.
    ground_effect : bool
        Thrust gain near the ground (Cheeseman-Bennett, ``1 / (1 - (R / 4h)^2)``).
    """

    ground: bool = True
    ground_down_m: float = 0.0
    ground_effect: bool = False


def allocation_matrix(vehicle: VehicleParams) -> np.ndarray:
    """Per-motor thrust from (T, tau_x, tau_y, tau_z): pseudo-inverse of the effectiveness matrix.

    Returns an ``(n_motors, 4)`` array ``A`` with ``f = A @ [T, tau_x, tau_y, tau_z]`` (N).
    """
    x_m, y_m, spin = vehicle.motor_geometry()
    ratio_m = vehicle.torque_coeff_nm_s2 / vehicle.thrust_coeff_n_s2
    effectiveness = np.vstack([np.ones_like(x_m), -y_m, x_m, spin * ratio_m])
    return np.linalg.pinv(effectiveness)


def pack_plant(vehicle: VehicleParams, options: PlantOptions = PlantOptions()) -> np.ndarray:
    """The packed float64 parameter vector (layout ``P_*``) for the compiled kernels."""
    p = np.zeros(P_SIZE)
    p[P_MASS] = vehicle.mass_kg
    p[P_G] = GRAVITY_MPS2
    p[P_IX], p[P_IY], p[P_IZ] = vehicle.inertia_kg_m2
    p[P_JR] = vehicle.rotor_inertia_kg_m2
    p[P_KF] = vehicle.drag_coeff_n_s_m
    p[P_KT] = vehicle.thrust_coeff_n_s2
    p[P_KQ] = vehicle.torque_coeff_nm_s2
    p[P_TAU] = vehicle.motor_time_constant_s
    p[P_WMIN] = vehicle.rotor_speed_min_rad_s
    p[P_WMAX] = vehicle.rotor_speed_max_rad_s
    n = vehicle.n_motors
    p[P_NMOT] = n
    p[P_GROUND_D] = options.ground_down_m
    p[P_GROUND_ON] = 1.0 if options.ground else 0.0
    p[P_GE_R] = vehicle.rotor_radius_m if options.ground_effect else 0.0
    p[P_GE_H0] = ROTOR_HEIGHT_ON_GROUND_M
    x_m, y_m, spin = vehicle.motor_geometry()
    p[P_MX:P_MX + n] = x_m
    p[P_MY:P_MY + n] = y_m
    p[P_SPIN:P_SPIN + n] = spin
    alloc = np.zeros((MAX_MOTORS, 4))
    alloc[:n] = allocation_matrix(vehicle)
    p[P_ALLOC:P_ALLOC + 4 * MAX_MOTORS] = alloc.ravel()
    p[P_DAMP:P_DAMP + 3] = vehicle.rate_damping_per_s
    p[P_RDRAG] = vehicle.rotor_drag_n_per_rad_s_mps
    p[P_AERO_MOMENT] = (vehicle.rotor_hub_height_m * vehicle.rotor_drag_n_per_rad_s_mps
                        + vehicle.flapping_moment_nm_per_rad_s_mps)
    p[P_INFLOW] = vehicle.inflow_thrust_gain_per_mps
    p[P_AERO_ON] = 1.0 if (p[P_RDRAG] > 0.0 or p[P_AERO_MOMENT] > 0.0 or p[P_INFLOW] > 0.0) else 0.0
    return p


def initial_state(position_ned_m=(0.0, 0.0, 0.0), euler_rad=(0.0, 0.0, 0.0),
                  velocity_ned_mps=(0.0, 0.0, 0.0), rotor_speed_rad_s: float = 0.0) -> np.ndarray:
    """A packed state vector (layout ``S_*``)."""
    x = np.zeros(S_SIZE)
    x[S_PN:S_PN + 3] = position_ned_m
    x[S_VN:S_VN + 3] = velocity_ned_mps
    x[S_ROLL:S_ROLL + 3] = euler_rad
    x[S_W0:] = rotor_speed_rad_s
    return x


@njit(cache=True)
def ground_effect_factor(x, p):
    """Thrust multiplier near the ground (1 away from it)."""
    radius = p[P_GE_R]
    if radius <= 0.0:
        return 1.0
    height = p[P_GROUND_D] - x[S_PD] + p[P_GE_H0]
    if height <= 0.0:
        return GROUND_EFFECT_MAX
    ratio = radius / (4.0 * height)
    denom = 1.0 - ratio * ratio
    if denom <= 1.0 / GROUND_EFFECT_MAX:
        return GROUND_EFFECT_MAX
    return 1.0 / denom


@njit(cache=True)
def rotor_forces(x, ext, p, out):
    """Total thrust and body torques of the rotors: out = [T, tau_x, tau_y, tau_z, Omega_r]."""
    n = int(p[P_NMOT])
    kt = p[P_KT]
    kq = p[P_KQ]
    thrust = 0.0
    tx = 0.0
    ty = 0.0
    tz = 0.0
    omega_r = 0.0
    for i in range(n):
        w = x[S_W0 + i]
        f = kt * w * w
        thrust += f
        tx -= p[P_MY + i] * f
        ty += p[P_MX + i] * f
        tz += p[P_SPIN + i] * kq * w * w
        omega_r += p[P_SPIN + i] * w
    scale = ext[E_THRUST_SCALE]
    out[0] = thrust * scale * ground_effect_factor(x, p)
    out[1] = tx * scale
    out[2] = ty * scale
    out[3] = tz * scale
    out[4] = omega_r


@njit(cache=True)
def rotor_aero(x, ext, p, cphi, sphi, cth, sth, cpsi, spsi):
    """Rotor aerodynamics (module docstring): ``(F_n, F_e, F_d, M_x, M_y, inflow factor)``, the
    rotor-drag force NED (N), its moment plus the flapping moment about the body axes (N m) and
    the factor on rotor thrust and torques."""
    # air-relative velocity in body axes (R^T (v - w), ZYX Euler)
    rn = x[S_VN] - ext[E_WIND]
    re = x[S_VE] - ext[E_WIND + 1]
    rd = x[S_VD] - ext[E_WIND + 2]
    r11 = cth * cpsi
    r21 = cth * spsi
    r31 = -sth
    r12 = sphi * sth * cpsi - cphi * spsi
    r22 = sphi * sth * spsi + cphi * cpsi
    r32 = sphi * cth
    bx = r11 * rn + r21 * re + r31 * rd
    by = r12 * rn + r22 * re + r32 * rd
    bz = (cphi * sth * cpsi + sphi * spsi) * rn + (cphi * sth * spsi - sphi * cpsi) * re + cphi * cth * rd
    speed_sum = 0.0
    for i in range(int(p[P_NMOT])):
        speed_sum += abs(x[S_W0 + i])
    fx = -p[P_RDRAG] * speed_sum * bx
    fy = -p[P_RDRAG] * speed_sum * by
    factor = 1.0 + p[P_INFLOW] * bz
    if factor < 1.0 - INFLOW_FACTOR_LIMIT:
        factor = 1.0 - INFLOW_FACTOR_LIMIT
    elif factor > 1.0 + INFLOW_FACTOR_LIMIT:
        factor = 1.0 + INFLOW_FACTOR_LIMIT
    return (r11 * fx + r12 * fy, r21 * fx + r22 * fy, r31 * fx + r32 * fy,
            -p[P_AERO_MOMENT] * speed_sum * by, p[P_AERO_MOMENT] * speed_sum * bx, factor)


@njit(cache=True)
def derivative(x, wcmd, ext, p, dx, work):
    """dx = f(x) for the state layout ``S_*``; ``work`` is scratch of length >= 5."""
    rotor_forces(x, ext, p, work)
    m = p[P_MASS]
    g = p[P_G]
    kf = p[P_KF]
    phi = x[S_ROLL]
    theta = x[S_PITCH]
    psi = x[S_YAW]
    cphi = math.cos(phi)
    sphi = math.sin(phi)
    cth = math.cos(theta)
    sth = math.sin(theta)
    cpsi = math.cos(psi)
    spsi = math.sin(psi)
    re3_n = cphi * sth * cpsi + sphi * spsi
    re3_e = cphi * sth * spsi - sphi * cpsi
    re3_d = cphi * cth
    f_n = 0.0
    f_e = 0.0
    f_d = 0.0
    m_x = 0.0
    m_y = 0.0
    inflow = 1.0
    if p[P_AERO_ON] != 0.0:
        f_n, f_e, f_d, m_x, m_y, inflow = rotor_aero(x, ext, p, cphi, sphi, cth, sth, cpsi, spsi)
    thrust = work[0] * inflow
    dx[S_PN] = x[S_VN]
    dx[S_PE] = x[S_VE]
    dx[S_PD] = x[S_VD]
    dx[S_VN] = (-thrust * re3_n - kf * (x[S_VN] - ext[E_WIND]) + ext[E_FORCE] + f_n) / m
    dx[S_VE] = (-thrust * re3_e - kf * (x[S_VE] - ext[E_WIND + 1]) + ext[E_FORCE + 1] + f_e) / m
    dx[S_VD] = (-thrust * re3_d - kf * (x[S_VD] - ext[E_WIND + 2]) + ext[E_FORCE + 2] + f_d) / m + g
    ix = p[P_IX]
    iy = p[P_IY]
    iz = p[P_IZ]
    jr = p[P_JR]
    omega_r = work[4]
    dphi = x[S_ROLL_RATE]
    dth = x[S_PITCH_RATE]
    dpsi = x[S_YAW_RATE]
    dx[S_ROLL] = dphi
    dx[S_PITCH] = dth
    dx[S_YAW] = dpsi
    dx[S_ROLL_RATE] = (dth * dpsi * (iy - iz) + jr * dth * omega_r + work[1] * inflow + m_x - ext[E_TORQUE]
                       - p[P_DAMP] * ix * dphi) / ix
    dx[S_PITCH_RATE] = (dphi * dpsi * (iz - ix) - jr * dphi * omega_r + work[2] * inflow + m_y - ext[E_TORQUE + 1]
                        - p[P_DAMP + 1] * iy * dth) / iy
    dx[S_YAW_RATE] = (dphi * dth * (ix - iy) + work[3] * inflow - ext[E_TORQUE + 2] - p[P_DAMP + 2] * iz * dpsi) / iz
    tau = p[P_TAU]
    n = int(p[P_NMOT])
    for i in range(MAX_MOTORS):
        if i < n:
            dx[S_W0 + i] = (wcmd[i] - x[S_W0 + i]) / tau
        else:
            dx[S_W0 + i] = 0.0


@njit(cache=True)
def rk4_step(x, wcmd, ext, p, dt, scratch):
    """Advance ``x`` in place by ``dt`` seconds (classic RK4; ``scratch`` is (6, S_SIZE))."""
    k1 = scratch[0]
    k2 = scratch[1]
    k3 = scratch[2]
    k4 = scratch[3]
    xt = scratch[4]
    work = scratch[5]
    derivative(x, wcmd, ext, p, k1, work)
    for i in range(S_SIZE):
        xt[i] = x[i] + 0.5 * dt * k1[i]
    derivative(xt, wcmd, ext, p, k2, work)
    for i in range(S_SIZE):
        xt[i] = x[i] + 0.5 * dt * k2[i]
    derivative(xt, wcmd, ext, p, k3, work)
    for i in range(S_SIZE):
        xt[i] = x[i] + dt * k3[i]
    derivative(xt, wcmd, ext, p, k4, work)
    for i in range(S_SIZE):
        x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True)
def ground_contact(x, ext, p, work):
    """Apply the ground: returns 1.0 while resting on it, else 0.0 (``work`` scratch >= 5)."""
    if p[P_GROUND_ON] == 0.0 or x[S_PD] < p[P_GROUND_D]:
        return 0.0
    x[S_PD] = p[P_GROUND_D]
    if x[S_VD] > 0.0:
        x[S_VD] = 0.0
    rotor_forces(x, ext, p, work)
    lift = work[0] * math.cos(x[S_ROLL]) * math.cos(x[S_PITCH])
    if lift < p[P_MASS] * p[P_G]:
        x[S_VN] = 0.0
        x[S_VE] = 0.0
        x[S_VD] = 0.0
        x[S_ROLL] = 0.0
        x[S_PITCH] = 0.0
        x[S_ROLL_RATE] = 0.0
        x[S_PITCH_RATE] = 0.0
        x[S_YAW_RATE] = 0.0
        return 1.0
    return 0.0


@njit(cache=True)
def body_rates(x, out):
    """Body angular rates (p, q, r) in rad/s from the Euler rates (the paper's eq. 3)."""
    phi = x[S_ROLL]
    theta = x[S_PITCH]
    dphi = x[S_ROLL_RATE]
    dth = x[S_PITCH_RATE]
    dpsi = x[S_YAW_RATE]
    out[0] = dphi - math.sin(theta) * dpsi
    out[1] = math.cos(phi) * dth + math.cos(theta) * math.sin(phi) * dpsi
    out[2] = -math.sin(phi) * dth + math.cos(theta) * math.cos(phi) * dpsi


def neutral_input() -> np.ndarray:
    """An exogenous input with no wind, no disturbance and a thrust scale of 1."""
    ext = np.zeros(E_SIZE)
    ext[E_THRUST_SCALE] = 1.0
    return ext


def step(x: np.ndarray, rotor_cmd_rad_s: np.ndarray, ext: np.ndarray, packed: np.ndarray, dt_s: float) -> tuple[np.ndarray, bool]:
    """One plant step from Python: returns (new state, resting on the ground)."""
    new = np.array(x, dtype=np.float64, copy=True)
    scratch = np.zeros((6, S_SIZE))
    wcmd = np.zeros(MAX_MOTORS)
    wcmd[:len(rotor_cmd_rad_s)] = rotor_cmd_rad_s
    rk4_step(new, wcmd, ext, packed, dt_s, scratch)
    contact = ground_contact(new, ext, packed, scratch[5])
    return new, bool(contact)
