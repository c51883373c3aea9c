"""The gyro filter settings of a log as frequencies to draw on a spectrum, and the harmonic notch
centre the firmware used over time.

Settings (:func:`filter_settings`, from the log's parameters):

* low-pass filters: ``INS_GYRO_FILTER`` and ``INS_ACCEL_FILTER`` (Hz);
* harmonic notches ``INS_HNTCH_*`` and ``INS_HNTC2_*`` (4.0+): ``ENABLE``, ``FREQ`` (base centre,
  Hz), ``BW`` (Hz), ``ATT`` (dB), ``HMNCS`` (bitmask: bit k = harmonic k+1), ``REF``, ``MODE``
  (0 fixed, 1 throttle, 2 RPM sensor, 3 ESC telemetry, 4 in-flight FFT, 5 second RPM sensor),
  ``OPTS`` (bit 0 double, bit 4 triple, bit 6 quintuple notch; bit 1 one notch per source),
  ``FM_RAT`` (lowest centre as a fraction of ``FREQ``, throttle mode; 1.0 when not logged);
* the static notch ``INS_NOTCH_*`` of 3.6-4.0 (``ENABLE``, ``FREQ``, ``BW``, ``ATT``).

Centre frequency over time (:func:`notch_tracks`), as ArduPilot's ``AP_Vehicle::update_dynamic_notch``
and ``update_throttle_notch`` compute it (libraries/AP_Vehicle/AP_Vehicle.cpp):

* ``REF`` = 0 or mode 0: the centre stays at ``FREQ``;
* mode 1 (throttle): ``centre = FREQ * max(FM_RAT, sqrt(throttle / REF))`` with ``throttle`` the
  motors' throttle output (``MOTB.ThrOut`` where logged, 4.4+; else ``CTUN.ThO``, the throttle
  demand, which differs from it only while the mixer limits); the notch is inactive while the
  motors are shut down (disarmed);
* modes 2-5 follow a sensor this analysis cannot recompute: the track is the one the firmware
  logged (``FTN``: ``NF1..NF12``; ``FTNS``: ``NF``, 4.5+) where the log has it, else none.

Harmonic ``k`` sits at ``k * centre``; the firmware drops a harmonic at or above 0.48 of the gyro
sample rate (``HARMONIC_NYQUIST_CUTOFF`` in libraries/Filter/HarmonicNotchFilter.cpp). Where the
log has both a computed and a logged track, both are returned, so they can be compared.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flightlog.evaluation.logseries import clean_dict, frame_of, rows_between, values
from flightlog.log import FlightLog

NOTCH_MODES = {0: "fixed", 1: "throttle", 2: "RPM sensor", 3: "ESC telemetry", 4: "in-flight FFT",
               5: "second RPM sensor"}
#: fraction of the gyro sample rate at and above which the firmware disables a notch harmonic
HARMONIC_NYQUIST_CUTOFF = 0.48
#: ArduPilot's parameter defaults where a log does not carry the parameter (HarmonicNotchFilter.cpp)
NOTCH_DEFAULTS = {"FREQ": 80.0, "BW": 40.0, "ATT": 40.0, "HMNCS": 3.0, "REF": 0.0, "MODE": 1.0, "OPTS": 0.0,
                  "FM_RAT": 1.0}


@dataclass(frozen=True)
class NotchSettings:
    """One notch filter's settings.

    Attributes
    ----------
    prefix : str
        Parameter prefix (``INS_HNTCH_``, ``INS_HNTC2_``, ``INS_NOTCH_``).
    enabled : bool
    freq_hz, bandwidth_hz, attenuation_db : float
    harmonics : tuple of int
        Harmonic numbers in use (1 = the base frequency).
    mode : int or None
        Tracking mode (None for the static notch).
    reference : float or None
        ``REF`` (throttle at which the centre is ``FREQ`` in throttle mode).
    min_ratio : float
        ``FM_RAT``.
    options : int
    """

    prefix: str
    enabled: bool
    freq_hz: float
    bandwidth_hz: float
    attenuation_db: float
    harmonics: tuple[int, ...] = (1,)
    mode: int | None = None
    reference: float | None = None
    min_ratio: float = 1.0
    options: int = 0

    @property
    def mode_name(self) -> str:
        if self.mode is None:
            return "static"
        return NOTCH_MODES.get(self.mode, f"mode {self.mode}")

    @property
    def composite(self) -> int:
        """Notches per harmonic: 1 single, 2 double (OPTS bit 0), 3 triple (bit 4), 5 quintuple
        (bit 6); the double takes precedence over the triple, as in the firmware."""
        if self.options & 1:
            return 2
        if self.options & 16:
            return 3
        if self.options & 64:
            return 5
        return 1

    @property
    def fixed(self) -> bool:
        """True when the centre never moves (mode 0, static notch, or REF = 0)."""
        return self.mode in (None, 0) or not self.reference

    def throttle_centre_hz(self, throttle: np.ndarray) -> np.ndarray:
        """Centre (Hz) in throttle mode for motor throttle values (0..1)."""
        thr = np.clip(np.asarray(throttle, dtype=np.float64), 0.0, None)
        if self.fixed:
            return np.full(thr.shape, self.freq_hz)
        return self.freq_hz * np.maximum(self.min_ratio, np.sqrt(thr / self.reference))

    def to_dict(self) -> dict:
        return clean_dict({"prefix": self.prefix, "enabled": self.enabled, "freq_hz": self.freq_hz,
                           "bandwidth_hz": self.bandwidth_hz, "attenuation_db": self.attenuation_db,
                           "harmonics": list(self.harmonics), "mode": self.mode, "mode_name": self.mode_name,
                           "reference": self.reference, "min_ratio": self.min_ratio, "options": self.options,
                           "composite": self.composite})


@dataclass(frozen=True)
class FilterSettings:
    """Gyro/accel filters of a log (Hz). ``gyro_rate_hz`` is the gyro backend sample rate
    (IMU.GHz, 4.x) where logged: notch harmonics at or above 0.48 of it are disabled."""

    gyro_lowpass_hz: float | None
    accel_lowpass_hz: float | None
    notches: tuple[NotchSettings, ...]
    gyro_rate_hz: float | None = None
    loop_rate_hz: float | None = None
    notes: tuple[str, ...] = ()

    @property
    def enabled_notches(self) -> tuple[NotchSettings, ...]:
        return tuple(n for n in self.notches if n.enabled)

    def to_dict(self) -> dict:
        return clean_dict({"gyro_lowpass_hz": self.gyro_lowpass_hz, "accel_lowpass_hz": self.accel_lowpass_hz,
                           "gyro_rate_hz": self.gyro_rate_hz, "loop_rate_hz": self.loop_rate_hz,
                           "notches": [n.to_dict() for n in self.notches], "notes": list(self.notes)})


def harmonic_numbers(mask: int) -> tuple[int, ...]:
    """Harmonic numbers of an ``HMNCS`` bitmask (bit k set -> harmonic k+1)."""
    return tuple(k + 1 for k in range(16) if int(mask) >> k & 1)


def _param(params, name: str) -> float | None:
    v = params.get(name)
    return None if v is None or not np.isfinite(v) else float(v)


def _notch(params, prefix: str, harmonic: bool) -> NotchSettings | None:
    enable = _param(params, prefix + "ENABLE")
    if enable is None:
        return None

    def get(key: str) -> float:
        v = _param(params, prefix + key)
        return NOTCH_DEFAULTS[key] if v is None else v

    if not harmonic:
        return NotchSettings(prefix, enable > 0, get("FREQ"), get("BW"), get("ATT"))
    return NotchSettings(prefix, enable > 0, get("FREQ"), get("BW"), get("ATT"), harmonic_numbers(int(get("HMNCS"))),
                         int(get("MODE")), get("REF"), get("FM_RAT"), int(get("OPTS")))


def filter_settings(log: FlightLog) -> FilterSettings:
    """The filter settings of ``log`` (final parameter values)."""
    p = log.params
    notches = [n for n in (_notch(p, "INS_HNTCH_", True), _notch(p, "INS_HNTC2_", True),
                           _notch(p, "INS_NOTCH_", False)) if n is not None]
    notes = []
    gyro_rate = None
    imu = frame_of(log, "IMU")
    if imu is not None and "GHz" in imu.columns:
        if "I" in imu.columns:  # the first IMU's rate (each IMU's notches run at its own rate)
            imu = imu.loc[imu["I"].to_numpy() == imu["I"].min()]
        ghz = values(imu, "GHz")
        ghz = ghz[np.isfinite(ghz) & (ghz > 0)]
        if ghz.size:
            gyro_rate = float(np.median(ghz))
    if gyro_rate is None and any(n.enabled for n in notches):
        notes.append("gyro sample rate not logged (IMU.GHz, 4.x): harmonics are not cut at 0.48 of it")
    if not notches:
        notes.append("no notch filter parameters in the log (INS_HNTCH_*: 4.0+; INS_NOTCH_*: 3.6-4.0)")
    return FilterSettings(_param(p, "INS_GYRO_FILTER"), _param(p, "INS_ACCEL_FILTER"), tuple(notches), gyro_rate,
                          _param(p, "SCHED_LOOP_RATE"), tuple(notes))


@dataclass(frozen=True, eq=False)
class NotchTrack:
    """The base centre frequency of one notch over time.

    Attributes
    ----------
    notch : NotchSettings
    source : str
        ``"computed"`` (from the settings and the throttle) or ``"logged"`` (the firmware's own
        FTN / FTNS record).
    how : str
        The formula or the logged columns.
    time_s : numpy.ndarray
    base_hz : numpy.ndarray
        Base (first-harmonic) centre; NaN where the notch is inactive.
    extra_hz : numpy.ndarray or None
        Further logged centres (one notch per source: ESC / FFT peaks), shape (n, k).
    note : str
    """

    notch: NotchSettings
    source: str
    how: str
    time_s: np.ndarray
    base_hz: np.ndarray
    extra_hz: np.ndarray | None = field(default=None, repr=False)
    note: str = ""

    def harmonic_hz(self, harmonic: int, gyro_rate_hz: float | None = None) -> np.ndarray:
        """Centre of ``harmonic`` over time; NaN where the firmware disables it (at or above 0.48
        of the gyro rate, when that is known)."""
        f = self.base_hz * harmonic
        if gyro_rate_hz:
            f = np.where(f >= HARMONIC_NYQUIST_CUTOFF * gyro_rate_hz, np.nan, f)
        return f

    def summary(self) -> dict:
        f = self.base_hz[np.isfinite(self.base_hz)]
        return clean_dict({"notch": self.notch.prefix, "source": self.source, "how": self.how, "note": self.note,
                           "n": int(f.size), "min_hz": float(f.min()) if f.size else None,
                           "median_hz": float(np.median(f)) if f.size else None,
                           "max_hz": float(f.max()) if f.size else None})

    def to_dict(self) -> dict:
        return self.summary()


def motor_throttle(log: FlightLog, start_s: float, end_s: float) -> tuple[np.ndarray, np.ndarray, str] | None:
    """(time_s, throttle 0..1, source) of the motors' throttle output in the window:
    ``MOTB.ThrOut`` (4.4+) or ``CTUN.ThO``."""
    for name, col in (("MOTB", "ThrOut"), ("CTUN", "ThO")):
        rows = rows_between(frame_of(log, name), start_s, end_s)
        if rows is not None and col in rows.columns:
            v = values(rows, col)
            if np.isfinite(v).any():
                return rows["time_s"].to_numpy(dtype=np.float64), v, f"{name}.{col}"
    return None


def _logged_tracks(log: FlightLog, notch: NotchSettings, index: int, start_s: float, end_s: float) -> list[NotchTrack]:
    out = []
    for name in ("FTN", "FTNS"):
        rows = rows_between(frame_of(log, name), start_s, end_s)
        if rows is None:
            continue
        if "I" in rows.columns:
            rows = rows.loc[rows["I"].to_numpy() == index]
            if len(rows) == 0:
                continue
        cols = [c for c in rows.columns if c == "NF" or (c.startswith("NF") and c[2:].isdigit())]
        if not cols:
            continue
        cols.sort(key=lambda c: int(c[2:]) if c[2:].isdigit() else 0)
        f = np.vstack([values(rows, c) for c in cols]).T
        f = np.where(f > 0, f, np.nan)  # 0 = notch inactive (motors shut down)
        n_dyn = rows["NDn"].to_numpy(dtype=np.float64) if "NDn" in rows.columns else None
        extra = f[:, 1:] if f.shape[1] > 1 else None
        if extra is not None and n_dyn is not None:
            k = np.arange(2, f.shape[1] + 1)
            extra = np.where(k[None, :] <= n_dyn[:, None], extra, np.nan)
            if not np.isfinite(extra).any():
                extra = None
        out.append(NotchTrack(notch, "logged", f"{name}.{cols[0]}", rows["time_s"].to_numpy(dtype=np.float64),
                              f[:, 0], extra))
    return out


def notch_tracks(log: FlightLog, settings: FilterSettings, start_s: float, end_s: float) -> tuple[NotchTrack, ...]:
    """The centre track of every enabled notch over ``[start_s, end_s]`` (see the module docstring)."""
    tracks: list[NotchTrack] = []
    harmonic = [n for n in settings.notches if n.prefix != "INS_NOTCH_"]
    for notch in settings.enabled_notches:
        index = harmonic.index(notch) if notch in harmonic else 0
        logged = _logged_tracks(log, notch, index, start_s, end_s) if notch.prefix != "INS_NOTCH_" else []
        if notch.fixed:
            why = "static notch" if notch.mode is None else (
                "mode 0 (fixed)" if notch.mode == 0 else f"REF = 0: mode {notch.mode} ({notch.mode_name}) stays at FREQ")
            t = np.array([start_s, end_s])
            tracks.append(NotchTrack(notch, "computed", f"{notch.prefix}FREQ ({why})", t, np.full(2, notch.freq_hz)))
        elif notch.mode == 1:
            thr = motor_throttle(log, start_s, end_s)
            if thr is None:
                tracks.append(NotchTrack(notch, "computed", "", np.array([]), np.array([]),
                                         note="throttle mode, but no motor throttle (MOTB.ThrOut / CTUN.ThO) logged"))
            else:
                t, v, src = thr
                tracks.append(NotchTrack(notch, "computed", f"{notch.prefix}FREQ * max(FM_RAT, sqrt({src} / REF)) = "
                                                           f"{notch.freq_hz:g} * max({notch.min_ratio:g}, "
                                                           f"sqrt({src} / {notch.reference:g}))",
                                         t, notch.throttle_centre_hz(v)))
        elif not logged:
            tracks.append(NotchTrack(notch, "computed", "", np.array([]), np.array([]),
                                     note=f"mode {notch.mode} ({notch.mode_name}) follows a sensor: its centre can only "
                                          f"be shown where the firmware logged it (FTN, 4.5+), and this log has none"))
        tracks.extend(logged)
    return tuple(tracks)
