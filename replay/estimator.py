"""The estimator correction: how far the logged attitude is from the integral of the logged gyro.

ArduPilot logs its estimator's attitude (ATT, from the EKF or DCM), not the integral of the body
rates it logs (RATE): the estimator pulls the attitude towards the accelerometer, the compass
and GPS. A simulated vehicle's attitude *is* the integral of its rates, so a self-replay cannot
follow the logged attitude, and its controller would not see what the real controller acted on
(the estimate). This module reconstructs, from the recorded attitude and body rates only, per
gap-free window and axis

    c(t) = ATT(t) - (ATT(t0) + integral from t0 to t of E(ATT) omega_RATE dt),

with ``E`` the body-rate-to-Euler-rate map at the recorded roll and pitch and ``t0`` the window
start (windows never span a logging gap, so the integral is re-anchored after every gap). In a
log replay every run's controller measures ``attitude_sim + c`` (what the flight controller's
estimator would have reported about the simulated vehicle) and the replay's fidelity compares
that estimate with ATT. ``c`` uses neither the controller's outputs nor its targets.

On a log whose attitude is the integral of its rates (a simulated log with ideal sensors,
finely sampled) ``c`` is ~0 (tested).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightlog.replay.reconstruct import euler_rates
from flightlog.replay.recorded import RecordedSignals

AXES = ("roll", "pitch", "yaw")

#: what a replay's documents say about the model
DESCRIPTION = ("estimator-correction model: each controller measures the simulated attitude plus "
               "c(t) = ATT - integral of the RATE body rates (as Euler rates, from ATT at each gap-free "
               "window start); attitude fidelity compares that estimate with ATT")


def departure_from_integral(values: np.ndarray, rates: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """``values - (values[0] + trapezoid integral of rates from time_s[0])``, (n, k): how far a
    logged estimate leaves the integral of its own logged rate over one window."""
    steps = np.diff(time_s)[:, None] * 0.5 * (rates[1:] + rates[:-1])
    return values - (values[0] + np.concatenate([np.zeros((1, values.shape[1])), np.cumsum(steps, axis=0)]))


def axis_summary(values: np.ndarray, axes, unit: str) -> dict:
    """Per axis ``{rms_<unit>, max_abs_<unit>}`` of (n, k) ``values`` (0 when empty)."""
    return {axis: {f"rms_{unit}": float(math.sqrt(np.mean(values[:, i] ** 2))) if len(values) else 0.0,
                   f"max_abs_{unit}": float(np.max(np.abs(values[:, i]))) if len(values) else 0.0}
            for i, axis in enumerate(axes)}


@dataclass(frozen=True)
class EstimatorCorrection:
    """``c(t)`` of one window on a time grid.

    Attributes
    ----------
    time_s : (n,) array
        Seconds since boot (the window's simulation grid).
    euler_rad : (n, 3) array
        Roll, pitch, yaw correction, rad (0 at the window start).
    """

    time_s: np.ndarray
    euler_rad: np.ndarray

    def summary(self) -> dict:
        """Per axis ``{rms_deg, max_abs_deg}``."""
        return axis_summary(np.degrees(self.euler_rad), AXES, "deg")


def estimator_correction(rec: RecordedSignals, time_s: np.ndarray) -> EstimatorCorrection:
    """``c(t)`` on ``time_s`` (one gap-free window, increasing; module docstring).

    Parameters
    ----------
    rec : RecordedSignals
        Needs ``attitude`` (rad, yaw unwrapped) and ``rates`` (body, rad/s).
    time_s : (n,) array
        The grid, s since boot; its first sample is the anchor ``t0``.
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    euler = np.column_stack([rec.attitude.at(time_s, i) for i in range(3)])
    body = np.column_stack([rec.rates.at(time_s, i) for i in range(3)])
    return EstimatorCorrection(time_s, departure_from_integral(euler, euler_rates(euler[:, 0], euler[:, 1], body),
                                                                 time_s))
