"""Gyro and accelerometer spectra at the rate they were logged: per flight, over time and over
throttle, in the manner of ArduPilot WebTools' Filter Review.

Sources, best first (:func:`spectrum` with ``source="auto"``):

* the batch sampler, ``ISBH`` + ``ISBD`` (``INS_LOG_BAT_MASK``): blocks of ``smp_cnt``
  consecutive samples at ``smp_rate`` (typically 1024 samples at 1-8 kHz); sample = stored
  int16 / ``mul`` (gyro rad/s, accel m/s/s). ``INS_LOG_BAT_OPT`` says what was sampled: bit 1
  post-filter, bit 2 pre- and post-filter (then a post-filter block's instance is the IMU's
  instance plus the number of IMUs, as ``AP_InertialSensor::BatchSampler::Write_ISBH`` writes
  it), else the raw (pre-filter) sensor data;
* the ``IMU`` message (filtered gyro/accel, decimated to the logging rate — usually 25-50 Hz,
  the loop rate with ``INS_FAST_SAMPLE``/IMU_FAST — without an anti-alias filter, so noise above
  half that rate folds down into the spectrum).

Method: Welch's averaged periodogram (Hann window, mean removed per segment): each batch block
is one segment; ``IMU`` data is cut into ``segment_s`` segments with 50 % overlap inside each
stretch without a logging pause. PSD units are (deg/s)^2/Hz (gyro) and (m/s/s)^2/Hz (accel).
The spectrum reaches only to the Nyquist frequency (half the sample rate): where that is below
the motor-noise band (the notch frequency, or 50 Hz without one) the result says so
("IMU logged at 25 Hz: spectrum only to 12.5 Hz, too slow to see motor noise").

A :class:`Spectrogram` keeps one PSD per segment with its time and the mean motor throttle over
it, and averages into throttle bins with :meth:`Spectrogram.by_throttle`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from flightlog.ardupilot import int_setting
from flightlog.evaluation.dsp import find_peaks, periodogram
from flightlog.evaluation.filters import motor_throttle
from flightlog.evaluation.logseries import (clean_dict, frame_of, instance_frames, logged_rate_hz, rows_between,
                                            stretches, values)
from flightlog.log import FlightLog

AXES = ("x", "y", "z")
SENSORS = ("gyro", "accel")
UNITS = {"gyro": "deg/s", "accel": "m/s/s"}
_IMU_COLUMNS = {"gyro": ("GyrX", "GyrY", "GyrZ"), "accel": ("AccX", "AccY", "AccZ")}
#: ISBH.type: 0 accelerometer, 1 gyro
_ISB_TYPE = {"accel": 0, "gyro": 1}
#: motor noise is expected above this (Hz) when no notch frequency says better
MOTOR_NOISE_FLOOR_HZ = 50.0


@dataclass(frozen=True)
class SpectrumParameters:
    """Spectrum estimation settings.

    Attributes
    ----------
    segment_s : float
        Welch segment length for IMU data (2 s: 0.5 Hz resolution); batch blocks are one
        segment each.
    overlap : float
        Segment overlap for IMU data (0.5).
    min_segments : int
        Fewer segments than this in the window: no spectrum (3).
    peaks : int
        Peaks reported per axis (3).
    max_step_factor : float
        A step longer than this many nominal sample intervals ends a stretch (3).
    """

    segment_s: float = 2.0
    overlap: float = 0.5
    min_segments: int = 3
    peaks: int = 3
    max_step_factor: float = 3.0


DEFAULT_SPECTRUM_PARAMETERS = SpectrumParameters()


@dataclass(frozen=True)
class Peak:
    """A spectral peak of one axis: frequency (Hz) and PSD there (unit^2/Hz)."""

    axis: str
    freq_hz: float
    psd: float

    def to_dict(self) -> dict:
        return clean_dict({"axis": self.axis, "freq_hz": self.freq_hz, "psd": self.psd})


@dataclass(frozen=True, eq=False)
class Segments:
    """Equal-length sample blocks of one sensor: ``data`` shape (n, 3, length), start times
    ``time_s`` (s) and sample rate (Hz)."""

    sensor: str
    instance: int
    source: str
    stage: str
    sample_rate_hz: float
    time_s: np.ndarray
    data: np.ndarray
    lost: int = 0


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Averaged PSD of one sensor instance over a window.

    ``available`` is False when there is no spectrum, and ``note`` says why; ``note`` also
    carries the Nyquist warning when the spectrum cannot reach the motor-noise band.
    """

    sensor: str
    instance: int
    source: str
    stage: str
    unit: str
    start_s: float
    end_s: float
    sample_rate_hz: float
    n_segments: int
    freq_hz: np.ndarray = field(repr=False)
    psd: dict = field(repr=False)
    peaks: tuple[Peak, ...] = ()
    note: str = ""

    @property
    def available(self) -> bool:
        return self.freq_hz.size > 0

    @property
    def nyquist_hz(self) -> float:
        return self.sample_rate_hz / 2.0

    @property
    def psd_unit(self) -> str:
        return f"({self.unit})^2/Hz"

    def to_dict(self) -> dict:
        return clean_dict({
            "sensor": self.sensor, "instance": self.instance, "source": self.source, "stage": self.stage,
            "unit": self.unit, "psd_unit": self.psd_unit, "start_s": self.start_s, "end_s": self.end_s,
            "sample_rate_hz": self.sample_rate_hz, "nyquist_hz": self.nyquist_hz, "n_segments": self.n_segments,
            "available": self.available, "note": self.note, "peaks": [p.to_dict() for p in self.peaks],
            "freq_hz": self.freq_hz.tolist(), "psd": {a: v.tolist() for a, v in self.psd.items()}})

    def to_frame(self) -> pd.DataFrame:
        """Columns ``freq_hz, x, y, z`` (PSD per axis)."""
        return pd.DataFrame({"freq_hz": self.freq_hz, **{a: self.psd[a] for a in AXES if a in self.psd}})


@dataclass(frozen=True, eq=False)
class ThrottleSpectrum:
    """PSD averaged per throttle bin: ``psd[axis]`` shape (n_bins, n_freq); ``count`` segments
    per bin (rows with 0 segments are NaN)."""

    throttle_edges: np.ndarray
    freq_hz: np.ndarray
    psd: dict
    count: np.ndarray


@dataclass(frozen=True, eq=False)
class Spectrogram:
    """One PSD per segment: ``psd[axis]`` shape (n_segments, n_freq), ``time_s`` the segment
    centres (s), ``throttle`` the mean motor throttle over each segment (NaN unknown)."""

    sensor: str
    instance: int
    source: str
    stage: str
    unit: str
    time_s: np.ndarray
    throttle: np.ndarray
    throttle_source: str
    freq_hz: np.ndarray
    psd: dict
    note: str = ""

    @property
    def available(self) -> bool:
        return self.time_s.size > 0 and self.freq_hz.size > 0

    def by_throttle(self, bin_width: float = 0.05) -> ThrottleSpectrum:
        """PSD averaged over segments in throttle bins ``[lo, lo + bin_width)`` of ``bin_width`` (0..1)."""
        edges = np.round(np.arange(0.0, 1.0 + bin_width / 2, bin_width), 12)  # 0.3, not 0.30000000000000004
        idx = np.clip(np.digitize(self.throttle, edges) - 1, 0, edges.size - 2)
        ok = np.isfinite(self.throttle)
        count = np.bincount(idx[ok], minlength=edges.size - 1)
        out = {}
        for axis, p in self.psd.items():
            acc = np.zeros((edges.size - 1, self.freq_hz.size))
            np.add.at(acc, idx[ok], p[ok])
            with np.errstate(invalid="ignore", divide="ignore"):
                out[axis] = acc / count[:, None]
            out[axis][count == 0] = np.nan
        return ThrottleSpectrum(edges, self.freq_hz, out, count)


# ----------------------------------------------------------------------------- data


def imu_instances(log: FlightLog) -> list[int]:
    """Instances that have IMU records (IMU.I, or IMU/IMU2/IMU3)."""
    return sorted(instance_frames(log, "IMU", "I"))


def _imu_segments(log: FlightLog, sensor: str, instance: int, start_s: float, end_s: float,
                  p: SpectrumParameters) -> Segments | str:
    frames = instance_frames(log, "IMU", "I")
    frame = frames.get(instance)
    cols = _IMU_COLUMNS[sensor]
    if frame is None or not set(cols) <= set(frame.columns):
        return f"no IMU {instance} {sensor} data"
    rate = logged_rate_hz(frame["time_s"].to_numpy(dtype=np.float64))
    rows = rows_between(frame, start_s, end_s)
    if rows is None or not np.isfinite(rate):
        return f"no IMU {instance} record in the window"
    t = rows["time_s"].to_numpy(dtype=np.float64)
    scale = 180.0 / np.pi if sensor == "gyro" else 1.0
    xyz = np.vstack([values(rows, c) * scale for c in cols])
    n = max(8, 2 * int(round(p.segment_s * rate / 2)))  # even: the last bin is the Nyquist frequency
    step = max(1, int(round(n * (1.0 - p.overlap))))
    blocks, starts = [], []
    for a, b in stretches(t, p.max_step_factor / rate):
        for k in range(a, b - n + 1, step):
            seg = xyz[:, k:k + n]
            if np.isfinite(seg).all():
                blocks.append(seg)
                starts.append(t[k])
    if not blocks:
        return (f"IMU {instance}: no stretch of {p.segment_s:g} s without a logging pause in the window "
                f"(logged at {rate:.0f} Hz)")
    return Segments(sensor, instance, "IMU", "filtered, decimated to the logging rate", rate, np.array(starts),
                    np.stack(blocks))


def _batch_stage(log: FlightLog, isb_instance: int, n_imu: int | None = None) -> tuple[int, str]:
    opt = int_setting(log.params, "INS_LOG_BAT_OPT")
    if opt & 4:
        n_imu = len(imu_instances(log)) if n_imu is None else n_imu
        if n_imu == 0:
            return isb_instance, "pre- or post-filter (INS_LOG_BAT_OPT 4, IMU count unknown)"
        return (isb_instance - n_imu, "post-filter") if isb_instance >= n_imu else (isb_instance, "pre-filter")
    if opt & 2:
        return isb_instance, "post-filter"
    return isb_instance, "pre-filter"


def _sample_matrix(column: np.ndarray) -> np.ndarray:
    """An object column of equal-length int16 arrays as a (rows, 32) float matrix (NaN rows where
    a record holds something else)."""
    out = np.full((column.size, 32), np.nan)
    for i, v in enumerate(column):
        a = np.asarray(v, dtype=np.float64).reshape(-1)
        if a.size == 32:
            out[i] = a
    return out


def batch_blocks(log: FlightLog) -> dict[str, list[tuple[int, str, float, float, np.ndarray]]]:
    """Complete batch-sampler blocks per sensor (``"gyro"``, ``"accel"``): ``(imu instance, stage,
    first sample time s, sample rate Hz, samples (3, n))``. Incomplete blocks (records lost) are
    left out."""
    head, data = frame_of(log, "ISBH"), frame_of(log, "ISBD")
    need_h = {"N", "type", "instance", "mul", "smp_cnt", "SampleUS", "smp_rate"}
    if head is None or data is None or not need_h <= set(head.columns) or not {"N", "seqno", "x", "y", "z"} <= set(data.columns):
        return {sensor: [] for sensor in SENSORS}
    th = head["time_s"].to_numpy(dtype=np.float64)
    td = data["time_s"].to_numpy(dtype=np.float64)
    owner = np.searchsorted(th, td, side="right") - 1  # the last header at or before each data row
    hn = head["N"].to_numpy()
    dn = data["N"].to_numpy()
    ok = (owner >= 0) & (hn[np.clip(owner, 0, None)] == dn)
    blocks: dict[str, list] = {sensor: [] for sensor in SENSORS}
    by_type = {v: k for k, v in _ISB_TYPE.items()}
    seqno = data["seqno"].to_numpy()
    xyz = [_sample_matrix(data[c].to_numpy()) for c in ("x", "y", "z")]
    order = np.lexsort((seqno, owner))
    order = order[ok[order]]
    bounds = np.flatnonzero(np.diff(owner[order])) + 1
    n_imu = len(imu_instances(log))  # once, not per block
    for rows in np.split(order, bounds):
        if rows.size == 0:
            continue
        h = int(owner[rows[0]])
        sensor = by_type.get(int(head["type"].iat[h]))
        if sensor is None:
            continue
        mul = float(head["mul"].iat[h])
        count = int(head["smp_cnt"].iat[h])
        if mul <= 0 or count <= 0:
            continue
        arr = np.vstack([m[rows].reshape(-1) for m in xyz])
        if arr.shape[1] < count or not np.isfinite(arr[:, :count]).all():
            continue
        instance, stage = _batch_stage(log, int(head["instance"].iat[h]), n_imu)
        blocks[sensor].append((instance, stage, float(head["SampleUS"].iat[h]) * 1e-6, float(head["smp_rate"].iat[h]),
                       arr[:, :count] / mul))
    return blocks


def _batch_segments(all_blocks: list, sensor: str, instance: int, start_s: float, end_s: float,
                    stage: str | None) -> Segments | str:
    blocks = [b for b in all_blocks if b[0] == instance and (stage is None or b[1] == stage)]
    if not blocks:
        return f"no batch-sampler (ISBD) {sensor} blocks for IMU {instance}"
    stages = sorted({b[1] for b in blocks})
    chosen = stage or ("pre-filter" if "pre-filter" in stages else stages[0])
    blocks = [b for b in blocks if b[1] == chosen]
    length = int(np.median([b[4].shape[1] for b in blocks]))
    rate = float(np.median([b[3] for b in blocks]))
    inside = [b for b in blocks if start_s <= b[2] and b[2] + length / rate <= end_s + 1e-6
              and b[4].shape[1] == length and abs(b[3] - rate) <= 0.01 * rate]
    if not inside:
        return f"no complete batch-sampler block of IMU {instance} inside the window"
    scale = 180.0 / np.pi if sensor == "gyro" else 1.0
    return Segments(sensor, instance, "ISBD", chosen, rate, np.array([b[2] for b in inside]),
                    np.stack([b[4] * scale for b in inside]))


def segments(log: FlightLog, sensor: str, instance: int, start_s: float, end_s: float, *, source: str = "auto",
             stage: str | None = None, params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS,
             blocks: list | None = None) -> Segments | str:
    """The sample blocks a spectrum is made of, or a string saying why there are none.

    ``source``: ``"auto"`` (batch sampler where logged, else IMU), ``"batch"`` or ``"imu"``;
    ``blocks``: ``batch_blocks(log)[sensor]`` when already at hand.
    """
    if sensor not in SENSORS:
        raise ValueError(f"sensor must be one of {SENSORS}, not {sensor!r}")
    notes = []
    if source in ("auto", "batch"):
        got = _batch_segments(batch_blocks(log)[sensor] if blocks is None else blocks, sensor, instance, start_s,
                              end_s, stage)
        if isinstance(got, Segments) or source == "batch":
            return got
        notes.append(got)
    got = _imu_segments(log, sensor, instance, start_s, end_s, params)
    if isinstance(got, str) and notes:
        return "; ".join(notes + [got])
    return got


# ----------------------------------------------------------------------------- estimation


def _periodograms(seg: Segments) -> tuple[np.ndarray, np.ndarray]:
    """(freq_hz, psd (n, 3, n_freq)) of every segment: Hann window, mean removed, one-sided."""
    n = seg.data.shape[-1]
    f, p = periodogram(seg.data, seg.sample_rate_hz, axis=-1)
    return f, p


def _peaks(freq: np.ndarray, psd: np.ndarray, axis: str, count: int) -> list[Peak]:
    if freq.size < 5:
        return []
    body = psd[2:]
    floor = np.median(body) if body.size else 0.0
    idx = find_peaks(psd, max(floor, 1e-300))
    idx = idx[idx >= 2]
    best = idx[np.argsort(psd[idx])[::-1][:count]]
    return [Peak(axis, float(freq[i]), float(psd[i])) for i in sorted(best)]


def _nyquist_note(log: FlightLog, seg: Segments) -> str:
    nyq = seg.sample_rate_hz / 2.0
    notch = log.params.get("INS_HNTCH_FREQ") if log.params.get("INS_HNTCH_ENABLE") else None
    band = float(notch) if notch else MOTOR_NOISE_FLOOR_HZ
    if nyq >= band:
        return ""
    what = f"the notch is set to {band:g} Hz" if notch else f"motor noise usually lies above {band:g} Hz"
    return (f"{seg.source} logged at {seg.sample_rate_hz:.0f} Hz: spectrum only to {nyq:.1f} Hz, too slow to see "
            f"motor noise ({what}; noise above {nyq:.1f} Hz folds into this spectrum). The batch sampler "
            f"(INS_LOG_BAT_MASK) logs the raw sensor rate")


def spectrum(log: FlightLog, start_s: float, end_s: float, *, sensor: str = "gyro", instance: int = 0,
             source: str = "auto", stage: str | None = None,
             params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS, blocks: list | None = None) -> Spectrum:
    """Welch PSD of one sensor instance over ``[start_s, end_s]`` (s since boot).

    Parameters
    ----------
    log : FlightLog
    start_s, end_s : float
    sensor : {"gyro", "accel"}
    instance : int
        IMU instance (0 = first).
    source : {"auto", "batch", "imu"}
    stage : str, optional
        Batch-sampler stage ("pre-filter" / "post-filter"); the raw one by default.
    params : SpectrumParameters
    blocks : list, optional
        ``batch_blocks(log)[sensor]`` when already at hand (saves decoding them again).

    Returns
    -------
    Spectrum
        PSD in (deg/s)^2/Hz (gyro) or (m/s/s)^2/Hz (accel); ``available`` False with the
        reason in ``note`` when there is none.
    """
    seg = segments(log, sensor, instance, start_s, end_s, source=source, stage=stage, params=params, blocks=blocks)
    empty = np.array([])
    if isinstance(seg, str):
        return Spectrum(sensor, instance, "", "", UNITS[sensor], start_s, end_s, float("nan"), 0, empty, {}, (), seg)
    if seg.data.shape[0] < params.min_segments:
        return Spectrum(sensor, instance, seg.source, seg.stage, UNITS[sensor], start_s, end_s, seg.sample_rate_hz,
                        int(seg.data.shape[0]), empty, {}, (),
                        f"only {seg.data.shape[0]} segment(s) of {seg.source} data in the window "
                        f"(at least {params.min_segments} needed)")
    f, p = _periodograms(seg)
    mean = p.mean(axis=0)
    psd = {a: mean[k] for k, a in enumerate(AXES)}
    peaks = tuple(pk for a in AXES for pk in _peaks(f, psd[a], a, params.peaks))
    return Spectrum(sensor, instance, seg.source, seg.stage, UNITS[sensor], start_s, end_s, seg.sample_rate_hz,
                    int(seg.data.shape[0]), f, psd, peaks, _nyquist_note(log, seg))


def spectrogram(log: FlightLog, start_s: float, end_s: float, *, sensor: str = "gyro", instance: int = 0,
                source: str = "auto", stage: str | None = None,
                params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS, blocks: list | None = None) -> Spectrogram:
    """One PSD per segment over ``[start_s, end_s]`` with each segment's time and mean motor
    throttle (``MOTB.ThrOut`` / ``CTUN.ThO``); see :meth:`Spectrogram.by_throttle`."""
    seg = segments(log, sensor, instance, start_s, end_s, source=source, stage=stage, params=params, blocks=blocks)
    empty = np.array([])
    if isinstance(seg, str):
        return Spectrogram(sensor, instance, "", "", UNITS[sensor], empty, empty, "", empty, {}, seg)
    f, p = _periodograms(seg)
    length_s = seg.data.shape[-1] / seg.sample_rate_hz
    centres = seg.time_s + length_s / 2
    thr = motor_throttle(log, start_s - length_s, end_s + length_s)
    throttle = np.full(centres.size, np.nan)
    source_name = ""
    if thr is not None:
        tt, tv, source_name = thr
        for k, t0 in enumerate(seg.time_s):
            inside = (tt >= t0) & (tt <= t0 + length_s)
            if inside.any():
                throttle[k] = float(np.nanmean(tv[inside]))
            elif tt.size:
                throttle[k] = float(np.interp(t0 + length_s / 2, tt, tv))
    return Spectrogram(sensor, instance, seg.source, seg.stage, UNITS[sensor], centres, throttle, source_name, f,
                       {a: p[:, k, :] for k, a in enumerate(AXES)}, _nyquist_note(log, seg))


def spectra(log: FlightLog, start_s: float, end_s: float,
            params: SpectrumParameters = DEFAULT_SPECTRUM_PARAMETERS, blocks: dict | None = None) -> tuple[Spectrum, ...]:
    """Gyro and accel spectra of every IMU instance over the window: from the batch sampler
    (each stage it logged) where it has blocks in the window, else from IMU records.
    ``blocks``: :func:`batch_blocks` of the log when already at hand."""
    out = []
    instances = imu_instances(log)
    batch = blocks if blocks is not None else batch_blocks(log)
    for sensor in SENSORS:
        for inst in sorted(set(instances) | {b[0] for b in batch[sensor]}):
            stages = sorted({b[1] for b in batch[sensor] if b[0] == inst})
            done = False
            for stage in stages:
                s = spectrum(log, start_s, end_s, sensor=sensor, instance=inst, source="batch", stage=stage,
                             params=params, blocks=batch[sensor])
                if s.available:
                    out.append(s)
                    done = True
            if not done and inst in instances:
                out.append(spectrum(log, start_s, end_s, sensor=sensor, instance=inst, source="imu", params=params))
    return tuple(out)
