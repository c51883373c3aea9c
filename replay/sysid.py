"""Control effectiveness and motor lag from ArduPilot SYSTEMID segments: the frequency response
against the logged chirp.

Closed-loop flight data cannot tell the control effectiveness ``B`` apart from the disturbance:
the rate controller's output ``u`` reacts to the disturbance, so least squares of the angular
acceleration on ``u`` is biased (``flightlog.replay.identify``), and a self-replay through the
reconstructed disturbance reproduces the recording for any stable ``B``
(``flightlog.replay.output_error``). ArduPilot's SYSTEMID flight mode (Copter 4.x, mode 25) adds a
chirp that the autopilot generates and logs (SIDD.Targ) to one loop, chosen by SID_AXIS (SIDS.Ax):
the angle target (1-6), the rate target (7-9) or the mixer input (10-12), for roll, pitch or yaw.
The chirp is set by the autopilot, not by the air: it is uncorrelated with the disturbance while
it drives ``u`` and the body rate ``w``, so the cross spectra with it isolate the plant.

Per axis the plant from output to body rate is a first-order motor lag ``tau``, the effectiveness
and a rate damping ``a``::

    G(s) = B / ((1 + tau s) (s + a))

Its frequency response is estimated as ``H(f) = S_zw(f) / S_zu(f)`` (Welch cross spectra with the
chirp ``z``, windows of :data:`WINDOW_S`) at the frequencies inside the chirp's sweep where the
chirp explains at least :data:`MIN_COHERENCE` of both the output's and the rate's power (there
the disturbance does not dominate); ``1 / G = c0 + c1 s + c2 s^2`` is then fitted to ``1 / H`` by
linear least squares in relative error, which gives ``B``, ``tau`` and ``a``. Each frequency's own
effectiveness ``|H (1 + tau s)(s + a)|`` says whether the model holds across the sweep.

The effectiveness is claimed (``identified``) when the logging resolves the chirp
(:data:`MIN_RATE_HZ`), the chirp lasts :data:`MIN_DURATION_S`, at least :data:`MIN_BINS`
frequencies qualify and their effectiveness spreads (10th-90th percentile) by at most
:data:`MAX_BAND_SPREAD`; its range is that spread, at least :data:`MIN_REL_RANGE` either side.
The motor lag is claimed with it when it lies in :data:`LAG_BOUNDS_S`.

SIDD (``TimeUS,Time,Targ,F,Gx,Gy,Gz,Ax,Ay,Az``) is logged with the attitude at up to the loop
rate while the chirp runs; SIDS (``TimeUS,Ax,Mag,FSt,FSp,TFin,TC,TR,TFout``) once at its start.
RATE.ROut/POut/YOut include a mixer chirp (the autopilot adds it to the rate PID's output), so
``u`` is the logged output in every case.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
from scipy.signal import csd, welch

from flightlog.log import FlightLog
from flightlog.replay.identify import Estimate, IdentifiedVehicle
from flightlog.replay.recorded import RecordedSignals

AXES = ("roll", "pitch", "yaw")
#: SID_AXIS -> (body axis, the loop the chirp enters)
SID_AXES = {1: ("roll", "angle"), 2: ("pitch", "angle"), 3: ("yaw", "angle"),
            4: ("roll", "angle"), 5: ("pitch", "angle"), 6: ("yaw", "angle"),
            7: ("roll", "rate"), 8: ("pitch", "rate"), 9: ("yaw", "rate"),
            10: ("roll", "mixer"), 11: ("pitch", "mixer"), 12: ("yaw", "mixer")}
#: the logged rates and outputs must be at least this fast, Hz
MIN_RATE_HZ = 50.0
#: shortest chirp worth a claim, s
MIN_DURATION_S = 5.0
#: Welch window of the cross spectra, s (frequency resolution 1 / WINDOW_S)
WINDOW_S = 2.0
#: a frequency is used where the chirp explains at least this much of the output's and the rate's power
MIN_COHERENCE = 0.5
#: ... up to this fraction of the logging rate
MAX_FIT_FRACTION = 0.3
#: fewest usable frequencies for an estimate
MIN_BINS = 6
#: the per-frequency effectiveness (10th-90th percentile) may spread by at most this factor for a claim
MAX_BAND_SPREAD = 1.5
#: the claimed range spans at least this fraction either side of the value: the estimate's scatter on
#: known truth (a 40 s chirp through a 5 rad/s^2 rms disturbance, 10 seeds each: mixer chirp within
#: 16 %, rate chirp within 9 %, mean error -0.4 % / +1 %; tests/test_replay_sysid.py)
MIN_REL_RANGE = 0.2
#: ... and the motor lag's at least this fraction (and LAG_MIN_RANGE_S) either side (within 7 ms of 30 ms there)
LAG_REL_RANGE = 0.3
LAG_MIN_RANGE_S = 0.005
#: a claimed motor lag lies within, s
LAG_BOUNDS_S = (0.0, 0.15)
#: SIDD rows further apart than this start another segment, s
SEGMENT_GAP_S = 0.5


@dataclass(frozen=True)
class SysIdSegment:
    """One chirp: ``axis`` (roll / pitch / yaw), ``loop`` (angle / rate / mixer), the SID_AXIS
    number, its span (s since boot, where SIDD.Targ is non-zero) and the chirp's own settings."""

    axis: str
    loop: str
    sid_axis: int
    start_s: float
    end_s: float
    f_start_hz: float
    f_stop_hz: float
    magnitude: float
    time_s: np.ndarray
    chirp: np.ndarray

    def describe(self) -> str:
        return (f"SYSTEMID {self.start_s:.1f}-{self.end_s:.1f} s, SID_AXIS {self.sid_axis} ({self.axis}, "
                f"{self.loop} chirp {self.f_start_hz:g}-{self.f_stop_hz:g} Hz, magnitude {self.magnitude:g})")


@dataclass(frozen=True)
class SysIdEstimate:
    """What one segment tells of its axis. ``claimed`` False: ``why`` says what was missing."""

    segment: SysIdSegment
    effectiveness_rad_s2: float
    low_rad_s2: float
    high_rad_s2: float
    motor_lag_s: float
    lag_low_s: float
    lag_high_s: float
    rate_damping_per_s: float
    coherence: float
    band_hz: tuple[float, float]
    bins: int
    n: int
    claimed: bool
    lag_claimed: bool
    why: str = ""

    def describe(self) -> str:
        return (f"{self.segment.describe()}: frequency response against the logged chirp (SIDD.Targ), "
                f"{self.bins} frequencies {self.band_hz[0]:.2g}-{self.band_hz[1]:.2g} Hz (median coherence "
                f"{self.coherence ** 2:.2f}), {self.n} samples; B {self.effectiveness_rad_s2:.3g} rad/s^2 "
                f"[{self.low_rad_s2:.3g}, {self.high_rad_s2:.3g}] (10th-90th percentile over the frequencies), "
                f"motor lag {self.motor_lag_s * 1000:.0f} ms [{self.lag_low_s * 1000:.0f}, {self.lag_high_s * 1000:.0f}]")


def sysid_segments(log: FlightLog) -> list[SysIdSegment]:
    """The log's SYSTEMID chirps: SIDD rows with a non-zero chirp, split at gaps of
    :data:`SEGMENT_GAP_S`, each with the SIDS row logged last before it (its SID_AXIS and
    settings); chirps without a known axis are left out."""
    sidd, sids = log.messages.get("SIDD"), log.messages.get("SIDS")
    if sidd is None or sids is None or not len(sidd) or not len(sids):
        return []
    if not {"time_s", "Targ"} <= set(sidd.columns) or not {"time_s", "Ax"} <= set(sids.columns):
        return []
    t = sidd["time_s"].to_numpy(dtype=np.float64)
    z = sidd["Targ"].to_numpy(dtype=np.float64)
    ok = np.isfinite(t) & np.isfinite(z)
    t, z = t[ok], z[ok]
    if len(t) < 2:
        return []
    order = np.argsort(t, kind="stable")
    t, z = t[order], z[order]
    breaks = np.nonzero(np.diff(t) > SEGMENT_GAP_S)[0] + 1
    setup_t = sids["time_s"].to_numpy(dtype=np.float64)
    out = []
    for part in np.split(np.arange(len(t)), breaks):
        active = part[z[part] != 0.0]
        if len(active) < 2:
            continue
        lo, hi = int(active[0]), int(active[-1])
        before = np.nonzero(setup_t <= t[lo])[0]
        if not len(before):
            continue
        row = sids.iloc[int(before[-1])]
        try:
            sid_axis = int(row["Ax"])
        except (TypeError, ValueError):
            continue
        if sid_axis not in SID_AXES:
            continue
        axis, loop = SID_AXES[sid_axis]

        def setting(name: str) -> float:
            value = row.get(name, math.nan)
            try:
                return float(value)
            except (TypeError, ValueError):
                return math.nan

        out.append(SysIdSegment(axis, loop, sid_axis, float(t[lo]), float(t[hi]), setting("FSt"), setting("FSp"),
                                setting("Mag"), t[lo:hi + 1].copy(), z[lo:hi + 1].copy()))
    return out


def _bins(grid: np.ndarray, fs: float, x: np.ndarray, y: np.ndarray, window_s: float):
    """Welch cross spectra of ``x`` (the reference) with ``y``: frequencies, S_xy, S_xx, S_yy."""
    nper = int(min(len(grid), max(16, round(window_s * fs))))
    f, sxy = csd(x, y, fs=fs, nperseg=nper)
    _, sxx = welch(x, fs=fs, nperseg=nper)
    _, syy = welch(y, fs=fs, nperseg=nper)
    return f, sxy, sxx, syy


def estimate_from_signals(time_s: np.ndarray, rate_rad_s: np.ndarray, output: np.ndarray, chirp: np.ndarray,
                          f_start_hz: float = math.nan, f_stop_hz: float = math.nan) -> dict | None:
    """The frequency-response estimate on one axis's signals (one time base; s, rad/s,
    normalised output, chirp units).

    Returns ``{"B", "tau", "a", "per_bin_B", "freq_hz", "strength", "n"}`` or None (too few
    samples, or fewer than :data:`MIN_BINS` frequencies where the chirp drives both the output
    and the rate). See the module docstring for the model and the fit.
    """
    t = np.asarray(time_s, dtype=np.float64)
    rate_rad_s, output, chirp = (np.asarray(v, dtype=np.float64) for v in (rate_rad_s, output, chirp))
    ok = np.isfinite(t) & np.isfinite(rate_rad_s) & np.isfinite(output) & np.isfinite(chirp)
    t, rate_rad_s, output, chirp = t[ok], rate_rad_s[ok], output[ok], chirp[ok]
    if len(t) < 64 or np.any(np.diff(t) <= 0):
        return None
    fs = 1.0 / float(np.median(np.diff(t)))
    grid = t[0] + np.arange(int(math.floor((t[-1] - t[0]) * fs)) + 1) / fs
    w = np.interp(grid, t, rate_rad_s)
    u = np.interp(grid, t, output)
    z = np.interp(grid, t, chirp)
    w, u, z = (v - v.mean() for v in (w, u, z))
    f, szu, szz, suu = _bins(grid, fs, z, u, WINDOW_S)
    _, szw, _, sww = _bins(grid, fs, z, w, WINDOW_S)
    with np.errstate(divide="ignore", invalid="ignore"):
        coh_u = np.abs(szu) ** 2 / (szz * suu)
        coh_w = np.abs(szw) ** 2 / (szz * sww)
        h = szw / szu  # the plant's frequency response, output -> body rate
    lo = max(f_start_hz if math.isfinite(f_start_hz) else 0.0, 2.0 / WINDOW_S)
    hi = min(f_stop_hz if math.isfinite(f_stop_hz) else np.inf, MAX_FIT_FRACTION * fs)
    use = (f >= lo) & (f <= hi) & (coh_u >= MIN_COHERENCE) & (coh_w >= MIN_COHERENCE) & np.isfinite(h) & (h != 0)
    if use.sum() < MIN_BINS:
        return None
    s = 2j * np.pi * f[use]
    inv = 1.0 / h[use]
    # 1 / G(s) = (1 + tau s)(s + a) / B = c0 + c1 s + c2 s^2, fitted with relative weights
    basis = np.column_stack([np.ones_like(s), s, s ** 2]) / inv[:, None]
    target = np.ones(len(s), dtype=complex)
    design = np.vstack([basis.real, basis.imag])
    coef, *_ = np.linalg.lstsq(design, np.concatenate([target.real, target.imag]), rcond=None)
    c0, c1, c2 = (float(v) for v in coef)
    if c1 <= 0:
        return None
    disc = c1 * c1 - 4.0 * c0 * c2
    if abs(c0 * c2) < 1e-18 or disc < 0:
        b = 1.0 / c1
    else:
        b = (c1 - math.sqrt(disc)) / (2.0 * c0 * c2)
    tau, a = c2 * b, c0 * b
    per_bin = np.abs(h[use] * (1.0 + tau * s) * (s + a))
    strength = float(np.sqrt(np.median(coh_u[use])))
    return {"B": b, "tau": tau, "a": a, "per_bin_B": per_bin, "freq_hz": f[use], "strength": strength,
            "n": len(grid)}


def identify_segment(rec: RecordedSignals, segment: SysIdSegment) -> SysIdEstimate | None:
    """:func:`estimate_from_signals` on ``segment`` with the body rate (the vehicle's: ``rec`` as
    the replay's plant takes it) and the rate-controller output of its axis; None when ``rec``
    lacks them there. The estimate is claimed on the module docstring's terms; ``why`` says
    which failed."""
    if rec.rates is None or rec.rate_outputs is None:
        return None
    i = AXES.index(segment.axis)
    t = rec.rate_outputs.time_s
    keep = (t >= segment.start_s) & (t <= segment.end_s)
    if keep.sum() < 64:
        return None
    ts = t[keep]
    rate_hz = rec.rate_outputs.within(segment.start_s, segment.end_s).rate_hz
    found = estimate_from_signals(ts, rec.rates.at(ts, i), rec.rate_outputs.values[keep, i],
                                  np.interp(ts, segment.time_s, segment.chirp), segment.f_start_hz, segment.f_stop_hz)
    if found is None:
        return None
    b, tau, a = found["B"], found["tau"], found["a"]
    per_bin = found["per_bin_B"]
    p10, p90 = (float(v) for v in np.percentile(per_bin, [10, 90]))
    why = []
    if not (math.isfinite(rate_hz) and rate_hz >= MIN_RATE_HZ):
        why.append(f"RATE logged at {rate_hz:.0f} Hz during the chirp (needs {MIN_RATE_HZ:g} Hz)")
    if segment.end_s - segment.start_s < MIN_DURATION_S:
        why.append(f"the chirp lasts {segment.end_s - segment.start_s:.1f} s (needs {MIN_DURATION_S:g} s)")
    if not (b > 0 and p10 > 0):
        why.append("the fitted effectiveness is not positive")
    elif p90 / p10 > MAX_BAND_SPREAD:
        why.append(f"the frequencies disagree (B {p10:.3g}-{p90:.3g} rad/s^2 from the 10th to the 90th percentile, "
                   f"more than {MAX_BAND_SPREAD:g}x)")
    claimed = not why
    lag_claimed = claimed and LAG_BOUNDS_S[0] <= tau <= LAG_BOUNDS_S[1]
    low, high = min(p10, b / (1.0 + MIN_REL_RANGE)), max(p90, b * (1.0 + MIN_REL_RANGE))
    lag_half = max(LAG_REL_RANGE * abs(tau), LAG_MIN_RANGE_S)
    return SysIdEstimate(segment, b, low, high, tau, max(0.0, tau - lag_half), tau + lag_half, a, found["strength"],
                         (float(found["freq_hz"].min()), float(found["freq_hz"].max())), len(per_bin),
                         found["n"], claimed, bool(lag_claimed), "; ".join(why))


def from_chirp(est: Estimate) -> bool:
    """Whether an effectiveness estimate was identified from a SYSTEMID chirp (:func:`with_sysid`)."""
    return est.provenance == "identified" and est.source.startswith("SYSTEMID ")


def with_sysid(ident: IdentifiedVehicle, estimates: Sequence[SysIdEstimate]) -> IdentifiedVehicle:
    """``ident`` with the effectiveness of every axis a chirp identified (``identified``; the
    claimed chirp with the most usable frequencies where an axis has several) and the motor lag
    where a claimed chirp pins it (the median over them, its range their union), plus one note
    per chirp: what it gave, or why it was not used. The rate damping stays as it was: the
    chirp's estimate of it is not reliable under gusts (known truth: -2.6 to 1.3 1/s for 1)."""
    eff = dict(ident.effectiveness)
    notes = list(ident.notes)
    best: dict[str, SysIdEstimate] = {}
    for est in estimates:
        if est.claimed:
            if est.segment.axis not in best or est.bins > best[est.segment.axis].bins:
                best[est.segment.axis] = est
            notes.append(f"{est.segment.axis} effectiveness from {est.describe()}")
        else:
            notes.append(f"{est.segment.describe()} not used for the {est.segment.axis} effectiveness: {est.why}")
    for axis, est in best.items():
        eff[axis] = Estimate(est.effectiveness_rad_s2, est.low_rad_s2, est.high_rad_s2, "rad/s^2", "identified",
                             est.describe(),
                             f"range: the frequencies' 10th-90th percentile, at least {MIN_REL_RANGE:.0%} either side "
                             "(the estimate's scatter on known truth)")
    motor = ident.motor_time_constant
    lags = [e for e in estimates if e.lag_claimed]
    if lags:
        value = float(np.median([e.motor_lag_s for e in lags]))
        motor = Estimate(value, min(e.lag_low_s for e in lags), max(e.lag_high_s for e in lags), "s", "identified",
                         "SYSTEMID chirp frequency response (first-order lag of the output to the body rate; "
                         + ", ".join(f"{e.segment.axis} {e.motor_lag_s * 1000:.0f} ms" for e in lags) + ")",
                         f"stands for the loop and ESC delay too; range at least {LAG_REL_RANGE:.0%} or "
                         f"{LAG_MIN_RANGE_S * 1000:.0f} ms either side")
    return dataclasses.replace(ident, effectiveness=eff, motor_time_constant=motor, notes=tuple(notes))


def unreplayed_spans(segments: Sequence[SysIdSegment]) -> list[tuple[float, float, str]]:
    """The chirps a self-replay cannot fly: those in the rate target or the mixer input (the
    as_flown model injects no chirp; an angle-target chirp is in ATT.Des*, the replay's reference,
    and is flown). ``(start_s, end_s, reason)`` each."""
    return [(s.start_s, s.end_s, f"{s.describe()}: the as_flown model injects no chirp, so the self-replay cannot "
             "fly it (it identifies the plant instead)") for s in segments if s.loop in ("rate", "mixer")]
