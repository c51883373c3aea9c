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
the disturbance does not dominate). The body rate ``w`` is SIDD's own (Gx/Gy/Gz, the unfiltered
gyro): RATE's is after INS_GYRO_FILTER and the notches, whose phase lag would be taken for the
plant's. ``1 / G`` with ``a`` held at :data:`DAMPING_HELD_PER_S` (the sweep cannot pin it, and a
free one leaks into ``B``) is linear in ``1 / B`` and ``tau / B``, fitted to ``H`` in relative
error ``|H / G - 1|``. Each frequency's own effectiveness ``|H (1 + tau s)(s + a)|`` says whether
the model holds across the sweep.

The effectiveness and the motor lag are claimed (``identified``) when RATE resolves the chirp
(:data:`MIN_RATE_HZ`), the chirp lasts :data:`MIN_DURATION_S`, at least :data:`MIN_BINS`
frequencies qualify, their effectiveness spreads (10th-90th percentile) by at most
:data:`MAX_BAND_SPREAD` and the lag lies in :data:`LAG_BOUNDS_S`; the range is that spread, at
least ``value / (1 + MIN_REL_RANGE)`` to ``value x (1 + MIN_REL_RANGE)``. A chirp ends where the
mode stopped injecting (its stop texts, or leaving the mode): SIDD logs the waveform on.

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

from flightlog.evaluation.signals import mode_intervals
from flightlog.log import FlightLog
from flightlog.replay.identify import Estimate, IdentifiedVehicle
from flightlog.replay.recorded import RecordedSignals

AXES = ("roll", "pitch", "yaw")
#: SID_AXIS -> (body axis, the loop the chirp enters); 4-6 (RECOVER) enter the angle target with
#: input shaping and the rate feed-forward off; 13 and up (mixer thrust, position and velocity
#: disturbances in newer firmware) identify no attitude axis here
SID_AXES = {1: ("roll", "angle"), 2: ("pitch", "angle"), 3: ("yaw", "angle"),
            4: ("roll", "recover"), 5: ("pitch", "recover"), 6: ("yaw", "recover"),
            7: ("roll", "rate"), 8: ("pitch", "rate"), 9: ("yaw", "rate"),
            10: ("roll", "mixer"), 11: ("pitch", "mixer"), 12: ("yaw", "mixer")}
#: ArduCopter's SYSTEMID flight mode number
SYSTEMID_MODE = 25
#: the SIDS record precedes its chirp's first non-zero sample by at most this (the mode waits
#: 1 s before injecting), s
SIDS_LEAD_S = 3.0
#: texts with which the mode ends its injection before the chirp's end (SIDD logs on)
STOP_TEXTS = ("SystemID Stopped", "SystemID Finished", "SystemID Parameter Error")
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
#: the rate damping held in the fit, 1/s: at the sweep's usable frequencies (above ~3 Hz, 20 rad/s)
#: a damping of a few 1/s changes the response by a / w, a few per cent
DAMPING_HELD_PER_S = 0.0
#: fewest usable frequencies for an estimate
MIN_BINS = 6
#: the per-frequency effectiveness (10th-90th percentile) may spread by at most this factor for a claim
MAX_BAND_SPREAD = 1.5
#: the claimed range reaches at least this factor either way (value / (1 + f) to value x (1 + f)): the estimate's scatter on
#: known truth (a 40 s chirp through a 5 rad/s^2 rms disturbance, 10 seeds each, with and without a
#: 20 Hz gyro filter in the loop: within 12 %, mean error -2.5 %; tests/test_replay_sysid.py)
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
    """One chirp: ``axis`` (roll / pitch / yaw; None when its SID_AXIS identifies no attitude axis
    or no SIDS record names it), ``loop`` (angle / recover / rate / mixer / other), the SID_AXIS
    number (None without SIDS), its span (s since boot: from the first non-zero SIDD.Targ to the
    last one before the mode stopped injecting), the chirp's own settings, its samples and the
    unfiltered body rates SIDD logs with them (rad/s, (n, 3); None without Gx/Gy/Gz)."""

    axis: str | None
    loop: str
    sid_axis: int | None
    start_s: float
    end_s: float
    f_start_hz: float
    f_stop_hz: float
    magnitude: float
    time_s: np.ndarray
    chirp: np.ndarray
    gyro_rad_s: np.ndarray | None = None
    stopped: str = ""

    def describe(self) -> str:
        what = (f"SID_AXIS {self.sid_axis} ({self.axis}, {self.loop} chirp {self.f_start_hz:g}-{self.f_stop_hz:g} Hz, "
                f"magnitude {self.magnitude:g})" if self.axis is not None else
                f"SID_AXIS {self.sid_axis if self.sid_axis is not None else 'unknown (no SIDS record)'}")
        return (f"SYSTEMID {self.start_s:.1f}-{self.end_s:.1f} s, {what}"
                + (f", ended by '{self.stopped}'" if self.stopped else ""))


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
    coherence: float
    band_hz: tuple[float, float]
    bins: int
    n: int
    claimed: bool
    why: str = ""

    @property
    def lag_claimed(self) -> bool:
        """The motor lag is claimed with the effectiveness (its bounds are part of the claim)."""
        return self.claimed

    def describe(self) -> str:
        return (f"{self.segment.describe()}: frequency response against the logged chirp (SIDD.Targ), "
                f"{self.bins} frequencies {self.band_hz[0]:.2g}-{self.band_hz[1]:.2g} Hz (median coherence "
                f"{self.coherence ** 2:.2f}), {self.n} samples; B {self.effectiveness_rad_s2:.3g} rad/s^2 "
                f"[{self.low_rad_s2:.3g}, {self.high_rad_s2:.3g}] (10th-90th percentile over the frequencies), "
                f"motor lag {self.motor_lag_s * 1000:.0f} ms [{self.lag_low_s * 1000:.0f}, {self.lag_high_s * 1000:.0f}]")


def _setting(row, name: str) -> float:
    try:
        return float(row.get(name, math.nan))
    except (TypeError, ValueError, OverflowError):
        return math.nan


def sysid_segments(log: FlightLog) -> list[SysIdSegment]:
    """The log's SYSTEMID chirps from its SIDD rows (module docstring).

    SIDD rows are split into chirps at gaps of :data:`SEGMENT_GAP_S`, where SIDD.Time starts
    again, and at every SIDS record. A chirp spans its non-zero SIDD.Targ samples, ended where the
    mode stopped injecting: its stop texts (:data:`STOP_TEXTS`; SIDD logs on after them) or the
    end of the SYSTEMID mode. Its SID_AXIS and settings come from the SIDS record logged at most
    :data:`SIDS_LEAD_S` before its first non-zero sample; without one the axis is unknown (the
    chirp is then only kept out of the replay)."""
    sidd, sids = log.messages.get("SIDD"), log.messages.get("SIDS")
    if sidd is None or not len(sidd) or not {"time_s", "Targ"} <= set(sidd.columns):
        return []
    t = sidd["time_s"].to_numpy(dtype=np.float64)
    z = sidd["Targ"].to_numpy(dtype=np.float64)
    wave_t = sidd["Time"].to_numpy(dtype=np.float64) if "Time" in sidd.columns else np.full(len(t), np.nan)
    gyro = (np.radians(np.column_stack([sidd[c].to_numpy(dtype=np.float64) for c in ("Gx", "Gy", "Gz")]))
            if {"Gx", "Gy", "Gz"} <= set(sidd.columns) else None)
    ok = np.isfinite(t) & np.isfinite(z)
    order = np.argsort(t[ok], kind="stable")
    t, z, wave_t = t[ok][order], z[ok][order], wave_t[ok][order]
    gyro = gyro[ok][order] if gyro is not None else None
    if len(t) < 2:
        return []
    setups = (sids.sort_values("time_s", kind="stable").reset_index(drop=True)
              if sids is not None and len(sids) and {"time_s", "Ax"} <= set(sids.columns) else None)
    setup_t = setups["time_s"].to_numpy(dtype=np.float64) if setups is not None else np.zeros(0)
    cut = (np.diff(t) > SEGMENT_GAP_S) | (np.diff(wave_t) < 0)
    cut |= np.searchsorted(setup_t, t[1:], side="right") > np.searchsorted(setup_t, t[:-1], side="right")
    stop_text = {x.time_s: x.text for x in log.texts if x.text.startswith(STOP_TEXTS)}
    stops = sorted(stop_text)
    modes = mode_intervals(log, (SYSTEMID_MODE,))
    out = []
    for part in np.split(np.arange(len(t)), np.nonzero(cut)[0] + 1):
        active = part[z[part] != 0.0]
        if len(active) < 2:
            continue
        lo = int(active[0])
        end_s, stopped = float(t[active[-1]]), ""
        later = [x for x in stops if t[lo] <= x <= end_s]
        if later:
            end_s, stopped = later[0], stop_text[later[0]]
        inside = [b for a, b in modes if a <= t[lo] < b]
        if inside and inside[0] < end_s:
            end_s, stopped = inside[0], "the SYSTEMID mode ended"
        keep = part[(t[part] >= t[lo]) & (t[part] <= end_s)]
        if len(keep) < 2:
            continue
        near = np.nonzero((setup_t <= t[lo]) & (setup_t >= t[lo] - SIDS_LEAD_S))[0]
        row = setups.iloc[int(near[-1])] if len(near) else None
        sid_axis = None
        if row is not None:
            value = _setting(row, "Ax")
            sid_axis = int(value) if math.isfinite(value) else None
        axis, loop = SID_AXES.get(sid_axis, (None, "other")) if sid_axis is not None else (None, "other")
        out.append(SysIdSegment(axis, loop, sid_axis, float(t[lo]), end_s,
                                _setting(row, "FSt") if row is not None else math.nan,
                                _setting(row, "FSp") if row is not None else math.nan,
                                _setting(row, "Mag") if row is not None else math.nan,
                                t[keep].copy(), z[keep].copy(), gyro[keep].copy() if gyro is not None else None,
                                stopped))
    return out


def _bins(grid: np.ndarray, fs: float, x: np.ndarray, y: np.ndarray, window_s: float):
    """Welch cross spectra of ``x`` (the reference) with ``y``: frequencies, S_xy, S_xx, S_yy."""
    nper = int(min(len(grid), max(16, round(window_s * fs))))
    f, sxy = csd(x, y, fs=fs, nperseg=nper)
    _, sxx = welch(x, fs=fs, nperseg=nper)
    _, syy = welch(y, fs=fs, nperseg=nper)
    return f, sxy, sxx, syy


def estimate_from_signals(time_s: np.ndarray, rate_rad_s: np.ndarray, output: np.ndarray, chirp: np.ndarray,
                          f_start_hz: float = math.nan, f_stop_hz: float = math.nan) -> dict | str:
    """The frequency-response estimate on one axis's signals (one time base; s, rad/s,
    normalised output, chirp units).

    Returns ``{"B", "tau", "a", "per_bin_B", "freq_hz", "strength", "n"}``, or a string saying why
    there is no estimate (too few samples; fewer than :data:`MIN_BINS` frequencies where the chirp
    drives both the output and the rate; a response the model does not fit). See the module
    docstring for the model and the fit.
    """
    t = np.asarray(time_s, dtype=np.float64)
    rate_rad_s, output, chirp = (np.asarray(v, dtype=np.float64) for v in (rate_rad_s, output, chirp))
    ok = np.isfinite(t) & np.isfinite(rate_rad_s) & np.isfinite(output) & np.isfinite(chirp)
    t, rate_rad_s, output, chirp = t[ok], rate_rad_s[ok], output[ok], chirp[ok]
    if len(t) < 64 or np.any(np.diff(t) <= 0):
        return f"{len(t)} usable samples"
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
        return (f"fewer than {MIN_BINS} frequencies where the chirp explains {MIN_COHERENCE:.0%} of the output's and "
                "the rate's power")
    s = 2j * np.pi * f[use]
    # 1 / G(s) = (1 + tau s)(s + a) / B with the damping held at DAMPING_HELD_PER_S (the sweep's
    # frequencies cannot pin it, and a free one leaks into B): linear in (1 / B, tau / B), fitted in
    # relative error |H / G - 1|
    a = DAMPING_HELD_PER_S
    basis = np.column_stack([s + a, s * (s + a)]) * h[use][:, None]
    design = np.vstack([basis.real, basis.imag])
    target = np.concatenate([np.ones(len(s)), np.zeros(len(s))])
    (inv_b, tau_over_b), *_ = np.linalg.lstsq(design, target, rcond=None)
    if not inv_b > 0:
        return "the response does not fit the model (no positive effectiveness)"
    b, tau = 1.0 / float(inv_b), float(tau_over_b) / float(inv_b)
    per_bin = np.abs(h[use] * (1.0 + tau * s) * (s + a))
    strength = float(np.sqrt(np.median(coh_u[use])))
    return {"B": b, "tau": tau, "a": a, "per_bin_B": per_bin, "freq_hz": f[use], "strength": strength,
            "n": len(grid)}


def _unclaimed(segment: SysIdSegment, why: str, n: int = 0) -> SysIdEstimate:
    nan = math.nan
    return SysIdEstimate(segment, nan, nan, nan, nan, nan, nan, nan, (nan, nan), 0, n, False, why)


def identify_segment(rec: RecordedSignals, segment: SysIdSegment) -> SysIdEstimate | None:
    """The chirp's estimate for its axis (None for a chirp that names no attitude axis).

    The body rate is SIDD's own (Gx/Gy/Gz: the unfiltered gyro, logged at the chirp's samples),
    else ``rec``'s rates (the filtered gyro, said so: its filter distorts the response); the
    output is RATE's, on the chirp's samples. The estimate is claimed on the module docstring's
    terms; ``why`` says what failed, and an estimate that could not be made has NaN values.
    """
    if segment.axis is None:
        return None
    if rec.rate_outputs is None:
        return _unclaimed(segment, "the log has no RATE outputs")
    i = AXES.index(segment.axis)
    ts = segment.time_s
    out_t = rec.rate_outputs.time_s
    inside = (out_t >= segment.start_s) & (out_t <= segment.end_s)
    rate_hz = rec.rate_outputs.within(segment.start_s, segment.end_s).rate_hz
    if inside.sum() < 2 or not (math.isfinite(rate_hz) and rate_hz >= MIN_RATE_HZ):
        return _unclaimed(segment, f"RATE logged at {rate_hz:.0f} Hz during the chirp (needs {MIN_RATE_HZ:g} Hz)"
                          if math.isfinite(rate_hz) else "no RATE output during the chirp", int(inside.sum()))
    if segment.end_s - segment.start_s < MIN_DURATION_S:
        return _unclaimed(segment, f"the chirp lasts {segment.end_s - segment.start_s:.1f} s (needs "
                          f"{MIN_DURATION_S:g} s)", len(ts))
    output = np.interp(ts, out_t[inside], rec.rate_outputs.values[inside, i])
    if segment.gyro_rad_s is not None:
        rate, rate_note = segment.gyro_rad_s[:, i], ""
    elif rec.rates is not None:
        rate, rate_note = rec.rates.at(ts, i), "; body rate from RATE (filtered gyro: SIDD has no Gx/Gy/Gz)"
    else:
        return _unclaimed(segment, "no body rate during the chirp", len(ts))
    found = estimate_from_signals(ts, rate, output, segment.chirp, segment.f_start_hz, segment.f_stop_hz)
    if isinstance(found, str):
        return _unclaimed(segment, found + rate_note, len(ts))
    b, tau = found["B"], found["tau"]
    per_bin = found["per_bin_B"]
    p10, p90 = (float(v) for v in np.percentile(per_bin, [10, 90]))
    why = []
    if not (b > 0 and p10 > 0):
        why.append("the fitted effectiveness is not positive")
    elif p90 / p10 > MAX_BAND_SPREAD:
        why.append(f"the frequencies disagree (B {p10:.3g}-{p90:.3g} rad/s^2 from the 10th to the 90th percentile, "
                   f"more than {MAX_BAND_SPREAD:g}x)")
    if not LAG_BOUNDS_S[0] <= tau <= LAG_BOUNDS_S[1]:
        why.append(f"the fitted motor lag {tau * 1000:.0f} ms is outside {LAG_BOUNDS_S[0] * 1000:.0f}-"
                   f"{LAG_BOUNDS_S[1] * 1000:.0f} ms: the model does not describe the response")
    claimed = not why
    low, high = min(p10, b / (1.0 + MIN_REL_RANGE)), max(p90, b * (1.0 + MIN_REL_RANGE))
    lag_half = max(LAG_REL_RANGE * abs(tau), LAG_MIN_RANGE_S)
    return SysIdEstimate(segment, b, low, high, tau, max(0.0, tau - lag_half), tau + lag_half, found["strength"],
                         (float(found["freq_hz"].min()), float(found["freq_hz"].max())), len(per_bin),
                         found["n"], claimed, "; ".join(why) + (rate_note if why else ""))


def from_chirp(est: Estimate) -> bool:
    """Whether an effectiveness estimate was identified from a SYSTEMID chirp (:func:`with_sysid`)."""
    return est.provenance == "identified" and est.source.startswith("SYSTEMID ")


def with_sysid(ident: IdentifiedVehicle, estimates: Sequence[SysIdEstimate]) -> IdentifiedVehicle:
    """``ident`` with the effectiveness of every axis a chirp identified (``identified``; the
    claimed chirp with the most usable frequencies where an axis has several) and the motor lag
    where a claimed chirp pins it (the median over them, its range their union), plus one note
    per chirp: what it gave, or why it was not used. The motor lag comes from the roll and pitch
    chirps where there are any (yaw's response lag includes the rotors' drag-torque dynamics). The
    rate damping stays as it was (the fit holds it; module docstring)."""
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
                             f"range: the frequencies' 10th-90th percentile, at least the value / and x "
                             f"{1 + MIN_REL_RANGE:g} (the estimate's scatter on known truth)")
    motor = ident.motor_time_constant
    lags = [e for e in estimates if e.lag_claimed]
    lags = [e for e in lags if e.segment.axis in ("roll", "pitch")] or lags
    if lags:
        value = float(np.median([e.motor_lag_s for e in lags]))
        motor = Estimate(value, min(e.lag_low_s for e in lags), max(e.lag_high_s for e in lags), "s", "identified",
                         "SYSTEMID chirp frequency response (first-order lag of the output to the body rate; "
                         + ", ".join(f"{e.segment.axis} {e.motor_lag_s * 1000:.0f} ms" for e in lags) + ")",
                         f"stands for the loop and ESC delay too; range at least {LAG_REL_RANGE:.0%} or "
                         f"{LAG_MIN_RANGE_S * 1000:.0f} ms either side")
    return dataclasses.replace(ident, effectiveness=eff, motor_time_constant=motor, notes=tuple(notes))


def unreplayed_spans(segments: Sequence[SysIdSegment]) -> list[tuple[float, float, str]]:
    """The chirps a self-replay cannot fly, ``(start_s, end_s, reason)`` each: every one except an
    angle-target chirp (SID_AXIS 1-3), which is in ATT.Des* (the replay's reference) and is flown.
    A rate-target or mixer chirp is an injection the as_flown model does not make; RECOVER (4-6)
    turns input shaping and the rate feed-forward off, which the model does not switch; others
    (13 and up, or no SIDS record) inject what the model does not have."""
    out = []
    for s in segments:
        if s.loop == "angle":
            continue
        why = {"rate": "the as_flown model injects no chirp (it identifies the plant instead)",
               "mixer": "the as_flown model injects no chirp (it identifies the plant instead)",
               "recover": "input shaping and the rate feed-forward are off during a RECOVER chirp, which the "
                          "as_flown model does not switch"}.get(s.loop, "an injection the as_flown model does not have")
        out.append((s.start_s, s.end_s, f"{s.describe()}: {why}"))
    return out
