"""Rate-loop step response by Wiener deconvolution (the PID-Analyzer / PIDtoolbox method), with
coherence gating, a split at in-flight changes of the rate gains, and uncertainty.

The rate loop maps the rate target (``RATE.RDes/PDes/YDes``, or ``PIDR/PIDP/PIDY.Tar``) to the
measured rate (``RATE.R/P/Y``, ``PID*.Act``). Treating it as linear over short windows, its impulse
response ``h`` solves ``gyro = h * target``; the step response is the running sum of ``h``.

Per axis (:func:`step_responses`):

1. the pair at its logged rate; below ``min_rate_hz`` (50 Hz) no step response is attempted
   ("RATE logged at 10 Hz; a rate loop needs >= 50 Hz (enable the ATTITUDE_FAST / PID log
   bits)"). Only valid samples (the loop in control, see :mod:`flightlog.evaluation.signals`)
   of a flight's airborne time before any crash count; each stretch without a logging pause is
   resampled onto a uniform grid at the logged rate;
2. windows of ``window_s`` (2 s) with ``overlap`` (50 %), each Hann-windowed (input and output
   alike, not mean-removed: the zero-frequency bin carries the loop's steady-state gain);
3. gating: a window is used only if the target moves by at least ``min_input_dps`` (range,
   20 deg/s) and the target-to-gyro coherence, averaged over frequency weighted by the target's
   power up to ``band_hz``, reaches ``min_coherence`` (0.5; Welch estimate from sub-segments of
   a quarter window inside it). A gyro that does not follow the target (noise, a loop in
   saturation, a target the loop ignored) has low coherence and is left out, counted;
4. Wiener deconvolution with zero padding to at least twice the window (no circular wrap), from
   the spectra summed over a group's windows: ``H = sum(Y conj(X)) / (sum|X|^2 + lambda(f))``,
   ``lambda(f) = regularisation * mean_{f<band} sum|X|^2 * (1 + (f / band_hz)^2)``: bins where
   the target has little power are damped, above the band the estimate fades to 0.
   ``h = irfft(H)``, step = ``cumsum(h)`` over ``response_s`` (0.5 s). Summing the spectra
   before dividing (the H1 estimate) instead of averaging each window's own deconvolution (as
   PID-Analyzer does) keeps the regularisation small against the whole group's input power: on
   known second-order loops the per-window average made a 12 Hz loop's 37 % overshoot 21 % and
   its rise time 55 % too long, the summed spectra 36 % and 20 % (docs/report_analysis.md);
5. groups: windows are grouped per parameter set (the stretches between in-flight changes of
   that axis' rate-loop parameters: ``ATC_RAT_<AX>_*`` / ``RATE_<AX>_*`` and
   ``INS_GYRO_FILTER``; a window across a change is dropped) and, inside each set, per phase
   (takeoff / flight / land of every flight, and ``all``). A group needs ``min_windows`` (5)
   windows, otherwise "not enough data" with the reason;
6. per group: the mean step response over its windows, and its metrics — ``final`` (steady
   state: mean over the last 40 % of the response), ``rise_time_s`` (10 % to 90 % of final),
   ``overshoot_pct`` (peak above final, % of final), ``settling_time_s`` (last exit from a
   ``settle_band`` (5 %) band around final), ``latency_s`` (time to 50 % of final); each with a
   95 % bootstrap interval (the group's windows resampled in moving blocks of two neighbours,
   which overlap, ``bootstrap`` times with a seeded generator, and the response estimated again
   from each resample) and the spread (std) over the windows' own deconvolutions.

:func:`compare_step_responses` takes two groups (two logs, two parameter sets) and gives the
difference of their mean responses and of every metric with a bootstrap interval.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np

from flightlog.evaluation.logseries import clean_dict, flight_window, frame_of, logged_rate_hz, stretches, values
from flightlog.evaluation.signals import DEFAULT_SIGNAL_PARAMETERS, PairSpec, SignalPair, extract_once, resolve
from flightlog.log import FlightLog

RATE_AXES = ("roll_rate", "pitch_rate", "yaw_rate")
_PID_MESSAGES = {"roll_rate": "PIDR", "pitch_rate": "PIDP", "yaw_rate": "PIDY"}
_GAIN_AXIS = {"roll_rate": ("RLL", "RLL"), "pitch_rate": ("PIT", "PIT"), "yaw_rate": ("YAW", "YAW")}
METRICS = ("rise_time_s", "overshoot_pct", "settling_time_s", "latency_s", "final")


@dataclass(frozen=True)
class StepResponseParameters:
    """Settings of the deconvolution (see the module docstring for each step).

    Attributes
    ----------
    min_rate_hz : float
        Lowest logged rate at which a rate loop's response is resolved (50 Hz).
    window_s, overlap : float
        Window length (2 s) and overlap (0.5).
    response_s : float
        Length of the step response (0.5 s).
    min_input_dps : float
        Range of the target a window needs (20 deg/s).
    min_coherence : float
        Power-weighted mean coherence a window needs (0.5).
    band_hz : float
        Frequency up to which the coherence is weighted and the estimate trusted (40 Hz, at most
        a quarter of the sample rate).
    regularisation : float
        Wiener noise-to-signal level relative to the target's mean power in the band (0.001).
    min_windows : int
        Windows a group needs (5).
    settle_band : float
        Settling band, fraction of final (0.05).
    final_fraction : float
        Tail of the response averaged for the final value (0.4).
    bootstrap : int
        Bootstrap resamples (200); ``seed`` their generator's seed (0).
    """

    min_rate_hz: float = 50.0
    window_s: float = 2.0
    overlap: float = 0.5
    response_s: float = 0.5
    min_input_dps: float = 20.0
    min_coherence: float = 0.5
    band_hz: float = 40.0
    regularisation: float = 0.001
    min_windows: int = 5
    settle_band: float = 0.05
    final_fraction: float = 0.4
    bootstrap: int = 200
    seed: int = 0


DEFAULT_STEP_PARAMETERS = StepResponseParameters()


# ----------------------------------------------------------------------------- metrics


def _crossings(t: np.ndarray, steps: np.ndarray, levels: np.ndarray) -> np.ndarray:
    """First time each row of ``steps`` reaches its ``level`` (linear interpolation); NaN if
    never."""
    above = steps >= levels[:, None]
    hit = above.any(axis=1)
    k = np.argmax(above, axis=1)
    rows = np.arange(steps.shape[0])
    k0 = np.clip(k - 1, 0, None)
    s0, s1 = steps[rows, k0], steps[rows, k]
    frac = np.where((k > 0) & (s1 != s0), (levels - s0) / np.where(s1 != s0, s1 - s0, 1.0), 0.0)
    out = np.where(k > 0, t[k0] + frac * (t[k] - t[k0]), t[k])
    return np.where(hit, out, np.nan)


def step_metrics_batch(time_s: np.ndarray, steps: np.ndarray,
                       p: "StepResponseParameters" = None) -> dict[str, np.ndarray]:
    """:func:`step_metrics` of every row of ``steps`` (n, m) at once."""
    p = p or DEFAULT_STEP_PARAMETERS
    steps = np.atleast_2d(np.asarray(steps, dtype=np.float64))
    n = steps.shape[1]
    final = steps[:, int(n * (1.0 - p.final_fraction)):].mean(axis=1)
    ok = np.isfinite(final) & (final > 0.05)
    safe = np.where(ok, final, 1.0)
    rise = _crossings(time_s, steps, 0.9 * safe) - _crossings(time_s, steps, 0.1 * safe)
    latency = _crossings(time_s, steps, 0.5 * safe)
    overshoot = np.maximum(0.0, (steps.max(axis=1) - safe) / safe * 100.0)
    outside = np.abs(steps - safe[:, None]) > p.settle_band * safe[:, None]
    last = n - 1 - np.argmax(outside[:, ::-1], axis=1)
    settle = np.where(~outside.any(axis=1), time_s[0],
                      np.where(last < n - 1, time_s[np.clip(last + 1, 0, n - 1)], np.nan))
    nan = np.full(final.shape, np.nan)
    return {"final": final, "rise_time_s": np.where(ok, rise, nan), "overshoot_pct": np.where(ok, overshoot, nan),
            "settling_time_s": np.where(ok, settle, nan), "latency_s": np.where(ok, latency, nan)}


def step_metrics(time_s: np.ndarray, step: np.ndarray, p: "StepResponseParameters" = None) -> dict:
    """``final``, ``rise_time_s`` (10-90 %), ``overshoot_pct``, ``settling_time_s`` and
    ``latency_s`` (50 %) of a step response; NaN where undefined (final not above 0.05)."""
    return {k: float(v[0]) for k, v in step_metrics_batch(time_s, np.asarray(step)[None, :], p).items()}


# ----------------------------------------------------------------------------- deconvolution


def _band(p: StepResponseParameters, fs: float) -> float:
    return min(p.band_hz, fs / 4.0)


def window_coherence(x: np.ndarray, y: np.ndarray, fs: float, band_hz: float) -> float:
    """Mean magnitude-squared coherence of ``x`` -> ``y`` up to ``band_hz``, weighted by the
    power of ``x`` (Welch: Hann sub-segments of a quarter of the window, 50 % overlap, mean
    removed per sub-segment)."""
    nper = max(16, x.size // 4)
    step = nper // 2
    starts = np.arange(0, x.size - nper + 1, step)
    idx = starts[:, None] + np.arange(nper)[None, :]
    w = np.hanning(nper)
    xs, ys = x[idx], y[idx]
    xf = np.fft.rfft((xs - xs.mean(axis=1, keepdims=True)) * w, axis=1)
    yf = np.fft.rfft((ys - ys.mean(axis=1, keepdims=True)) * w, axis=1)
    pxx = np.mean(np.abs(xf) ** 2, axis=0)
    pyy = np.mean(np.abs(yf) ** 2, axis=0)
    pxy = np.mean(yf * np.conj(xf), axis=0)
    f = np.fft.rfftfreq(nper, 1.0 / fs)
    keep = (f > 0) & (f <= band_hz)
    weight = pxx[keep]
    if weight.sum() <= 0:
        return 0.0
    with np.errstate(invalid="ignore", divide="ignore"):
        coh = np.abs(pxy[keep]) ** 2 / (pxx[keep] * pyy[keep])
    return float(np.sum(np.nan_to_num(coh) * weight) / weight.sum())


def spectra(x: np.ndarray, y: np.ndarray, nfft: int) -> tuple[np.ndarray, np.ndarray]:
    """``(Y conj(X), |X|^2)`` of one Hann-windowed window, zero-padded to ``nfft``."""
    w = np.hanning(x.size)
    xf = np.fft.rfft(x * w, nfft)
    yf = np.fft.rfft(y * w, nfft)
    return yf * np.conj(xf), np.abs(xf) ** 2


def wiener_step(sxy: np.ndarray, sxx: np.ndarray, fs: float, response_n: int,
                p: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> np.ndarray:
    """Step response (``response_n`` samples) from the cross spectrum ``sxy`` and input power
    ``sxx`` (summed over windows) by Wiener deconvolution (see the module docstring); rows of
    2-D inputs are estimated one by one."""
    nfft = 2 * (sxx.shape[-1] - 1)
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    band = _band(p, fs)
    inband = f <= band if np.any(f <= band) else np.ones(f.size, dtype=bool)
    ref = np.maximum(np.mean(sxx[..., inband], axis=-1, keepdims=True), 1e-300)
    lam = p.regularisation * ref * (1.0 + (f / band) ** 2)
    h = np.fft.irfft(sxy / (sxx + lam), nfft, axis=-1)
    return np.cumsum(h[..., :response_n], axis=-1)


def nfft_for(n: int) -> int:
    """FFT length for a window of ``n`` samples: a power of two of at least ``2 n``."""
    return 1 << int(math.ceil(math.log2(2 * n)))


def deconvolve(x: np.ndarray, y: np.ndarray, fs: float, response_n: int,
               p: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> np.ndarray:
    """Step response (``response_n`` samples) of ``x -> y`` by Wiener deconvolution of one
    window (Hann-windowed, zero-padded; see the module docstring)."""
    sxy, sxx = spectra(x, y, nfft_for(x.size))
    return wiener_step(sxy, sxx, fs, response_n, p)


@dataclass(frozen=True, eq=False)
class Window:
    """One analysed window: start time (s), input range (deg/s), coherence, whether it was used
    (``reason`` says why not), its own step response and its spectra (``Y conj(X)``, ``|X|^2``)."""

    start_s: float
    input_range_dps: float
    coherence: float
    used: bool
    reason: str
    step: np.ndarray | None = field(default=None, repr=False)
    sxy: np.ndarray | None = field(default=None, repr=False)
    sxx: np.ndarray | None = field(default=None, repr=False)


# ----------------------------------------------------------------------------- data


def rate_pair(log: FlightLog, axis: str, pairs: Mapping[str, SignalPair] | None = None,
              p: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> tuple[SignalPair | None, str]:
    """The rate target/gyro pair of ``axis`` (deg/s) and its source; a PID message
    (``PIDR/PIDP/PIDY`` Tar/Act, rad/s) where RATE is slower than ``min_rate_hz`` and it is not."""
    pair = (pairs or {}).get(axis)
    if pair is None or pair.spec.loop != "rate":
        spec = resolve(log, axis)
        pair = extract_once(log, spec, DEFAULT_SIGNAL_PARAMETERS) if spec is not None else None
    if pair is not None and pair.spec.desired_message.startswith("ATTITUDE"):
        pair = None  # telemetry: never fast enough, and not the loop's own samples
    rate = pair.rate_hz if pair is not None else float("nan")
    pid = frame_of(log, _PID_MESSAGES[axis])
    if (pair is None or not rate >= p.min_rate_hz) and pid is not None and {"Tar", "Act"} <= set(pid.columns):
        pid_rate = logged_rate_hz(pid["time_s"].to_numpy(dtype=np.float64))
        if pid_rate >= p.min_rate_hz:
            order = np.argsort(pid["time_s"].to_numpy(), kind="stable")
            t = pid["time_s"].to_numpy(dtype=np.float64)[order]
            des = np.degrees(values(pid, "Tar")[order])
            act = np.degrees(values(pid, "Act")[order])
            spec = PairSpec(axis, "rate", "deg/s", _PID_MESSAGES[axis], "Tar", _PID_MESSAGES[axis], "Act",
                            180.0 / np.pi, 180.0 / np.pi, loop="rate", note="PID message, rad/s")
            valid = np.isfinite(des) & np.isfinite(act)
            return SignalPair(spec, t, des, act, valid, (), 1.0 / pid_rate), f"{spec.desired}/{spec.actual}"
    if pair is None:
        return None, ""
    return pair, f"{pair.spec.desired}/{pair.spec.actual}"


def gain_names(axis: str) -> re.Pattern:
    """Parameters that shape ``axis``' rate loop: its rate PID (4.x ``ATC_RAT_<AX>_*``, 3.x
    ``RATE_<AX>_*``) and the gyro low-pass ``INS_GYRO_FILTER``."""
    ax = _GAIN_AXIS[axis][0]
    return re.compile(rf"^(ATC_RAT_{ax}_.+|RATE_{ax}_.+|INS_GYRO_FILTER)$")


@dataclass(frozen=True)
class ParameterSet:
    """A stretch of the log with constant rate-loop parameters of one axis."""

    index: int
    start_s: float
    end_s: float
    changes: tuple[tuple[str, float, float], ...] = ()

    @property
    def label(self) -> str:
        if not self.changes:
            return f"set {self.index} (as logged first)"
        what = ", ".join(f"{n} {a:g} -> {b:g}" for n, a, b in self.changes)
        return f"set {self.index} (from {self.start_s:.1f} s: {what})"

    def to_dict(self) -> dict:
        return clean_dict({"index": self.index, "start_s": self.start_s, "end_s": self.end_s, "label": self.label,
                           "changes": [{"name": n, "old": a, "new": b} for n, a, b in self.changes]})


def parameter_sets(log: FlightLog, axis: str) -> tuple[ParameterSet, ...]:
    """The stretches between changes of ``axis``' rate-loop parameters (see :func:`gain_names`)."""
    pattern = gain_names(axis)
    lo, hi = log.time_range_s
    changes: dict[float, list[tuple[str, float, float]]] = {}
    for c in log.param_changes:
        if c.old is not None and pattern.match(c.name) and c.old != c.new:
            changes.setdefault(round(c.time_s, 3), []).append((c.name, float(c.old), float(c.new)))
    times = sorted(changes)
    edges = [lo] + times + [hi]
    return tuple(ParameterSet(k + 1, edges[k], edges[k + 1], tuple(changes.get(edges[k], ())) if k else ())
                 for k in range(len(edges) - 1))


# ----------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class MetricEstimate:
    """A metric of a group's mean step response with its 95 % bootstrap interval and the
    standard deviation over single windows."""

    value: float
    low: float
    high: float
    window_std: float
    samples: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)

    def to_dict(self) -> dict:
        return clean_dict({"value": self.value, "low": self.low, "high": self.high, "window_std": self.window_std})


@dataclass(frozen=True, eq=False)
class StepGroup:
    """The step response of one group of windows (a phase of a flight, or ``all``, within one
    parameter set): ``step`` from the windows' summed spectra, ``step_low`` / ``step_high`` its
    pointwise 95 % bootstrap band, ``window_steps`` each window's own deconvolution.
    ``available`` False: ``note`` says why there is no response."""

    axis: str
    flight: int | None
    phase: str
    parameter_set: int
    parameter_label: str
    n_windows: int
    n_low_input: int
    n_low_coherence: int
    mean_coherence: float
    time_s: np.ndarray = field(repr=False)
    step: np.ndarray = field(repr=False)
    step_low: np.ndarray = field(repr=False)
    step_high: np.ndarray = field(repr=False)
    metrics: dict = field(default_factory=dict)
    note: str = ""
    window_steps: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)), repr=False)

    @property
    def available(self) -> bool:
        return self.step.size > 0

    def metric(self, name: str) -> MetricEstimate | None:
        return self.metrics.get(name)

    def to_dict(self) -> dict:
        return clean_dict({
            "axis": self.axis, "flight": self.flight, "phase": self.phase, "parameter_set": self.parameter_set,
            "parameter_label": self.parameter_label, "available": self.available, "note": self.note,
            "n_windows": self.n_windows, "n_low_input": self.n_low_input, "n_low_coherence": self.n_low_coherence,
            "mean_coherence": self.mean_coherence, "metrics": {k: v.to_dict() for k, v in self.metrics.items()},
            "time_s": self.time_s.tolist(), "step": self.step.tolist(), "step_low": self.step_low.tolist(),
            "step_high": self.step_high.tolist()})


@dataclass(frozen=True, eq=False)
class AxisStepResponse:
    """The step responses of one rate axis. ``available`` False: ``reason`` says why none.
    ``rate_hz`` is the logged rate (median step); ``note`` says when records are missing between
    (the average rate well below it: the gaps are interpolated inside a stretch)."""

    axis: str
    source: str
    rate_hz: float
    groups: tuple[StepGroup, ...] = ()
    parameter_sets: tuple[ParameterSet, ...] = ()
    n_windows: int = 0
    reason: str = ""
    note: str = ""

    @property
    def available(self) -> bool:
        return any(g.available for g in self.groups)

    def group(self, phase: str = "all", flight: int | None = None, parameter_set: int | None = None) -> StepGroup | None:
        """The group of ``phase`` (``all``: every window) in ``flight`` (None: over flights) and
        ``parameter_set`` (None: the last set that has a response)."""
        found = [g for g in self.groups if g.phase == phase and g.flight == flight
                 and (parameter_set is None or g.parameter_set == parameter_set)]
        with_response = [g for g in found if g.available]
        return (with_response or found or [None])[-1]

    def to_dict(self) -> dict:
        return clean_dict({"axis": self.axis, "source": self.source, "rate_hz": self.rate_hz,
                           "available": self.available, "reason": self.reason, "note": self.note,
                           "n_windows": self.n_windows,
                           "parameter_sets": [s.to_dict() for s in self.parameter_sets],
                           "groups": [g.to_dict() for g in self.groups]})


@dataclass(frozen=True, eq=False)
class StepResponses:
    """Step responses of the three rate axes."""

    axes: tuple[AxisStepResponse, ...]
    params: StepResponseParameters = DEFAULT_STEP_PARAMETERS

    def axis(self, name: str) -> AxisStepResponse | None:
        return next((a for a in self.axes if a.axis == name), None)

    def to_dict(self) -> dict:
        return {"method": "Wiener deconvolution of Hann windows (PID-Analyzer / PIDtoolbox), coherence-gated",
                "parameters": clean_dict(dict(self.params.__dict__)), "axes": [a.to_dict() for a in self.axes]}


# ----------------------------------------------------------------------------- analysis


def analyse_windows(time_s: np.ndarray, target: np.ndarray, gyro: np.ndarray, fs: float,
                    p: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> list[Window]:
    """Windows of one uniformly sampled stretch (``fs`` Hz), gated and deconvolved."""
    n = int(round(p.window_s * fs))
    step = max(1, int(round(n * (1.0 - p.overlap))))
    response_n = int(round(p.response_s * fs))
    band = _band(p, fs)
    nfft = nfft_for(n)
    out = []
    for k in range(0, target.size - n + 1, step):
        x, y = target[k:k + n], gyro[k:k + n]
        rng = float(np.max(x) - np.min(x))
        if rng < p.min_input_dps:
            out.append(Window(float(time_s[k]), rng, float("nan"), False, "input"))
            continue
        coh = window_coherence(x, y, fs, band)
        if coh < p.min_coherence:
            out.append(Window(float(time_s[k]), rng, coh, False, "coherence"))
            continue
        sxy, sxx = spectra(x, y, nfft)
        out.append(Window(float(time_s[k]), rng, coh, True, "", wiener_step(sxy, sxx, fs, response_n, p), sxy, sxx))
    return out


def _uniform(t: np.ndarray, x: np.ndarray, y: np.ndarray, fs: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Stretches without pauses resampled onto a uniform grid at ``fs``."""
    out = []
    for a, b in stretches(t, 3.0 / fs):
        if b - a < 4:
            continue
        grid = np.arange(t[a], t[b - 1], 1.0 / fs)
        out.append((grid, np.interp(grid, t[a:b], x[a:b]), np.interp(grid, t[a:b], y[a:b])))
    return out


def resample_counts(n: int, p: StepResponseParameters) -> np.ndarray:
    """How often each of ``n`` windows is drawn in each of ``p.bootstrap`` resamples, shape
    (bootstrap, n): moving blocks of 2 neighbours (1 when fewer than 4 windows), seeded."""
    rng = np.random.default_rng(p.seed)
    block = 2 if n >= 4 else 1
    k = int(math.ceil(n / block))
    first = rng.integers(0, n - block + 1, size=(p.bootstrap, k))
    idx = (first[:, :, None] + np.arange(block)[None, None, :]).reshape(p.bootstrap, -1)[:, :n]
    rows = np.repeat(np.arange(p.bootstrap), idx.shape[1])
    return np.bincount(rows * n + idx.reshape(-1), minlength=p.bootstrap * n).reshape(p.bootstrap, n).astype(float)


def summarise(axis: str, flight: int | None, phase: str, pset: ParameterSet, windows: Sequence[Window], fs: float,
              p: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> StepGroup:
    """The :class:`StepGroup` of ``windows``."""
    used = [w for w in windows if w.used]
    low_in = sum(1 for w in windows if w.reason == "input")
    low_coh = sum(1 for w in windows if w.reason == "coherence")
    coh = [w.coherence for w in windows if np.isfinite(w.coherence)]
    response_n = int(round(p.response_s * fs))
    t = np.arange(response_n) / fs
    empty = np.array([])
    if len(used) < p.min_windows:
        if not windows:
            note = "no window of the flight's airborne time fits"
        elif low_in + low_coh == len(windows) and low_in >= low_coh:
            note = (f"only {len(used)} window(s) with input above {p.min_input_dps:g} deg/s and coherence above "
                    f"{p.min_coherence:g} ({low_in} of {len(windows)} without enough target movement)")
        else:
            note = (f"only {len(used)} window(s) pass the gates ({low_in} without {p.min_input_dps:g} deg/s of target "
                    f"movement, {low_coh} with coherence below {p.min_coherence:g}); {p.min_windows} needed")
        if low_coh and not used and low_coh >= low_in:
            note = (f"not enough coherence: the gyro does not follow the target (power-weighted coherence "
                    f"{np.median(coh):.2f} < {p.min_coherence:g} in {low_coh} of {len(windows)} windows)")
        return StepGroup(axis, flight, phase, pset.index, pset.label, len(used), low_in, low_coh,
                         float(np.mean(coh)) if coh else float("nan"), empty, empty, empty, empty, {}, note)
    steps = np.vstack([w.step for w in used])
    sxy = np.vstack([w.sxy for w in used])
    sxx = np.vstack([w.sxx for w in used])
    mean = wiener_step(sxy.sum(axis=0), sxx.sum(axis=0), fs, response_n, p)
    counts = resample_counts(len(used), p)
    boot = wiener_step(counts @ sxy, counts @ sxx, fs, response_n, p)
    per_window = step_metrics_batch(t, steps, p)
    boot_metrics = step_metrics_batch(t, boot, p)
    point = step_metrics(t, mean, p)
    metrics = {}
    for name in METRICS:
        samples = boot_metrics[name]
        finite = samples[np.isfinite(samples)]
        single = per_window[name]
        single = single[np.isfinite(single)]
        lo, hi = (np.percentile(finite, [2.5, 97.5]) if finite.size >= 0.8 * samples.size
                  else (float("nan"), float("nan")))
        metrics[name] = MetricEstimate(point[name], float(lo), float(hi),
                                       float(np.std(single)) if single.size >= 2 else float("nan"), samples)
    low, high = np.percentile(boot, [2.5, 97.5], axis=0)
    note = ""
    if not np.isfinite(point["rise_time_s"]):
        note = "the mean response does not rise to a positive steady state: no timing metrics"
    return StepGroup(axis, flight, phase, pset.index, pset.label, len(used), low_in, low_coh,
                     float(np.mean(coh)) if coh else float("nan"), t, mean, low, high, metrics, note, steps)


def _missing_note(pair: SignalPair, flights: Sequence, fs: float) -> str:
    """A note when the pair's average rate over the flights is below 90 % of its logged rate."""
    count, span = 0, 0.0
    for flight in flights:
        lo, hi = flight_window(flight).measured
        inside = pair.window(lo, hi)
        count += int(inside.sum())
        span += hi - lo
    if span <= 0 or count < 2:
        return ""
    mean_rate = count / span
    if mean_rate >= 0.9 * fs:
        return ""
    return (f"{pair.spec.desired_message} logged at {fs:.0f} Hz but {mean_rate:.0f} Hz on average in flight: "
            f"{(1 - mean_rate / fs) * 100:.0f} % of the records are missing, interpolated over where the "
            f"gap is at most 3 sample intervals (a longer gap ends a stretch)")


def axis_step_response(log: FlightLog, axis: str, flights: Sequence, *, pairs: Mapping[str, SignalPair] | None = None,
                       params: StepResponseParameters = DEFAULT_STEP_PARAMETERS) -> AxisStepResponse:
    """The step responses of one rate axis over ``flights`` (see the module docstring)."""
    p = params
    pair, source = rate_pair(log, axis, pairs, p)
    if pair is None:
        return AxisStepResponse(axis, "", float("nan"),
                                reason="no rate target/gyro pair (RATE, or PIDR/PIDP/PIDY Tar/Act) in the log")
    fs = pair.rate_hz
    if not fs >= p.min_rate_hz:
        msg = pair.spec.desired_message
        return AxisStepResponse(axis, source, fs, reason=f"{msg} logged at {fs:.0f} Hz; a rate loop needs >= "
                                                         f"{p.min_rate_hz:g} Hz (enable the ATTITUDE_FAST / PID log bits)")
    note = _missing_note(pair, flights, fs)
    sets = parameter_sets(log, axis)
    groups: list[StepGroup] = []
    by_set: dict[int, list[Window]] = {s.index: [] for s in sets}
    total = 0
    for flight in flights:
        fw = flight_window(flight)
        lo, hi = fw.measured
        phases = [(ph.name, ph.start_s, ph.end_s) for ph in flight.phases]
        per_phase: dict[tuple[int, str], list[Window]] = {}
        inside = pair.window(lo, hi) & pair.valid
        t, x, y = pair.time_s[inside], pair.desired[inside], pair.actual[inside]
        # a stretch ends where samples were excluded (valid False) or a pause lies between them
        for grid, gx, gy in _uniform(t, x, y, fs):
            windows = analyse_windows(grid, gx, gy, fs, p)
            total += len(windows)
            span = p.window_s
            for w in windows:
                pset = next((s for s in sets if s.start_s <= w.start_s and w.start_s + span <= s.end_s), None)
                if pset is None:
                    continue  # straddles a parameter change
                by_set[pset.index].append(w)
                name = next((n for n, a, b in phases if a <= w.start_s and w.start_s + span <= b), None)
                if name is not None:
                    per_phase.setdefault((pset.index, name), []).append(w)
        for (index, name), ws in sorted(per_phase.items()):
            pset = next(s for s in sets if s.index == index)
            groups.append(summarise(axis, flight.index, name, pset, ws, fs, p))
    for pset in sets:
        if by_set[pset.index] or len(sets) == 1:
            groups.append(summarise(axis, None, "all", pset, by_set[pset.index], fs, p))
    reason = ""
    if not any(g.available for g in groups):
        best = next((g for g in groups if g.phase == "all"), None)
        reason = best.note if best is not None else "no airborne flight time"
    return AxisStepResponse(axis, source, fs, tuple(groups), sets, total, reason, note)


def step_responses(log: FlightLog, flights: Sequence, *, pairs: Mapping[str, SignalPair] | None = None,
                   params: StepResponseParameters = DEFAULT_STEP_PARAMETERS,
                   axes: Iterable[str] = RATE_AXES) -> StepResponses:
    """Step responses of the roll, pitch and yaw rate loops over ``flights``.

    Parameters
    ----------
    log : FlightLog
    flights : sequence of Flight
        The flights (from :func:`flightlog.evaluation.phases.segment` or an ``Evaluation``).
    pairs : mapping, optional
        Already extracted signal pairs by axis (an ``Evaluation``'s ``pairs``).
    params : StepResponseParameters
    axes : iterable of str
    """
    return StepResponses(tuple(axis_step_response(log, a, flights, pairs=pairs, params=params) for a in axes), params)


# ----------------------------------------------------------------------------- comparison


@dataclass(frozen=True, eq=False)
class MetricDifference:
    """``b - a`` of one metric with its 95 % bootstrap interval; ``differs`` when the interval
    excludes 0."""

    name: str
    a: float
    b: float
    difference: float
    low: float
    high: float

    @property
    def differs(self) -> bool:
        return bool(np.isfinite(self.low) and np.isfinite(self.high) and (self.low > 0 or self.high < 0))

    def to_dict(self) -> dict:
        return clean_dict({"name": self.name, "a": self.a, "b": self.b, "difference": self.difference,
                           "low": self.low, "high": self.high, "differs": self.differs})


@dataclass(frozen=True, eq=False)
class StepComparison:
    """Two step responses on one time grid (the shorter one's) and the differences of their
    metrics. ``available`` False: ``note`` says why they cannot be compared."""

    axis: str
    label_a: str
    label_b: str
    time_s: np.ndarray = field(repr=False)
    step_a: np.ndarray = field(repr=False)
    step_b: np.ndarray = field(repr=False)
    metrics: tuple[MetricDifference, ...] = ()
    note: str = ""

    @property
    def available(self) -> bool:
        return self.time_s.size > 0

    def to_dict(self) -> dict:
        return clean_dict({"axis": self.axis, "label_a": self.label_a, "label_b": self.label_b,
                           "available": self.available, "note": self.note,
                           "metrics": [m.to_dict() for m in self.metrics], "time_s": self.time_s.tolist(),
                           "step_a": self.step_a.tolist(), "step_b": self.step_b.tolist()})


def compare_step_responses(a: StepGroup | AxisStepResponse, b: StepGroup | AxisStepResponse, *,
                           label_a: str = "a", label_b: str = "b", seed: int = 0) -> StepComparison:
    """Compare two step responses (two logs, two parameter sets, two phases).

    An :class:`AxisStepResponse` stands for its ``all`` group of the last parameter set. The
    responses are put on the shorter time grid (linear interpolation); each metric difference
    ``b - a`` gets a 95 % interval from pairing the two groups' bootstrap samples at random
    (independent groups).
    """
    ga = a.group("all") if isinstance(a, AxisStepResponse) else a
    gb = b.group("all") if isinstance(b, AxisStepResponse) else b
    axis = (ga.axis if ga is not None else getattr(a, "axis", ""))
    empty = np.array([])
    for g, label in ((ga, label_a), (gb, label_b)):
        if g is None or not g.available:
            why = "no step response" if g is None else g.note
            return StepComparison(axis, label_a, label_b, empty, empty, empty, (), f"{label}: {why}")
    end = min(ga.time_s[-1], gb.time_s[-1])
    dt = max(ga.time_s[1] - ga.time_s[0], gb.time_s[1] - gb.time_s[0])
    t = np.arange(0.0, end + 1e-12, dt)
    sa, sb = np.interp(t, ga.time_s, ga.step), np.interp(t, gb.time_s, gb.step)
    rng = np.random.default_rng(seed)
    diffs = []
    for name in METRICS:
        ma, mb = ga.metrics[name], gb.metrics[name]
        lo = hi = float("nan")
        if ma.samples.size and mb.samples.size:
            pa = ma.samples[rng.integers(0, ma.samples.size, 2000)]
            pb = mb.samples[rng.integers(0, mb.samples.size, 2000)]
            d = pb - pa
            d = d[np.isfinite(d)]
            if d.size >= 1600:
                lo, hi = (float(v) for v in np.percentile(d, [2.5, 97.5]))
        diffs.append(MetricDifference(name, ma.value, mb.value, mb.value - ma.value, lo, hi))
    return StepComparison(axis, label_a, label_b, t, sa, sb, tuple(diffs))
