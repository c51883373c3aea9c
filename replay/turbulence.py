"""Dryden turbulence: linear gust velocities and gust rotation rates as seeded time series.

The continuous Dryden forms of MIL-F-8785C (section 3.7) / MIL-HDBK-1797, in the time domain
for a vehicle flying through frozen turbulence at airspeed ``V`` (for a hovering vehicle in a
flow: the mean flow speed). One-sided power spectral densities in (m/s)^2 / (rad/s)::

    Phi_u(w) = sigma_u^2 (2 L_u / (pi V)) / (1 + (L_u w / V)^2)
    Phi_v(w) = sigma_v^2 (L_v / (pi V)) (1 + 3 (L_v w / V)^2) / (1 + (L_v w / V)^2)^2     (w the same with L_w)

and the gust rotation rates (rad/s; ``b`` the vehicle's span)::

    Phi_p(w) = (sigma_w^2 / (V L_w)) 0.8 (pi L_w / (4 b))^(1/3) / (1 + (4 b w / (pi V))^2)
    q_g(s) = (s / V) / (1 + 4 b s / (pi V)) w_g(s)          r_g(s) = -(s / V) / (1 + 3 b s / (pi V)) v_g(s)

``p_g`` is the spanwise gradient of the vertical gust, ``q_g`` its gradient along the flow and
``r_g`` minus the gradient of the lateral gust along the flow: what makes the rotors of one
vehicle see different inflow. Each integral of ``Phi`` over ``0..inf`` is the variance.

Generation: ``u`` and ``p`` are first-order (exact Ornstein-Uhlenbeck updates); ``v`` and ``w``
pass white noise through the bilinear (Tustin) discretisation of the second-order filter, scaled
so the discrete variance is exactly ``sigma^2`` and started from the stationary state (a warm-up
of ten correlation times is discarded); ``q`` and ``r`` filter the sampled derivative of ``w``
and ``v``. Every random number comes from the ``numpy.random.Generator`` passed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flightlog.jit import njit

#: warm-up discarded before the returned samples, in correlation times
WARMUP_CORRELATION_TIMES = 10.0


@dataclass(frozen=True)
class DrydenParameters:
    """Intensities and scales of Dryden turbulence.

    Attributes
    ----------
    airspeed_mps : float
        V, the speed at which the turbulence is carried past the vehicle, m/s.
    sigma_mps : tuple of 3 floats
        Standard deviations of the gust components (u along the flow, v across, w vertical), m/s.
    length_m : tuple of 3 floats
        Scale lengths L_u, L_v, L_w, m.
    span_m : float
        b, the vehicle's span (rotor tip to rotor tip), m; sets the rotation-rate spectra.
    """

    airspeed_mps: float
    sigma_mps: tuple[float, float, float]
    length_m: tuple[float, float, float]
    span_m: float = 1.0

    def __post_init__(self) -> None:
        values = (self.airspeed_mps, *self.length_m, self.span_m)
        if not all(v > 0 and math.isfinite(v) for v in values):
            raise ValueError(f"Dryden airspeed, lengths and span must be positive and finite: {self}")
        if not all(s >= 0 and math.isfinite(s) for s in self.sigma_mps):
            raise ValueError(f"Dryden intensities must be >= 0 and finite: {self}")


def psd_linear(omega_rad_s: np.ndarray, sigma_mps: float, length_m: float, airspeed_mps: float,
               longitudinal: bool) -> np.ndarray:
    """One-sided Dryden PSD of a gust velocity, (m/s)^2 / (rad/s) (module docstring)."""
    x = length_m * np.asarray(omega_rad_s, dtype=np.float64) / airspeed_mps
    if longitudinal:
        return sigma_mps**2 * 2.0 * length_m / (math.pi * airspeed_mps) / (1.0 + x * x)
    return sigma_mps**2 * length_m / (math.pi * airspeed_mps) * (1.0 + 3.0 * x * x) / (1.0 + x * x) ** 2


def psd_roll_rate(omega_rad_s: np.ndarray, params: DrydenParameters) -> np.ndarray:
    """One-sided Dryden PSD of the rolling gust rate ``p_g``, (rad/s)^2 / (rad/s)."""
    v, lw, b, sw = params.airspeed_mps, params.length_m[2], params.span_m, params.sigma_mps[2]
    return (sw * sw / (v * lw)) * 0.8 * (math.pi * lw / (4.0 * b)) ** (1.0 / 3.0) / (
        1.0 + (4.0 * b * np.asarray(omega_rad_s, dtype=np.float64) / (math.pi * v)) ** 2)


def roll_rate_sigma(params: DrydenParameters) -> float:
    """Standard deviation of ``p_g`` (the integral of :func:`psd_roll_rate`), rad/s."""
    lw, b, sw = params.length_m[2], params.span_m, params.sigma_mps[2]
    return sw * math.sqrt(0.8 * (math.pi * lw / (4.0 * b)) ** (1.0 / 3.0) * math.pi**2 / (8.0 * b * lw))


@njit(cache=True)
def _ou_inplace(values, a, b):
    """values[k] = a values[k-1] + b values[k] (values holds white noise; values[0] kept)."""
    for k in range(1, values.shape[0]):
        values[k] = a * values[k - 1] + b * values[k]


@njit(cache=True)
def _biquad(x, b0, b1, b2, a1, a2, y):
    """y = filter(x) with y[k] = b0 x[k] + b1 x[k-1] + b2 x[k-2] - a1 y[k-1] - a2 y[k-2]."""
    x1 = 0.0
    x2 = 0.0
    y1 = 0.0
    y2 = 0.0
    for k in range(x.shape[0]):
        out = b0 * x[k] + b1 * x1 + b2 * x2 - a1 * y1 - a2 * y2
        x2 = x1
        x1 = x[k]
        y2 = y1
        y1 = out
        y[k] = out


def _second_order_coefficients(time_constant_s: float, dt_s: float) -> tuple[float, ...]:
    """Tustin discretisation of (1 + sqrt(3) T s) / (1 + T s)^2: (b0, b1, b2, a1, a2)."""
    c = 2.0 / dt_s
    lead = math.sqrt(3.0) * time_constant_s * c
    tc = time_constant_s * c
    norm = (1.0 + tc) ** 2
    return ((1.0 + lead) / norm, 2.0 / norm, (1.0 - lead) / norm,
            2.0 * (1.0 + tc) * (1.0 - tc) / norm, (1.0 - tc) ** 2 / norm)


def _warmup(dt_s: float, correlation_s: float) -> int:
    return int(min(math.ceil(WARMUP_CORRELATION_TIMES * correlation_s / dt_s), 200_000))


def first_order(n: int, dt_s: float, correlation_s: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary first-order (Ornstein-Uhlenbeck) series of standard deviation ``sigma``."""
    a = math.exp(-dt_s / max(correlation_s, 1e-9))
    values = rng.standard_normal(n)
    _ou_inplace(values, a, math.sqrt(max(1.0 - a * a, 0.0)))
    return sigma * values


def second_order(n: int, dt_s: float, correlation_s: float, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """A stationary series with the Dryden lateral/vertical spectrum shape (``correlation_s`` =
    L / V) and standard deviation exactly ``sigma`` for the discrete filter."""
    coeffs = _second_order_coefficients(correlation_s, dt_s)
    warm = _warmup(dt_s, correlation_s)
    impulse = np.zeros(max(warm, 64))
    impulse[0] = 1.0
    response = np.empty_like(impulse)
    _biquad(impulse, *coeffs, response)
    gain = math.sqrt(float(np.sum(response * response)))
    noise = rng.standard_normal(n + warm)
    out = np.empty_like(noise)
    _biquad(noise, *coeffs, out)
    return out[warm:] * (sigma / gain)


def _lowpass_derivative(values: np.ndarray, dt_s: float, time_constant_s: float, scale: float) -> np.ndarray:
    """``scale * d(values)/dt`` through a first-order low-pass of ``time_constant_s`` (sampled)."""
    rate = np.empty_like(values)
    rate[0] = 0.0
    rate[1:] = np.diff(values) / dt_s * scale
    a = math.exp(-dt_s / max(time_constant_s, 1e-9))
    _ou_inplace(rate, a, 1.0 - a)
    return rate


def dryden_series(n: int, dt_s: float, params: DrydenParameters, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray]:
    """``(gust (n, 3) m/s [u, v, w], rates (n, 3) rad/s [p, q, r])`` sampled every ``dt_s``.

    Components are independent except ``q`` (from ``w``) and ``r`` (from ``v``). Draw order
    (fixed, so a seed gives the same series): u, v, w, p.
    """
    v_air = params.airspeed_mps
    su, sv, sw = params.sigma_mps
    lu, lv, lw = params.length_m
    b = params.span_m
    gust = np.empty((n, 3))
    gust[:, 0] = first_order(n, dt_s, lu / v_air, su, rng)
    gust[:, 1] = second_order(n, dt_s, lv / v_air, sv, rng)
    gust[:, 2] = second_order(n, dt_s, lw / v_air, sw, rng)
    rates = np.empty((n, 3))
    rates[:, 0] = first_order(n, dt_s, 4.0 * b / (math.pi * v_air), roll_rate_sigma(params), rng)
    rates[:, 1] = _lowpass_derivative(gust[:, 2], dt_s, 4.0 * b / (math.pi * v_air), 1.0 / v_air)
    rates[:, 2] = _lowpass_derivative(gust[:, 1], dt_s, 3.0 * b / (math.pi * v_air), -1.0 / v_air)
    return gust, rates


def low_altitude_parameters(mean_wind_mps: float, height_m: float, span_m: float) -> DrydenParameters:
    """MIL-F-8785C low-altitude (below 1000 ft) intensities and scales for a mean wind at 20 ft.

    ``sigma_w = 0.1 W20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``,
    ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2`` (h in ft, at least 10 ft here).
    """
    h_ft = max(height_m, 3.048) / 0.3048
    w20 = mean_wind_mps / 0.3048
    sigma_w = 0.1 * w20
    sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
    length_u = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    return DrydenParameters(airspeed_mps=max(mean_wind_mps, 0.5),
                            sigma_mps=(sigma_u * 0.3048, sigma_u * 0.3048, sigma_w * 0.3048),
                            length_m=(length_u * 0.3048, length_u * 0.3048, h_ft * 0.3048), span_m=span_m)
