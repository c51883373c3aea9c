"""The navigation correction: how far the logged position is from the integral of the logged velocity.

ArduPilot's position controller acts on its navigation estimate (the EKF's position and velocity,
logged as PSCN/PSCE/PSCD P* / V*, 3.x NTUN / PSC, CTUN.Alt), and the estimate's position is not the
integral of its velocity: each GPS / height fusion corrects the position states by more than the
velocity's integral moves them (on ``andy8901``, a 4.7 LOITER climb, the logged position leaves the
integral of the logged velocity by 0.18 m north, 0.36 m east and 0.09 m down within 7 s). A simulated
vehicle's position *is* the integral of its velocity, and the replay's translational disturbance
is reconstructed from the derivative of the logged velocity, so the simulated velocity follows the
logged one while its position drifts from the logged position by that amount -- and its position
controller, seeing the drift as a position error, asks for a velocity the real one never asked for.
This module reconstructs, from the logged position and velocity only, per gap-free window and axis
(NED)

    c_p(t) = P(t) - (P(t0) + integral from t0 to t of V dt),

``P`` the position the replay's position targets are compared with (the same pairs), ``V`` the
velocity the reconstruction differentiates, ``t0`` the window start. In a full-mode log replay
every run's controller measures ``position_sim + c_p`` (what the navigation estimate would have
reported about the simulated vehicle; the attitude's counterpart is ``flightlog.replay.estimator``)
and the position fidelity compares that estimate with the logged position. ``c_p`` uses neither
the controller's outputs nor its targets.

On a log whose position is the integral of its velocity (a simulated log) ``c_p`` is ~0 (tested).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.replay.estimator import axis_summary, departure_from_integral
from flightlog.replay.recorded import Channel

AXES = ("north", "east", "down")

#: what a replay's documents say about the model
DESCRIPTION = ("navigation-correction model (full mode): each controller measures the simulated position plus "
               "c_p(t) = logged position - integral of the logged EKF velocity (from the logged position at each "
               "gap-free window start); position fidelity compares that estimate with the logged position")


@dataclass(frozen=True)
class PositionCorrection:
    """``c_p(t)`` of one window on a time grid.

    Attributes
    ----------
    time_s : (n,) array
        Seconds since boot (the window's simulation grid).
    ned_m : (n, 3) array
        North, east, down correction, m (0 at the window start).
    """

    time_s: np.ndarray
    ned_m: np.ndarray

    def summary(self) -> dict:
        """Per axis ``{rms_m, max_abs_m}``."""
        return axis_summary(self.ned_m, AXES, "m")


def position_correction(position_ned: np.ndarray, velocity: Channel, time_s: np.ndarray) -> PositionCorrection:
    """``c_p(t)`` on ``time_s`` (one gap-free window, increasing; module docstring).

    Parameters
    ----------
    position_ned : (n, 3) array
        The logged position on ``time_s``, NED, m.
    velocity : Channel
        The logged velocity NED (m/s, columns north, east, down).
    time_s : (n,) array
        The grid, s since boot; its first sample is the anchor ``t0``.
    """
    time_s = np.asarray(time_s, dtype=np.float64)
    position_ned = np.asarray(position_ned, dtype=np.float64)
    vel = np.column_stack([velocity.at(time_s, i) for i in range(3)])
    return PositionCorrection(time_s, departure_from_integral(position_ned, vel, time_s))
