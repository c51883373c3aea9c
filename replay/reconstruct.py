"""The disturbance a recorded flight flew through, reconstructed from its own signals (DESIGN.md 6).

Per rotational axis (the plant's Euler-angle form, ``q'' = f(q, q') - a q' + B u + d``)::

    d(t) = q''_rec - f(q, q')_rec + a q'_rec - B lag(u_rec)

with ``q'`` the Euler rates from the logged body rates (RATE R/P/Y) at the logged attitude (ATT),
``q''`` their derivative, ``u_rec`` the logged rate-controller outputs (RATE ROut/POut/YOut,
normalised), ``B`` the identified effectiveness, ``a`` the vehicle's rate damping and ``lag``
the motor lag. ``B lag(u_rec)`` (and the thrust below) is what the simulated vehicle's rotors make
of the recorded outputs and throttle (:func:`rotor_accelerations`: the plant's mixer, motor limits
and rotor-speed lag, plus the rotors' gyroscopic torque), so the plant driven by the recorded
efforts through ``d`` reproduces the recorded rates up to sampling (with ``d`` applied at every
simulation step, as the self-replay does: ``flightlog.replay.diagnosis`` measures it). Per translational
axis (NED)::

    D(t) = a_rec - (g e3 - T(u_thr, rec) / m  R e3 - K_f / m  v_rec),   T / m = g lag(u_thr) / u_hover

with ``a_rec`` the derivative of the EKF velocity, ``u_thr`` the logged motor throttle and
``K_f`` the simulated vehicle's drag (0 for an identified vehicle: its drag is part of ``D``). All
signals are interpolated onto a :data:`GRID_HZ` grid *inside one gap-free span* (no
differentiation or interpolation across a logging gap) and smoothed there with a zero-phase
Gaussian of :data:`SMOOTH_SAMPLES` logged sample intervals, the same filter for every term, so
what the disturbance leaves out is what the log could not resolve.

Every replay of that window flies through ``d`` and ``D``
(:class:`ReconstructedDisturbance`, a :class:`~flightlog.replay.disturbances.Disturbance`):
``torque = -I d`` and ``force = m D`` on the simulated vehicle (whose ``I`` and ``m`` realise the
identified accelerations).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from scipy.ndimage import gaussian_filter1d

from flightlog.jit import njit
from flightlog.replay.aero import rotor_aero_terms
from flightlog.replay.controllers.base import torque_per_unit_output
from flightlog.replay.disturbances import DisturbanceContext, DisturbanceSeries
from flightlog.replay.identify import AXES
from flightlog.replay.mixer import mix
from flightlog.replay.plant import (
    E_SIZE, E_THRUST_SCALE, P_NMOT, P_TAU, PlantOptions, S_SIZE, S_W0, pack_plant, rotor_forces,
)
from flightlog.replay.recorded import Channel, RecordedSignals
from flightlog.replay.vehicle import GRAVITY_MPS2, VehicleParams

#: reconstruction grid, Hz (the simulation samples disturbances at 100 Hz)
GRID_HZ = 100.0
#: smoothing: Gaussian sigma in logged sample intervals
SMOOTH_SAMPLES = 0.0


@dataclass(frozen=True)
class Reconstruction:
    """The disturbance of one gap-free window.

    Attributes
    ----------
    time_s : (n,) array
        Grid, s since boot.
    angular_accel_rad_s2 : (n, 3) array
        ``d`` per Euler axis (roll, pitch, yaw).
    linear_accel_mps2 : (n, 3) array or None
        ``D`` per NED axis; None without velocity or throttle (attitude replay).
    sources : dict
        Which log fields fed each term.
    """

    time_s: np.ndarray
    angular_accel_rad_s2: np.ndarray
    linear_accel_mps2: np.ndarray | None
    sources: dict = field(default_factory=dict)

    @property
    def window_s(self) -> tuple[float, float]:
        return float(self.time_s[0]), float(self.time_s[-1])

    def summary(self) -> dict:
        """Per axis ``{rms, mean, p95_abs, unit}``: ``d`` in deg/s^2, ``D`` in m/s^2."""
        out = {}
        for i, axis in enumerate(AXES):
            out[axis] = _stats(np.degrees(self.angular_accel_rad_s2[:, i]), "deg/s^2")
        if self.linear_accel_mps2 is not None:
            for i, axis in enumerate(("north", "east", "down")):
                out[axis] = _stats(self.linear_accel_mps2[:, i], "m/s^2")
        return out

    def disturbance(self, vehicle: VehicleParams) -> "ReconstructedDisturbance":
        """The disturbance model that applies this reconstruction to ``vehicle``."""
        return ReconstructedDisturbance(self, vehicle.inertia_kg_m2, vehicle.mass_kg)


def _stats(values: np.ndarray, unit: str) -> dict:
    return {"rms": float(np.sqrt(np.mean(values ** 2))), "mean": float(np.mean(values)),
            "p95_abs": float(np.percentile(np.abs(values), 95)), "unit": unit}


@dataclass(frozen=True)
class ReconstructedDisturbance:
    """A :class:`Reconstruction` as plant inputs: ``torque = -I d``, ``force = m D`` (zero
    outside the reconstructed window)."""

    kind: ClassVar[str] = "reconstructed"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    reconstruction: Reconstruction
    inertia_kg_m2: tuple[float, float, float]
    mass_kg: float

    def sample(self, time_s: np.ndarray, rng: np.random.Generator,
               context: DisturbanceContext = DisturbanceContext()) -> DisturbanceSeries:
        rec = self.reconstruction
        series = DisturbanceSeries.zeros(len(time_s))
        inertia = np.asarray(self.inertia_kg_m2)
        for i in range(3):
            series.torque_nm[:, i] = -inertia[i] * np.interp(time_s, rec.time_s, rec.angular_accel_rad_s2[:, i],
                                                               left=0.0, right=0.0)
            if rec.linear_accel_mps2 is not None:
                series.force_ned_n[:, i] = self.mass_kg * np.interp(time_s, rec.time_s, rec.linear_accel_mps2[:, i],
                                                                    left=0.0, right=0.0)
        return series

    def describe(self) -> dict:
        return {"kind": self.kind, "window_s": list(self.reconstruction.window_s),
                "translational": self.reconstruction.linear_accel_mps2 is not None}


def _smooth_on(grid: np.ndarray, channel: Channel, column: int, sigma_s: float) -> np.ndarray:
    values = np.interp(grid, channel.time_s, channel.values[:, column])
    return gaussian_filter1d(values, sigma_s * GRID_HZ, mode="nearest") if sigma_s > 0 else values


def _sigma_s(channel: Channel) -> float:
    return SMOOTH_SAMPLES / channel.rate_hz if math.isfinite(channel.rate_hz) and channel.rate_hz > 0 else 0.1


def euler_rates(roll: np.ndarray, pitch: np.ndarray, body: np.ndarray) -> np.ndarray:
    """Euler-angle rates (n, 3) from body rates (n, 3) at the given roll and pitch (rad)."""
    sp, cp = np.sin(roll), np.cos(roll)
    tt, ct = np.tan(pitch), np.cos(pitch)
    p, q, r = body[:, 0], body[:, 1], body[:, 2]
    return np.column_stack([p + sp * tt * q + cp * tt * r, cp * q - sp * r, (sp * q + cp * r) / ct])


def coupling(euler_rate: np.ndarray, inertia: tuple[float, float, float]) -> np.ndarray:
    """The plant's inertia-product terms ``f_q`` (rad/s^2) for Euler rates (n, 3); rotor
    gyroscopic terms are left out (the identified plant has no rotor inertia)."""
    ix, iy, iz = inertia
    dphi, dth, dpsi = euler_rate[:, 0], euler_rate[:, 1], euler_rate[:, 2]
    return np.column_stack([dth * dpsi * (iy - iz) / ix, dphi * dpsi * (iz - ix) / iy, dphi * dth * (ix - iy) / iz])


#: rotor-lag sub-steps per reconstruction grid step (the plant runs at 400 Hz)
ROTOR_SUBSTEPS = 4


@njit(cache=True)
def _rotor_response(plant, thrust_n, torque_nm, dt, out):
    """The plant's rotors driven by demanded thrust (n,) and torques (n, 3), linear between grid
    points: mixer, then each rotor's first-order speed lag (:data:`ROTOR_SUBSTEPS` exact steps per
    grid step), starting in steady state. ``out`` (n, 5) receives, at each grid time, thrust (N),
    body torques (N m) and the signed rotor speed sum (rad/s)."""
    n_mot = int(plant[P_NMOT])
    x = np.zeros(S_SIZE)
    wcmd = np.zeros(S_SIZE - S_W0)
    work = np.zeros(2 * (S_SIZE - S_W0))
    ext = np.zeros(E_SIZE)
    ext[E_THRUST_SCALE] = 1.0
    forces = np.zeros(5)
    h = dt / ROTOR_SUBSTEPS
    keep = math.exp(-h / plant[P_TAU]) if plant[P_TAU] > 0.0 else 0.0
    mix(thrust_n[0], torque_nm[0, 0], torque_nm[0, 1], torque_nm[0, 2], plant, wcmd, work)
    for i in range(n_mot):
        x[S_W0 + i] = wcmd[i]
    n = thrust_n.shape[0]
    for k in range(n):
        rotor_forces(x, ext, plant, forces)
        for j in range(5):
            out[k, j] = forces[j]
        if k == n - 1:
            break
        for sub in range(ROTOR_SUBSTEPS):
            a = sub / ROTOR_SUBSTEPS
            mix((1.0 - a) * thrust_n[k] + a * thrust_n[k + 1],
                (1.0 - a) * torque_nm[k, 0] + a * torque_nm[k + 1, 0],
                (1.0 - a) * torque_nm[k, 1] + a * torque_nm[k + 1, 1],
                (1.0 - a) * torque_nm[k, 2] + a * torque_nm[k + 1, 2], plant, wcmd, work)
            for i in range(n_mot):
                x[S_W0 + i] = wcmd[i] + (x[S_W0 + i] - wcmd[i]) * keep


def rotor_accelerations(vehicle: VehicleParams, dt_s: float, outputs: np.ndarray, throttle: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the simulated vehicle's rotors make of recorded efforts -- the same mixer, motor
    limits and rotor lag the closed-loop plant applies, so the reconstruction inverts the plant
    that is simulated.

    Parameters
    ----------
    vehicle : VehicleParams
    dt_s : float
        Grid step, s.
    outputs : (n, 3) array
        Normalised roll, pitch, yaw outputs.
    throttle : (n,) array
        0..1 of maximum thrust.

    Returns
    -------
    angular_accel_rad_s2 : (n, 3) array
        Rotor torques over the inertia, per axis.
    thrust_per_mass_mps2 : (n,) array
    rotor_speed_sum_rad_s : (n,) array
        Signed sum of the rotor speeds (for the gyroscopic torque).
    """
    plant = pack_plant(vehicle, PlantOptions(ground=False))
    out = np.zeros((len(throttle), 5))
    torque = np.ascontiguousarray(outputs * torque_per_unit_output(vehicle))
    _rotor_response(plant, np.ascontiguousarray(throttle * vehicle.max_thrust_n, dtype=np.float64), torque,
                    float(dt_s), out)
    return out[:, 1:4] / np.asarray(vehicle.inertia_kg_m2), out[:, 0] / vehicle.mass_kg, out[:, 4]


def reconstruct(rec: RecordedSignals, window_s: tuple[float, float], vehicle: VehicleParams,
                effectiveness_rad_s2: tuple[float, float, float], hover_throttle: float,
                translational: bool = True, attitude_correction: tuple[np.ndarray, np.ndarray] | None = None,
                unstabilized: tuple[np.ndarray, np.ndarray] | None = None) -> Reconstruction:
    """Reconstruct ``d`` (and ``D`` when ``translational``) over one gap-free window.

    Parameters
    ----------
    rec : RecordedSignals
        Needs attitude, rates and rate outputs (and velocity and throttle for ``D``).
    window_s : (start, end)
        A span with no logging gap in the signals used, s since boot.
    vehicle : VehicleParams
        The simulated vehicle (inertia for the coupling terms, motor time constant).
    effectiveness_rad_s2 : 3 floats
        ``B`` per axis.
    hover_throttle : float
        Throttle that carries the weight.
    attitude_correction : (time_s, (n, 3) rad), optional
        The estimator correction (``flightlog.replay.estimator``): ``D``'s thrust direction is then
        that of the vehicle's attitude under that model, ATT less the correction.
    unstabilized : (time_s, bool mask), optional
        Where the motors did not stabilize (ArduPilot's throttle cut): the logged rate outputs
        reached no motor there and are taken as zero.
    """
    if rec.attitude is None or rec.rates is None or rec.rate_outputs is None:
        raise ValueError("the rotational disturbance needs ATT attitude and RATE rates and outputs")
    start, end = window_s
    grid = start + np.arange(int(math.floor((end - start) * GRID_HZ)) + 1) / GRID_HZ
    sigma_att = _sigma_s(rec.attitude)
    sigma_rate = _sigma_s(rec.rates)
    roll = _smooth_on(grid, rec.attitude, 0, sigma_att)
    pitch = _smooth_on(grid, rec.attitude, 1, sigma_att)
    body = np.column_stack([_smooth_on(grid, rec.rates, i, sigma_rate) for i in range(3)])
    rates = euler_rates(roll, pitch, body)
    accel = np.gradient(rates, grid, axis=0)
    dt = 1.0 / GRID_HZ
    sigma_out = _sigma_s(rec.rate_outputs)
    u_rec = np.column_stack([_smooth_on(grid, rec.rate_outputs, i, sigma_out) for i in range(3)])
    if unstabilized is not None:
        t_u, mask = unstabilized
        u_rec[np.interp(grid, t_u, mask.astype(np.float64)) > 0.5] = 0.0
    thr_rec = (_smooth_on(grid, rec.throttle, 0, _sigma_s(rec.throttle)) if rec.throttle is not None
               else np.full(len(grid), hover_throttle))
    rotor_acc, thrust_per_mass, omega_r = rotor_accelerations(vehicle, dt, u_rec, np.clip(thr_rec, 0.0, 1.0))
    # the effectiveness and hover throttle asked for, where they differ from the vehicle's own
    inertia = np.asarray(vehicle.inertia_kg_m2)
    own_b = torque_per_unit_output(vehicle) / inertia
    rotor_acc = rotor_acc * np.asarray(effectiveness_rad_s2) / own_b
    thrust_per_mass = thrust_per_mass * (GRAVITY_MPS2 / hover_throttle) / (vehicle.max_thrust_n / vehicle.mass_kg)
    gyro = vehicle.rotor_inertia_kg_m2 * omega_r[:, None] * np.column_stack(
        [rates[:, 1] / inertia[0], -rates[:, 0] / inertia[1], np.zeros(len(grid))])
    sources = {"attitude": rec.attitude.source, "rates": rec.rates.source, "outputs": rec.rate_outputs.source}
    linear = None
    aero_moment = np.zeros_like(rates)
    aero_factor = np.ones(len(grid))
    if rec.velocity is not None and rec.throttle is not None:
        sigma_v = _sigma_s(rec.velocity)
        vel = np.column_stack([_smooth_on(grid, rec.velocity, i, sigma_v) for i in range(3)])
        yaw = _smooth_on(grid, rec.attitude, 2, sigma_att)
        if attitude_correction is not None:
            t_c, c = attitude_correction
            roll, pitch, yaw = (a - np.interp(grid, t_c, c[:, i]) for i, a in enumerate((roll, pitch, yaw)))
        thrust = thrust_per_mass
        if _has_rotor_aero(vehicle):
            # the plant's rotor aerodynamics on the recorded motion (wind unknown: it stays in d and D)
            aero_force, aero_moment, aero_factor = rotor_aero_terms(
                vehicle, np.column_stack([roll, pitch, yaw]), vel, thrust * vehicle.mass_kg)
        if translational:
            acc = np.gradient(vel, grid, axis=0)
            re3 = np.column_stack([np.cos(roll) * np.sin(pitch) * np.cos(yaw) + np.sin(roll) * np.sin(yaw),
                                   np.cos(roll) * np.sin(pitch) * np.sin(yaw) - np.sin(roll) * np.cos(yaw),
                                   np.cos(roll) * np.cos(pitch)])
            model = -(thrust * aero_factor)[:, None] * re3 - vel * (vehicle.drag_coeff_n_s_m / vehicle.mass_kg)
            if _has_rotor_aero(vehicle):
                model += aero_force / vehicle.mass_kg
            model[:, 2] += GRAVITY_MPS2
            linear = acc - model
            sources.update({"velocity": rec.velocity.source, "throttle": rec.throttle.source})
    d = (accel - coupling(rates, vehicle.inertia_kg_m2) - gyro - rotor_acc * aero_factor[:, None]
         - aero_moment / inertia + rates * np.asarray(vehicle.rate_damping_per_s))
    return Reconstruction(grid, d, linear, sources)


def _has_rotor_aero(vehicle: VehicleParams) -> bool:
    return (vehicle.rotor_drag_n_per_rad_s_mps > 0 or vehicle.flapping_moment_nm_per_rad_s_mps > 0
            or vehicle.inflow_thrust_gain_per_mps > 0)
