"""Rotor aerodynamics of a multirotor: the physics behind the plant's aerodynamic terms and the
proximity and inflow disturbances, as small pure functions (SI units).

* **Induced velocity** at hover from momentum theory: ``v_i = sqrt(T_i / (2 rho A))``.
* **Axial inflow**: the linearisation of blade-element momentum theory about hover at fixed
  rotor speed and pitch (uniform inflow, Leishman, *Principles of Helicopter Aerodynamics*,
  ch. 3): ``dT / T = -(sigma a / 16) / (v_i (lambda_i + sigma a / 16)) dV`` for an axial
  velocity ``dV`` through the rotor (climb positive); ``sigma`` solidity, ``a`` lift-curve slope,
  ``lambda_i = v_i / (Omega R)``. The plant uses it as ``k_in``
  (``VehicleParams.inflow_thrust_gain_per_mps``); a gust that differs between rotors turns it
  into a torque.
* **Rotor drag** (H-force) ``-k_h w_i v_inplane`` per rotor and the **blade-flapping** moment
  (Mahony, Kumar & Corke, "Multirotor aerial vehicles", IEEE RAM 2012; Hoffmann et al., AIAA GNC
  2007; the lumped form RotorPy uses, Folk et al. 2023): :func:`rotor_drag_coefficient` sets
  ``k_h`` from a drag per unit mass at hover rotor speed.
* **Ground effect** (Cheeseman & Bennett 1955): ``T_IGE / T = 1 / (1 - (R / 4 z)^2)`` at a rotor
  height ``z`` above the ground.
* **Ceiling effect**: the same image-rotor form with the distance to the ceiling, ``1 / (1 - (R /
  4 d)^2)`` -- the ceiling blocks the inflow instead of the outflow, and measurements on small
  rotors (e.g. Conyers, Rutherford & Valavanis 2019, "An empirical evaluation of ground effect,
  ceiling effect and wall effect for small-scale rotorcraft") find a thrust gain of this size
  beyond about one radius and a stronger one closer; treated here as an approximation.
* **Wall effect**: no thrust change, a suction towards the wall
  ``F = c_w T (R / d)^2`` (d the distance from the rotor tips' plane to the wall; an engineering
  form with the suction that the same measurements show falling off within a few diameters).

The gain functions are capped (:data:`PROXIMITY_GAIN_MAX`) where the formulas diverge.
"""

from __future__ import annotations

import math

import numpy as np

from flightlog.replay.vehicle import GRAVITY_MPS2, VehicleParams

#: sea-level air density, kg/m^3
AIR_DENSITY_KG_M3 = 1.225
#: blade solidity and lift-curve slope (1/rad) of a typical two-blade multirotor propeller
BLADE_SOLIDITY = 0.08
LIFT_CURVE_SLOPE_PER_RAD = 5.7
#: ground / ceiling gains are capped at this factor
PROXIMITY_GAIN_MAX = 1.3
#: wall-suction coefficient c_w (fraction of thrust at one rotor radius from the wall)
WALL_SUCTION_COEFF = 0.05


def rotor_disk_area_m2(vehicle: VehicleParams) -> float:
    """Disk area of one rotor, m^2."""
    return math.pi * vehicle.rotor_radius_m**2


def hover_induced_velocity_mps(vehicle: VehicleParams, rho_kg_m3: float = AIR_DENSITY_KG_M3) -> float:
    """Momentum-theory induced velocity of one rotor at hover, m/s."""
    thrust = vehicle.weight_n / vehicle.n_motors
    return math.sqrt(thrust / (2.0 * rho_kg_m3 * rotor_disk_area_m2(vehicle)))


def inflow_thrust_gain_per_mps(vehicle: VehicleParams, *, solidity: float = BLADE_SOLIDITY,
                               lift_slope_per_rad: float = LIFT_CURVE_SLOPE_PER_RAD,
                               rho_kg_m3: float = AIR_DENSITY_KG_M3) -> float:
    """``k_in = (sigma a / 16) / (v_i (lambda_i + sigma a / 16))`` at hover, 1/(m/s) (module docstring)."""
    v_i = hover_induced_velocity_mps(vehicle, rho_kg_m3)
    tip_speed = vehicle.hover_rotor_speed_rad_s * vehicle.rotor_radius_m
    term = solidity * lift_slope_per_rad / 16.0
    return term / (v_i * (v_i / tip_speed + term))


def rotor_drag_coefficient(vehicle: VehicleParams, drag_per_mass_per_s: float) -> float:
    """``k_h`` (N / ((rad/s) (m/s))) that gives an in-plane drag of ``drag_per_mass_per_s`` (m/s^2
    per m/s of airspeed) with every rotor at hover speed."""
    return drag_per_mass_per_s * vehicle.mass_kg / (vehicle.n_motors * vehicle.hover_rotor_speed_rad_s)


def hover_rotor_thrust_n(vehicle: VehicleParams) -> float:
    """Thrust of one rotor at hover, N."""
    return vehicle.mass_kg * GRAVITY_MPS2 / vehicle.n_motors


def image_rotor_gain(distance_m, radius_m: float) -> np.ndarray:
    """``1 / (1 - (R / 4 d)^2)``, capped at :data:`PROXIMITY_GAIN_MAX` (ground and ceiling)."""
    d = np.asarray(distance_m, dtype=np.float64)
    ratio = radius_m / (4.0 * np.maximum(d, 1e-9))
    denom = 1.0 - ratio * ratio
    return np.where(denom > 1.0 / PROXIMITY_GAIN_MAX, 1.0 / np.maximum(denom, 1e-9), PROXIMITY_GAIN_MAX)


def wall_suction_fraction(distance_m, radius_m: float, coeff: float = WALL_SUCTION_COEFF) -> np.ndarray:
    """Suction towards a wall as a fraction of the thrust, ``c_w (R / d)^2`` (capped at ``c_w``)."""
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), radius_m)
    return coeff * (radius_m / d) ** 2


def gradient_torque_gains(vehicle: VehicleParams) -> np.ndarray:
    """Body torque (N m) per unit gust gradient (1/s) for roll, pitch and yaw, at hover.

    A rotor at ``(x_i, y_i)`` sees the vertical gust ``w0 + x_i dw/dx + y_i dw/dy`` and the lateral
    ``v0 + x_i dv/dx``; with ``dT_i = -k_in T_h w_i`` (``w`` down through the rotor) and the
    rotor drag ``k_h w_h v_i`` pushing each rotor along with the air: ``tau_x = k_in T_h sum(y_i^2)
    dw/dy``, ``tau_y = -k_in T_h sum(x_i^2) dw/dx``, ``tau_z = k_h w_h sum(x_i^2) dv/dx``. With the
    Dryden rates (p_g = dw/dy, q_g = dw/dx, r_g = -dv/dx) the torques are ``gains * (p_g, -q_g,
    -r_g)``.
    """
    x_m, y_m, _ = vehicle.motor_geometry()
    thrust = hover_rotor_thrust_n(vehicle)
    k_in = vehicle.inflow_thrust_gain_per_mps
    k_h = vehicle.rotor_drag_n_per_rad_s_mps * vehicle.hover_rotor_speed_rad_s
    return np.array([k_in * thrust * float(np.sum(y_m**2)), k_in * thrust * float(np.sum(x_m**2)),
                     k_h * float(np.sum(x_m**2))])


def span_m(vehicle: VehicleParams) -> float:
    """Rotor tip to rotor tip, m."""
    return 2.0 * (vehicle.arm_length_m + vehicle.rotor_radius_m)


#: the axial-inflow thrust factor is limited to 1 -+ this (the plant's ``INFLOW_FACTOR_LIMIT``)
INFLOW_FACTOR_LIMIT = 0.3


def rotor_aero_terms(vehicle: VehicleParams, euler_rad: np.ndarray, air_velocity_ned_mps: np.ndarray,
                     rotor_thrust_n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The plant's rotor aerodynamics for a recorded flight, vectorised over samples.

    The same model as ``flightlog.replay.plant.rotor_aero`` (rotor drag, its moment plus the
    blade-flapping moment, axial inflow) with the sum of rotor speeds taken from the rotor
    thrust, all rotors equal: ``S = sqrt(n T / k_T)``. The disturbance reconstruction subtracts
    these terms so that a replay on a plant that has them does not count them twice.

    Parameters
    ----------
    vehicle : VehicleParams
    euler_rad : (n, 3) array
        Roll, pitch, yaw, rad.
    air_velocity_ned_mps : (n, 3) array
        Velocity relative to the air, NED, m/s (the ground velocity when the wind is unknown).
    rotor_thrust_n : (n,) array
        ``k_T sum(w_i^2)``, the rotors' thrust before the inflow factor, N.

    Returns
    -------
    force_ned_n : (n, 3) array
        Rotor drag, NED, N.
    moment_body_nm : (n, 3) array
        Drag moment plus flapping moment about the body axes, N m (yaw 0).
    thrust_factor : (n,) array
        The inflow factor on rotor thrust and torques (1 -+ :data:`INFLOW_FACTOR_LIMIT`).
    """
    euler = np.asarray(euler_rad, dtype=np.float64)
    vel = np.asarray(air_velocity_ned_mps, dtype=np.float64)
    n = len(euler)
    cphi, sphi = np.cos(euler[:, 0]), np.sin(euler[:, 0])
    cth, sth = np.cos(euler[:, 1]), np.sin(euler[:, 1])
    cpsi, spsi = np.cos(euler[:, 2]), np.sin(euler[:, 2])
    rot = np.empty((n, 3, 3))  # body -> NED, ZYX Euler
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 0, 2] = cth * cpsi, sphi * sth * cpsi - cphi * spsi, cphi * sth * cpsi + sphi * spsi
    rot[:, 1, 0], rot[:, 1, 1], rot[:, 1, 2] = cth * spsi, sphi * sth * spsi + cphi * cpsi, cphi * sth * spsi - sphi * cpsi
    rot[:, 2, 0], rot[:, 2, 1], rot[:, 2, 2] = -sth, sphi * cth, cphi * cth
    body = np.einsum("nji,nj->ni", rot, vel)
    speed_sum = np.sqrt(vehicle.n_motors * np.maximum(np.asarray(rotor_thrust_n, dtype=np.float64), 0.0)
                        / vehicle.thrust_coeff_n_s2)
    k_h = vehicle.rotor_drag_n_per_rad_s_mps
    k_m = vehicle.rotor_hub_height_m * k_h + vehicle.flapping_moment_nm_per_rad_s_mps
    drag_body = np.column_stack([-k_h * speed_sum * body[:, 0], -k_h * speed_sum * body[:, 1], np.zeros(n)])
    force = np.einsum("nij,nj->ni", rot, drag_body)
    moment = np.column_stack([-k_m * speed_sum * body[:, 1], k_m * speed_sum * body[:, 0], np.zeros(n)])
    factor = np.clip(1.0 + vehicle.inflow_thrust_gain_per_mps * body[:, 2],
                     1.0 - INFLOW_FACTOR_LIMIT, 1.0 + INFLOW_FACTOR_LIMIT)
    return force, moment, factor
