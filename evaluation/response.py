"""Setpoint step responses and tracking bandwidth of a signal pair.

Steps: a setpoint step is a change of the desired value by at least
``min_step[unit]`` within ``rise_window_s``, with the desired value steady (std below
``steady_fraction`` of the step) for ``pre_s`` before and ``hold_s`` after. For each step:

* ``rise_time_s``: time for the actual to go from 10 % to 90 % of the step,
* ``overshoot_pct``: largest excursion of the actual beyond the new setpoint, in % of the step,
* ``settling_time_s``: time from the step until the actual stays within ``settle_band`` (5 %) of
  the step around the new setpoint, until the end of the hold window (None if it never does).

Bandwidth: the frequency response H(f) = P_da(f) / P_dd(f) from Welch estimates (Hann
windows from ``scipy.signal.get_window``, 50 % overlap, mean removed per segment: the estimate
of ``scipy.signal.csd``/``welch``, vectorised over segments) averaged over the contiguous valid
stretches of the pair (segments of about 10 s); the tracking bandwidth is the lowest frequency at which |H| falls below
-3 dB (1/sqrt(2)), interpolated in dB between bins.

Quality gates (:class:`ResponseGates`): a figure is reported only where the data support it —
otherwise it is None and the note says why:

* bandwidth: the coherence at the -3 dB frequency must reach ``min_coherence`` (0.6; below it
  the desired signal did not excite the loop: "not enough excitation (coherence 0.02 < 0.6)"),
  the frequency must lie at or above two frequency bins (the estimate's resolution) and at or
  below a quarter of the sample rate;
* steps: the sample rate must resolve the rise window (at least ``min_step_samples`` samples in
  it), and each step's actual must end at least ``min_follow`` of the way to the new setpoint
  (a step the actual never followed is noise or a target the loop ignored: left out, counted).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightlog.evaluation.dsp import hann
from flightlog.evaluation.signals import SignalPair

MIN_STEP = {"deg": 2.0, "deg/s": 10.0, "m": 0.5, "m/s": 0.5}


@dataclass(frozen=True)
class StepParameters:
    """Step detection thresholds (``min_step`` per unit; times in s)."""

    min_step: dict = field(default_factory=lambda: dict(MIN_STEP))
    rise_window_s: float = 0.5
    pre_s: float = 1.0
    hold_s: float = 3.0
    steady_fraction: float = 0.1
    settle_band: float = 0.05


@dataclass(frozen=True)
class ResponseGates:
    """When step and bandwidth figures are supported by the data (see the module docstring)."""

    min_coherence: float = 0.6
    min_bins: int = 2
    max_fraction_of_rate: float = 0.25
    min_step_samples: int = 3
    min_follow: float = 0.5


DEFAULT_GATES = ResponseGates()


@dataclass(frozen=True)
class StepResponse:
    """One detected setpoint step and how the actual followed it (times in s, values in the unit)."""

    time_s: float
    initial: float
    final: float
    rise_time_s: float | None
    overshoot_pct: float
    settling_time_s: float | None

    @property
    def amplitude(self) -> float:
        return self.final - self.initial

    def to_dict(self) -> dict:
        return {"time_s": self.time_s, "initial": self.initial, "final": self.final, "amplitude": self.amplitude,
                "rise_time_s": self.rise_time_s, "overshoot_pct": self.overshoot_pct,
                "settling_time_s": self.settling_time_s}


@dataclass(frozen=True, eq=False)
class FrequencyResponse:
    """Welch estimate of desired -> actual (``gain`` linear, ``phase_deg``, ``coherence`` 0..1)."""

    frequency_hz: np.ndarray
    gain: np.ndarray
    phase_deg: np.ndarray
    coherence: np.ndarray
    bandwidth_hz: float | None
    coherence_at_bandwidth: float | None
    segments: int


@dataclass(frozen=True, eq=False)
class AxisResponse:
    """Steps and bandwidth of one axis over one window."""

    axis: str
    unit: str
    start_s: float
    end_s: float
    steps: tuple[StepResponse, ...]
    frequency: FrequencyResponse | None
    note: str = ""
    bandwidth_supported: bool = True
    steps_note: str = ""

    @property
    def bandwidth_hz(self) -> float | None:
        """The -3 dB bandwidth where the quality gates pass, else None (see ``note``)."""
        if self.frequency is None or not self.bandwidth_supported:
            return None
        return self.frequency.bandwidth_hz

    def to_dict(self) -> dict:
        f = self.frequency
        return {"axis": self.axis, "unit": self.unit, "start_s": self.start_s, "end_s": self.end_s,
                "steps": [s.to_dict() for s in self.steps],
                "bandwidth_hz": self.bandwidth_hz,
                "coherence_at_bandwidth": None if f is None else f.coherence_at_bandwidth,
                "welch_segments": 0 if f is None else f.segments, "note": self.note,
                "steps_note": self.steps_note}


def _window_stats(t: np.ndarray, cs: np.ndarray, cs2: np.ndarray, lo_s: np.ndarray, hi_s: np.ndarray,
                  right: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean, std and count of the samples in [lo_s, hi_s) (``right``: [lo_s, hi_s]) from prefix sums."""
    lo = np.searchsorted(t, lo_s, side="left")
    hi = np.searchsorted(t, hi_s, side="right" if right else "left")
    n = hi - lo
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = (cs[hi] - cs[lo]) / n
        var = (cs2[hi] - cs2[lo]) / n - mean * mean
    return mean, np.sqrt(np.clip(var, 0.0, None)), n


def _crossing(t: np.ndarray, v: np.ndarray, level: float, rising: bool) -> float | None:
    hit = np.flatnonzero(v >= level) if rising else np.flatnonzero(v <= level)
    if hit.size == 0:
        return None
    i = hit[0]
    if i == 0:
        return float(t[0])
    v0, v1 = v[i - 1], v[i]
    frac = (level - v0) / (v1 - v0) if v1 != v0 else 0.0
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def detect_steps(time_s: np.ndarray, desired: np.ndarray, actual: np.ndarray, unit: str,
                 params: StepParameters = StepParameters()) -> list[StepResponse]:
    """Setpoint steps in ``desired`` and the response of ``actual`` (arrays sorted by time, no NaN)."""
    t = np.asarray(time_s, dtype=np.float64)
    d = np.asarray(desired, dtype=np.float64)
    a = np.asarray(actual, dtype=np.float64)
    min_step = float(params.min_step.get(unit, np.inf))
    if t.size < 4 or not np.isfinite(min_step):
        return []
    ahead = np.interp(t + params.rise_window_s, t, d) - d
    idx = np.flatnonzero(np.abs(ahead) >= min_step)
    idx = idx[(t[idx] - params.pre_s >= t[0]) & (t[idx] + params.rise_window_s + params.hold_s <= t[-1])]
    if idx.size == 0:
        return []
    cs = np.concatenate(([0.0], np.cumsum(d)))
    cs2 = np.concatenate(([0.0], np.cumsum(d * d)))
    tc = t[idx]
    m0, s0, n0 = _window_stats(t, cs, cs2, tc - params.pre_s, tc, right=True)
    after = tc + params.rise_window_s
    m1, s1, n1 = _window_stats(t, cs, cs2, after, after + params.hold_s)
    amp_all = m1 - m0
    tol = params.steady_fraction * np.abs(amp_all)
    ok = (n0 >= 2) & (n1 >= 2) & (np.abs(amp_all) >= min_step) & (s0 <= tol) & (s1 <= tol)
    steps: list[StepResponse] = []
    next_allowed = -np.inf
    for k in np.flatnonzero(ok):
        t0 = float(tc[k])
        if t0 < next_allowed:
            continue
        initial, final = float(m0[k]), float(m1[k])
        amp = final - initial
        # The step starts at the last sample still at the initial level.
        w0 = int(np.searchsorted(t, t0, side="left"))
        w1 = int(np.searchsorted(t, t0 + params.rise_window_s, side="right"))
        moved = np.flatnonzero(np.abs(d[w0:w1] - initial) > params.steady_fraction * abs(amp))
        t_step = float(t[w0 + moved[0] - 1]) if moved.size and moved[0] > 0 else t0
        end = t0 + params.rise_window_s + params.hold_s
        r0 = int(np.searchsorted(t, t_step, side="left"))
        r1 = int(np.searchsorted(t, end, side="right"))
        tr, ar = t[r0:r1], a[r0:r1]
        rising = amp > 0
        t10 = _crossing(tr, ar, initial + 0.1 * amp, rising)
        t90 = _crossing(tr, ar, initial + 0.9 * amp, rising)
        rise = (t90 - t10) if (t10 is not None and t90 is not None and t90 >= t10) else None
        beyond = (ar - final) * np.sign(amp)
        overshoot = float(max(0.0, beyond.max()) / abs(amp) * 100.0) if ar.size else float("nan")
        outside = np.flatnonzero(np.abs(ar - final) > params.settle_band * abs(amp))
        if outside.size == 0:
            settling = 0.0
        elif outside[-1] == ar.size - 1:
            settling = None
        else:
            settling = float(tr[outside[-1] + 1] - t_step)
        steps.append(StepResponse(t_step, initial, final, rise, overshoot, settling))
        next_allowed = end
    return steps


def _stretches(t: np.ndarray, valid: np.ndarray, dt: float) -> list[np.ndarray]:
    """Index arrays of contiguous valid runs without gaps longer than 2 dt."""
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero((np.diff(idx) > 1) | (np.diff(t[idx]) > 2 * dt)) + 1
    return np.split(idx, breaks)


def _segment_spectra(d: np.ndarray, a: np.ndarray, nperseg: int, fs: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """Summed one-sided Welch spectra (P_dd, P_da, P_aa) of Hann-windowed, mean-removed segments
    with 50 % overlap; the same estimate as ``scipy.signal.csd(d, a, detrend="constant")`` times
    the number of segments, computed for all segments at once."""
    step = nperseg // 2
    window = hann(nperseg)
    scale = 1.0 / (fs * np.sum(window ** 2))
    segs_d = np.lib.stride_tricks.sliding_window_view(d, nperseg)[::step]
    segs_a = np.lib.stride_tricks.sliding_window_view(a, nperseg)[::step]
    fd = np.fft.rfft((segs_d - segs_d.mean(axis=1, keepdims=True)) * window, axis=1)
    fa = np.fft.rfft((segs_a - segs_a.mean(axis=1, keepdims=True)) * window, axis=1)
    pdd = np.sum(np.abs(fd) ** 2, axis=0) * scale
    paa = np.sum(np.abs(fa) ** 2, axis=0) * scale
    pda = np.sum(np.conj(fd) * fa, axis=0) * scale
    one_sided = np.ones(pdd.size)
    one_sided[1:-1 if nperseg % 2 == 0 else None] = 2.0
    return pdd * one_sided, pda * one_sided, paa * one_sided, np.fft.rfftfreq(nperseg, 1.0 / fs), segs_d.shape[0]


def frequency_response(pair: SignalPair, start_s: float, end_s: float, *, segment_s: float = 10.0,
                       min_samples: int = 32) -> FrequencyResponse | None:
    """Welch estimate of the desired -> actual response of ``pair`` in [start_s, end_s).

    Segments are about ``segment_s`` long (a power of two of samples), shortened to the longest
    contiguous valid stretch; stretches shorter than a segment are not used.
    """
    dt = pair.nominal_dt_s
    if not np.isfinite(dt) or dt <= 0:
        return None
    fs = 1.0 / dt
    sel = pair.window(start_s, end_s) & pair.valid
    runs = _stretches(pair.time_s, sel, dt)
    longest = max((r.size for r in runs), default=0)
    nseg = int(min(2 ** int(round(np.log2(max(segment_s * fs, 2.0)))), longest))
    if nseg < min_samples:
        return None
    pdd = pda = paa = freq = None
    total = 0
    for run in runs:
        if run.size < nseg:
            continue
        t = pair.time_s[run]
        grid = t[0] + np.arange(int(round((t[-1] - t[0]) / dt)) + 1) * dt
        d, a = pair.desired[run], pair.actual[run]
        if pair.spec.angle:
            d = np.degrees(np.unwrap(np.radians(d)))
            a = d - pair.error[run]
        d = np.interp(grid, t, d)
        a = np.interp(grid, t, a)
        if grid.size < nseg:
            continue
        s_dd, s_da, s_aa, freq, k = _segment_spectra(d, a, nseg, fs)
        pdd = s_dd if pdd is None else pdd + s_dd
        pda = s_da if pda is None else pda + s_da
        paa = s_aa if paa is None else paa + s_aa
        total += k
    if total == 0:
        return None
    f = freq
    with np.errstate(divide="ignore", invalid="ignore"):
        h = pda / pdd
        coh = np.abs(pda) ** 2 / (pdd * paa)
    gain = np.abs(h)
    phase = np.degrees(np.angle(h))
    bw = coh_bw = None
    ok = np.isfinite(gain) & (f > 0)
    half = 1.0 / np.sqrt(2.0)
    below = np.flatnonzero(ok & (gain < half))
    if below.size:
        i = below[0]
        j = i - 1
        if j >= 0 and ok[j] and gain[j] >= half:
            g0, g1 = 20 * np.log10(gain[j]), 20 * np.log10(gain[i])
            target = 20 * np.log10(half)
            bw = float(f[j] + (target - g0) / (g1 - g0) * (f[i] - f[j]))
        else:
            bw = float(f[i])
        coh_bw = float(coh[i]) if np.isfinite(coh[i]) else None
    return FrequencyResponse(f, gain, phase, np.nan_to_num(coh, nan=0.0), bw, coh_bw, total)


def _gate_bandwidth(freq: FrequencyResponse, fs: float, gates: ResponseGates) -> str:
    """"" when the bandwidth estimate is supported, else why not."""
    bw, coh = freq.bandwidth_hz, freq.coherence_at_bandwidth
    if bw is None:
        return ""
    df = float(freq.frequency_hz[1] - freq.frequency_hz[0]) if freq.frequency_hz.size > 1 else float("inf")
    if coh is None or coh < gates.min_coherence:
        return f"not enough excitation (coherence {0.0 if coh is None else coh:.2f} < {gates.min_coherence:g})"
    if bw < gates.min_bins * df:
        return (f"the -3 dB point ({bw:.3g} Hz) lies below the estimate's resolution ({gates.min_bins} bins of "
                f"{df:.3g} Hz): the stretches of data are too short")
    if bw > gates.max_fraction_of_rate * fs:
        return (f"the -3 dB point ({bw:.3g} Hz) lies above {gates.max_fraction_of_rate:g} of the sample rate "
                f"({fs:.3g} Hz): the logging rate cannot resolve it")
    return ""


def _followed(step: StepResponse, t: np.ndarray, a: np.ndarray, params: StepParameters, gates: ResponseGates) -> bool:
    """True when the actual ends the hold window at least ``min_follow`` of the way to the setpoint."""
    end = step.time_s + params.rise_window_s + params.hold_s
    sel = (t >= end - params.hold_s / 2) & (t <= end)
    if not sel.any() or step.amplitude == 0:
        return False
    progress = (float(np.mean(a[sel])) - step.initial) / step.amplitude
    return progress >= gates.min_follow


def axis_response(pair: SignalPair, start_s: float, end_s: float,
                  step_params: StepParameters = StepParameters(), gates: ResponseGates = DEFAULT_GATES) -> AxisResponse:
    """Steps and bandwidth of ``pair`` over its valid samples in [start_s, end_s), quality-gated."""
    sel = pair.window(start_s, end_s) & pair.valid
    t, d, a = pair.time_s[sel], pair.desired[sel], pair.actual[sel]
    if pair.spec.angle and d.size:
        d = np.degrees(np.unwrap(np.radians(d)))
        a = d - pair.error[sel]
    dt = pair.nominal_dt_s
    fs = 1.0 / dt if np.isfinite(dt) and dt > 0 else float("nan")
    steps_note = ""
    if np.isfinite(fs) and step_params.rise_window_s * fs < gates.min_step_samples:
        steps, steps_note = (), (f"no step figures: {fs:.2g} Hz gives fewer than {gates.min_step_samples} samples "
                                 f"in the {step_params.rise_window_s:g} s rise window")
    else:
        found = detect_steps(t, d, a, pair.spec.unit, step_params)
        steps = tuple(s for s in found if _followed(s, t, a, step_params, gates))
        if len(steps) < len(found):
            steps_note = (f"{len(found) - len(steps)} of {len(found)} step(s) left out: the actual did not follow "
                          f"them at least {gates.min_follow:.0%} of the way")
    freq = frequency_response(pair, start_s, end_s)
    supported = True
    note = "" if freq is not None else "too few contiguous valid samples for a Welch estimate"
    if freq is not None and freq.bandwidth_hz is None:
        note = f"gain stays above -3 dB up to {freq.frequency_hz[-1]:.3g} Hz"
    elif freq is not None:
        why = _gate_bandwidth(freq, fs, gates)
        if why:
            supported, note = False, f"no bandwidth: {why}"
    return AxisResponse(pair.spec.axis, pair.spec.unit, float(start_s), float(end_s), steps, freq, note,
                        supported, steps_note)
