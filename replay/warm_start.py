"""The recorded rate controller's integrators at a replay window's start, from its logged loop.

A self-replay starts ``as_flown`` in the middle of a flight, so its rate PIDs' integrators must
start where the autopilot's were. Logs with PID messages carry them (PIDR/PIDP/PIDY.I); for the
others they are estimated from what RATE logs of the loop: the target ``T``, the gyro rate ``w``
and the output ``u`` (normalised), with the log's gains. ArduPilot's rate PID is, per axis::

    u(t) = P e(t) + I(t) + D e'(t) + FF T(t),   e = T - w,   I(t) = I(t0) + K_i integral_t0^t e

(``e`` after the PID's input filter, FLTE, where the axis has one) so over a fit stretch
``[t0, t0 + fit_s]`` (the samples there, averaged over time by trapezoids)::

    I(t0) = mean( u - P e - FF T - K_i integral_t0^t e ) - D (e(end) - e(t0)) / (end - t0)

The D term's time average is exact from the stretch's ends whatever the sampling; its own
filter (FLTD) changes the mean little over a stretch of seconds, and the anti-windup (IMAX,
motor limits: a frozen integrator) is left out. The integral term is what an average of ``u - P e - FF T`` alone misses: over a
manoeuvre the integrator moves while it is averaged. On the three shared logs with PID messages
(``andy8901``, ``suweipeng``, Erle-Brain3; one start per second of every replay window) the roll
and pitch integrators come out within 0.0009-0.0019 rms (normalised output) of the logged ones,
where the 0.5 s average without the integral term was 0.0012-0.0069 (docs/replay_real_logs.md,
"The warm start's integrators").
"""

from __future__ import annotations

import numpy as np

from flightlog.replay.ardupilot_gains import AsFlownGains
from flightlog.replay.recorded import RecordedSignals

#: the stretch of recorded rate loop the integrators are fitted over, s
RATE_INTEGRATOR_FIT_S = 2.0


def estimated_rate_integrators(rec: RecordedSignals, gains: AsFlownGains, start_s: float,
                               end_s: float, fit_s: float = RATE_INTEGRATOR_FIT_S) -> np.ndarray | None:
    """The rate PIDs' integrators (roll, pitch, yaw; normalised output units) at ``start_s``,
    estimated from RATE over ``[start_s, min(end_s, start_s + fit_s)]`` by the
    module docstring's formula; None without rates, rate targets and outputs, or with fewer than
    two samples there."""
    if rec.rates is None or rec.rate_targets is None or rec.rate_outputs is None:
        return None
    t = rec.rates.time_s
    head = (t >= start_s) & (t <= min(end_s, start_s + fit_s))
    if head.sum() < 2:
        return None
    th = t[head]
    target = np.column_stack([rec.rate_targets.at(th, i) for i in range(3)])
    error = _input_filtered(th, target - rec.rates.values[head], gains.rat_flte_hz)
    output = np.column_stack([rec.rate_outputs.at(th, i) for i in range(3)])
    # the integral of e from the stretch's first sample (trapezoids between samples)
    integral = np.vstack([np.zeros(3), np.cumsum(0.5 * (error[1:] + error[:-1]) * np.diff(th)[:, None], axis=0)])
    span = th[-1] - th[0]
    d_mean = (error[-1] - error[0]) / span
    rest = (output - error * np.asarray(gains.rat_p) - target * np.asarray(gains.rat_ff)
            - integral * np.asarray(gains.rat_i))
    # the time average (trapezoids: the D term's mean is then exact for any sampling)
    average = (0.5 * (rest[1:] + rest[:-1]) * np.diff(th)[:, None]).sum(axis=0) / span
    return average - np.asarray(gains.rat_d) * d_mean


def _input_filtered(time_s: np.ndarray, error: np.ndarray, cutoff_hz) -> np.ndarray:
    """The rate error through the PID's first-order input filter (FLTE; 3.x's yaw input filter)
    where the axis has one, stepped over the samples' own intervals from the first sample."""
    out = np.array(error, dtype=np.float64, copy=True)
    for axis, hz in enumerate(cutoff_hz):
        if hz and hz > 0:
            alpha = 1.0 - np.exp(-2.0 * np.pi * float(hz) * np.diff(time_s))
            for k in range(1, len(time_s)):
                out[k, axis] = out[k - 1, axis] + alpha[k - 1] * (error[k, axis] - out[k - 1, axis])
    return out
