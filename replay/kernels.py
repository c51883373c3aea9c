"""Small compiled helpers the controller kernels share: limits, angle wrapping, filters, a PID block.

All are compiled (``flightlog.jit.njit``, inlined into their callers) functions over float64
scalars and arrays, callable from other kernels and from Python.

The PID block follows ArduPilot's ``AC_PID`` (error low-pass FLTE, derivative of the filtered
error low-passed by FLTD, integrator limited to +-IMAX). Its memory is three consecutive slots
of a controller's memory array: ``mem[at]`` the filtered error, ``mem[at + 1]`` the filtered
derivative, ``mem[at + 2]`` the integrator.
"""

from __future__ import annotations

import math

from flightlog.jit import njit


#: slots one PID block uses in a memory array
PID_SLOTS = 3
PID_ERROR, PID_DERIV, PID_INTEG = 0, 1, 2


@njit(cache=True, inline="always")
def clamp(value, lo, hi):
    """``value`` limited to ``[lo, hi]``."""
    if value < lo:
        return lo
    if value > hi:
        return hi
    return value


@njit(cache=True, inline="always")
def wrap_pi(angle_rad):
    """An angle wrapped to ``[-pi, pi)``, rad."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def zero(values):
    """Set every element of ``values`` to 0 (a controller's reset)."""
    for i in range(values.shape[0]):
        values[i] = 0.0


@njit(cache=True, inline="always")
def lowpass_alpha(cutoff_hz, dt_s):
    """Smoothing factor of a first-order low-pass at ``cutoff_hz`` sampled every ``dt_s`` (1 = off)."""
    if cutoff_hz <= 0.0:
        return 1.0
    rc = 1.0 / (2.0 * math.pi * cutoff_hz)
    return dt_s / (dt_s + rc)


@njit(cache=True, inline="always")
def lowpass_step(mem, at, value, cutoff_hz, dt_s, first):
    """Advance the low-pass held in ``mem[at]`` by one sample of ``value``; returns the output
    (the input itself on the ``first`` call)."""
    out = value if first else mem[at] + lowpass_alpha(cutoff_hz, dt_s) * (value - mem[at])
    mem[at] = out
    return out


@njit(cache=True, inline="always")
def pid_step_limited(mem, at, error, kp, ki, kd, imax, flte_hz, fltd_hz, i_scale, dt_s, first, limited):
    """One step of the filtered PID block at ``mem[at:at + 3]`` (module docstring).

    The integrator grows by ``ki * filtered_error * dt_s * i_scale`` and is kept within
    ``+-imax``; while ``limited`` (the output saturated) it may only shrink, as ArduPilot's
    ``AC_PID::update_i``. Returns ``kp * e_f + I + kd * D`` (callers add their feed-forward);
    on the ``first`` call the filter starts at ``error`` and the derivative at 0.
    """
    prev = mem[at + PID_ERROR]
    err_f = error if first else prev + lowpass_alpha(flte_hz, dt_s) * (error - prev)
    deriv = 0.0 if first else (err_f - prev) / dt_s
    d_prev = mem[at + PID_DERIV]
    mem[at + PID_DERIV] = deriv if first else d_prev + lowpass_alpha(fltd_hz, dt_s) * (deriv - d_prev)
    mem[at + PID_ERROR] = err_f
    integ = mem[at + PID_INTEG]
    if not limited or (integ > 0.0 and err_f < 0.0) or (integ < 0.0 and err_f > 0.0):
        mem[at + PID_INTEG] = clamp(integ + ki * err_f * dt_s * i_scale, -imax, imax)
    return kp * err_f + mem[at + PID_INTEG] + kd * mem[at + PID_DERIV]


@njit(cache=True, inline="always")
def pid_step(mem, at, error, kp, ki, kd, imax, flte_hz, fltd_hz, i_scale, dt_s, first):
    """:func:`pid_step_limited` with the integrator never held."""
    return pid_step_limited(mem, at, error, kp, ki, kd, imax, flte_hz, fltd_hz, i_scale, dt_s, first, False)


@njit(cache=True, inline="always")
def rate_axis(mem, at_target, at_pid, target, gyro, kp, ki, kd, ff, imax, fltt_hz, flte_hz, fltd_hz, dt_s, first,
              limited):
    """One axis of ArduPilot's rate controller: the target low-passed (FLTT, held at
    ``mem[at_target]``), the PID block (``mem[at_pid:at_pid + 3]``) on target - gyro, plus FF x
    target. Returns (output before its -1..1 limit, filtered target)."""
    tf = lowpass_step(mem, at_target, target, fltt_hz, dt_s, first)
    u = pid_step_limited(mem, at_pid, tf - gyro, kp, ki, kd, imax, flte_hz, fltd_hz, 1.0, dt_s, first, limited)
    return u + ff * tf, tf


@njit(cache=True, inline="always")
def sqrt_controller(error, p, second_order_limit, dt_s):
    """A proportional controller whose output's rate of change is limited: linear (``p * error``)
    near zero, growing with the square root of the error beyond ``second_order_limit / p^2``,
    so that following its output never needs more than ``second_order_limit`` (the second
    derivative). A limit <= 0 gives plain P. The output never asks for more than the whole
    error within one step of ``dt_s``. (ArduPilot's ``sqrt_controller``.)
    """
    if second_order_limit <= 0.0:
        out = error * p
    elif p == 0.0:
        if error > 0.0:
            out = math.sqrt(2.0 * second_order_limit * error)
        elif error < 0.0:
            out = -math.sqrt(-2.0 * second_order_limit * error)
        else:
            out = 0.0
    else:
        linear = second_order_limit / (p * p)
        if error > linear:
            out = math.sqrt(2.0 * second_order_limit * (error - linear / 2.0))
        elif error < -linear:
            out = -math.sqrt(2.0 * second_order_limit * (-error - linear / 2.0))
        else:
            out = error * p
    if dt_s > 0.0:
        bound = abs(error) / dt_s
        out = clamp(out, -bound, bound)
    return out


@njit(cache=True, inline="always")
def shape_angle(error, time_constant_s, accel_max, rate, dt_s):
    """The next rate of a target angle chasing ``error`` (rad) away: a square-root approach with
    time constant ``time_constant_s`` and deceleration ``accel_max`` (rad/s^2), its change per step
    limited to ``accel_max * dt_s`` (ArduPilot's ``input_shaping_angle``); ``rate`` is the current
    target rate, rad/s."""
    desired = sqrt_controller(error, 1.0 / max(time_constant_s, 0.01), accel_max, dt_s)
    if accel_max > 0.0:
        step = accel_max * dt_s
        desired = clamp(desired, rate - step, rate + step)
    return desired


def lowpass2_delay_s(cutoff_hz: float) -> float:
    """Low-frequency group delay of the two-pole Butterworth low-pass at ``cutoff_hz``
    (:func:`lowpass2_step`, ArduPilot's ``LowPassFilter2p``): ``sqrt(2) / (2 pi f_c)`` s; 0 for a
    cutoff <= 0 (no filter). At 20 Hz, 11.3 ms."""
    return math.sqrt(2.0) / (2.0 * math.pi * cutoff_hz) if cutoff_hz > 0.0 else 0.0


@njit(cache=True, inline="always")
def lowpass2_step(mem, at, value, cutoff_hz, dt_s, first):
    """Advance a two-pole Butterworth low-pass (ArduPilot's ``LowPassFilter2p``: a biquad in
    direct form II, its two delay elements at ``mem[at:at + 2]``) by one sample; returns the
    output. On the ``first`` call it starts settled at ``value``; a cutoff <= 0 passes through."""
    if cutoff_hz <= 0.0:
        return value
    ohm = math.tan(math.pi * cutoff_hz * dt_s)
    c = 1.0 + 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm
    b0 = ohm * ohm / c
    a1 = 2.0 * (ohm * ohm - 1.0) / c
    a2 = (1.0 - 2.0 * math.cos(math.pi / 4.0) * ohm + ohm * ohm) / c
    if first:
        settled = value / (b0 * 4.0)  # the delay element value of a settled filter (gain 1)
        mem[at] = settled
        mem[at + 1] = settled
    d0 = value - mem[at] * a1 - mem[at + 1] * a2
    out = b0 * d0 + 2.0 * b0 * mem[at] + b0 * mem[at + 1]
    mem[at + 1] = mem[at]
    mem[at] = d0
    return out
