"""The controller interface: a typed Protocol plus the packed layouts its kernel uses.

Every controller takes a *measurement* (the plant state plus the measured NED acceleration)
and a *reference* (position/velocity/acceleration targets, yaw, or attitude + throttle,
and a mode saying which loops are closed), and returns thrust and body torques for the
mixer plus what the log needs (desired angles and rates, velocity/acceleration targets).

Layouts (all float64 arrays):

* measurement ``M_*``: the plant state ``flightlog.replay.plant.S_*`` followed by the acceleration
  NED ``M_ACC..M_ACC+2`` (m/s^2, kinematic, no gravity).
* reference ``R_*``: position NED (m), velocity NED (m/s), acceleration NED (m/s^2),
  yaw, roll, pitch (rad), throttle (0..1 of maximum thrust), mode (``MODE_*``), and the
  Euler-angle rates of the attitude target (rad/s; feed-forward for controllers that use it).
* output ``O_*``: thrust (N), torques (N m), desired Euler angles (rad), desired body rates
  (rad/s), target velocity NED (m/s), target acceleration NED (m/s^2), throttle (0..1),
  the adaptive disturbance estimate (rad/s^2), normalised roll/pitch/yaw outputs (-1..1).

A Python controller class implements :class:`Controller` (``reset`` / ``step``) and exposes
``kernel_id`` and ``packed_gains()`` so ``flightlog.replay.simulate`` can run the same kernel inside
one compiled loop. Both paths give the same numbers (tests check it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np

from flightlog.jit import njit

from flightlog.replay.kernels import PID_INTEG, PID_SLOTS, clamp, wrap_pi, zero
from flightlog.replay.plant import S_ROLL, S_SIZE, S_VD, S_VE, S_VN
from flightlog.replay.vehicle import VehicleParams

# measurement
M_ACC = S_SIZE
M_SIZE = S_SIZE + 3

# reference
R_PN, R_PE, R_PD, R_VN, R_VE, R_VD, R_AN, R_AE, R_AD = range(9)
R_YAW, R_ROLL, R_PITCH, R_THROTTLE, R_MODE = range(9, 14)
#: R_THROTTLE below zero: the pilot's throttle is at zero in a mode that then stops stabilizing
#: (ArduPilot 3.x STABILIZE / ACRO ``throttle_zero``); the motors get zero throttle and no
#: attitude control (controllers clamp the throttle to 0; ``as_flown`` also relaxes its rate loop)
THROTTLE_CUT = -1.0
#: Euler-angle rates of the attitude target (feed-forward), rad/s
R_ROLL_RATE, R_PITCH_RATE, R_YAW_RATE = range(14, 17)
R_SIZE = 17

#: every loop closed: position/altitude targets drive the attitude loop
MODE_POSITION = 0
#: attitude setpoints (R_ROLL, R_PITCH, R_YAW) and throttle (R_THROTTLE) drive the attitude loop
MODE_ATTITUDE = 1
#: attitude setpoints for roll/pitch, yaw, and the altitude loop on R_PD
MODE_ALTITUDE = 2
#: disarmed: no thrust, controller state reset
MODE_IDLE = 3

# output
O_THRUST, O_TAU_X, O_TAU_Y, O_TAU_Z = range(4)
O_ROLL_D, O_PITCH_D, O_YAW_D = range(4, 7)
O_RATE_P_D, O_RATE_Q_D, O_RATE_R_D = range(7, 10)
O_VN_T, O_VE_T, O_VD_T = range(10, 13)
O_AN_T, O_AE_T, O_AD_T = range(13, 16)
O_THROTTLE = 16
O_DHAT = 17  # 3 values
O_OUT_ROLL, O_OUT_PITCH, O_OUT_YAW = range(20, 23)
O_SIZE = 24

#: length of every controller's memory array
MEM_SIZE = 40

#: kernel ids used by the compiled loop
KERNEL_HYBRID_ABS = 0
KERNEL_CASCADE_PID = 1
KERNEL_AS_FLOWN = 2


@dataclass(frozen=True)
class ControlOutput:
    """What one controller step returns (Python path).

    Attributes
    ----------
    thrust_n : float
        Total thrust demanded, N.
    torque_nm : numpy.ndarray
        Body torques (roll, pitch, yaw) demanded, N m.
    values : numpy.ndarray
        The full output array (layout ``O_*``), for logging.
    """

    thrust_n: float
    torque_nm: np.ndarray
    values: np.ndarray


@runtime_checkable
class Controller(Protocol):
    """A flight controller the replay can drive.

    ``name`` is the run label (``"hybrid"``, ``"cascade_pid"``); ``kernel_id`` selects the
    compiled kernel and ``packed_gains()`` its float64 gains (a controller written in Python
    sets ``kernel_id = None`` and is stepped from Python); ``reset()`` clears the
    controller's memory; ``step(dt_s, measurement, reference)`` advances it by ``dt_s``
    seconds and returns a :class:`ControlOutput`.
    """

    name: ClassVar[str]
    kernel_id: ClassVar[int | None]

    def reset(self) -> None: ...

    def step(self, dt_s: float, measurement: np.ndarray, reference: np.ndarray) -> ControlOutput: ...

    def packed_gains(self) -> np.ndarray: ...

    def describe(self) -> dict: ...


class CompiledController:
    """The Python side both controllers share: a compiled step kernel
    ``_kernel(gains, memory, measurement, reference, dt_s, out)`` over float64 arrays.

    A subclass sets ``vehicle`` and ``gains``, then calls ``super().__init__()``; it provides
    ``_pack()`` (its gains as the kernel's float64 array) and ``_kernel`` (a staticmethod).
    """

    _kernel: ClassVar

    def __init__(self) -> None:
        self._packed = self._pack()
        self._mem = np.zeros(MEM_SIZE)
        self._out = np.zeros(O_SIZE)

    def _pack(self) -> np.ndarray:  # pragma: no cover - every subclass has its own
        raise NotImplementedError

    def packed_gains(self) -> np.ndarray:
        return self._packed.copy()

    def steady_memory(self, disturbance_rad_s2, effectiveness_rad_s2) -> np.ndarray:
        """Controller memory (layout of its kernel) in equilibrium with a constant disturbance
        ``d`` (rad/s^2 per Euler axis; ``q'' = ... + B u + d``) on a plant of effectiveness ``B``:
        the integrators that cancel it, as if the controller had been flying in it. Zeros here
        (controllers without such a state); controllers with one override it."""
        return np.zeros(MEM_SIZE)

    def reset(self) -> None:
        self._mem[:] = 0.0

    def step(self, dt_s: float, measurement: np.ndarray, reference: np.ndarray) -> ControlOutput:
        self._kernel(self._packed, self._mem, measurement, reference, float(dt_s), self._out)
        values = self._out.copy()
        return ControlOutput(float(values[O_THRUST]), values[O_TAU_X:O_TAU_Z + 1].copy(), values)


def torque_per_unit_output(vehicle: VehicleParams) -> np.ndarray:
    """Body torque (N m) for a normalised roll/pitch/yaw output of 1, ArduPilot-style.

    ArduPilot scales each motor's roll, pitch and yaw factors so the largest is 0.5, and a
    motor's thrust moves by ``factor * output`` of its maximum thrust; summing the moments
    gives these torques.
    """
    x_m, y_m, spin = vehicle.motor_geometry()
    motor_max_n = vehicle.thrust_coeff_n_s2 * vehicle.rotor_speed_max_rad_s**2
    roll = 0.5 * motor_max_n * float(np.sum(y_m**2) / np.max(np.abs(y_m)))
    pitch = 0.5 * motor_max_n * float(np.sum(x_m**2) / np.max(np.abs(x_m)))
    yaw = 0.5 * motor_max_n * len(spin) * vehicle.torque_coeff_nm_s2 / vehicle.thrust_coeff_n_s2
    return np.array([roll, pitch, yaw])


def blank_reference(mode: int = MODE_POSITION) -> np.ndarray:
    """A reference array of zeros with the given mode."""
    ref = np.zeros(R_SIZE)
    ref[R_MODE] = mode
    return ref


def measurement_from_state(state: np.ndarray, accel_ned_mps2=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Pack a plant state and measured acceleration into a measurement array."""
    meas = np.zeros(M_SIZE)
    meas[:S_SIZE] = state
    meas[M_ACC:M_ACC + 3] = accel_ned_mps2
    return meas


def rate_integrators(values, imax, at: int) -> np.ndarray:
    """A memory array whose three rate-PID blocks (from ``at``) hold the integrators ``values``
    (output units), each within its IMAX."""
    mem = np.zeros(MEM_SIZE)
    for axis in range(3):
        mem[at + axis * PID_SLOTS + PID_INTEG] = min(max(float(values[axis]), -imax[axis]), imax[axis])
    return mem


def cancelling_output(disturbance_rad_s2, effectiveness_rad_s2) -> np.ndarray:
    """The constant output ``-d / B`` that cancels a constant disturbance (0 where ``B <= 0``)."""
    d = np.asarray(disturbance_rad_s2, dtype=np.float64)
    b = np.asarray(effectiveness_rad_s2, dtype=np.float64)
    return np.where(b > 0, -d / np.where(b > 0, b, 1.0), 0.0)


#: labels of a 3-vector gain, unless its dataclass field says otherwise (``metadata["axes"]``)
ATTITUDE_AXES = ("roll", "pitch", "yaw")


def flat_gains(gains: Any) -> dict[str, float]:
    """A gains dataclass as ``{name: value}`` (flags as 0/1; text and mappings left out);
    3-vectors become ``name_roll`` ... ``name_yaw`` (or the labels in the field's
    ``metadata["axes"]``, e.g. ``kp_n``, ``kp_e``, ``kp_d``)."""
    out: dict[str, float] = {}
    for f in dataclasses.fields(gains):
        value = getattr(gains, f.name)
        if isinstance(value, (list, tuple)):
            labels = f.metadata.get("axes", ATTITUDE_AXES)
            for i, v in enumerate(value):
                out[f"{f.name}_{labels[i] if len(value) == len(labels) else i}"] = float(v)
        elif isinstance(value, (bool, int, float)):
            out[f.name] = float(value)
    return out


@njit(cache=True)
def idle_output(meas, out):
    """The output of a controller whose vehicle is disarmed or idle: no thrust or torque, and
    the setpoints (attitude, velocity targets) pinned to the measured state so nothing winds up."""
    zero(out)
    out[O_ROLL_D] = meas[S_ROLL]
    out[O_PITCH_D] = meas[S_ROLL + 1]
    out[O_YAW_D] = meas[S_ROLL + 2]
    out[O_VN_T] = meas[S_VN]
    out[O_VE_T] = meas[S_VE]
    out[O_VD_T] = meas[S_VD]


@njit(cache=True, inline="always")
def begin_step(mem, meas, ref, out):
    """The start of every controller step: ``out`` cleared and the reference's mode returned; in
    ``MODE_IDLE`` the memory is cleared and :func:`idle_output` written (the step then returns)."""
    zero(out)
    mode = int(ref[R_MODE])
    if mode == MODE_IDLE:
        zero(mem)
        idle_output(meas, out)
    return mode


@njit(cache=True, inline="always")
def rate_output(out, axis, u, tau_unit, rate_target):
    """One axis of an ArduPilot-style rate loop's output: ``u`` clamped to [-1, 1], the torque it
    asks for (``tau_unit`` N m per unit) and the rate target the loop tracked."""
    u = clamp(u, -1.0, 1.0)
    out[O_OUT_ROLL + axis] = u
    out[O_TAU_X + axis] = u * tau_unit
    out[O_RATE_P_D + axis] = rate_target


@njit(cache=True, inline="always")
def attitude_output(out, roll, pitch, yaw, throttle, thrust_full):
    """The attitude setpoints (yaw wrapped to (-pi, pi]), throttle and the thrust it asks for."""
    out[O_ROLL_D] = roll
    out[O_PITCH_D] = pitch
    out[O_YAW_D] = wrap_pi(yaw)
    out[O_THROTTLE] = throttle
    out[O_THRUST] = throttle * thrust_full
