"""Battery over a flight: voltage, current, consumed charge and energy, sag under load and the
pack's internal resistance with its uncertainty.

Sources (first the log has, per battery instance):

* ``BAT`` (3.6+; instance column ``Inst`` from 4.1, ``BAT2`` before): ``Volt`` V, ``VoltR``
  resting voltage estimated by the firmware, ``Curr`` A, ``CurrTot`` mAh, ``EnrgTot`` Wh, ``Res``
  the firmware's resistance estimate (ohm);
* ``CURR`` (up to 3.5): ``Volt``, ``Curr``, ``CurrTot``; stored as integers (format ``h``) up to
  3.3 in centivolts and centiamps, as floats (V, A) from 3.4 — the format character decides;
* MAVLink ``SYS_STATUS`` (tlogs): ``voltage_battery`` mV, ``current_battery`` cA (-1 unknown).

``POWR`` is the flight controller's own supply (``Vcc``), reported as the board rail, not the
battery.

Numbers over a window (the armed interval of a flight):

* consumed charge: the increase of ``CurrTot`` (mAh), else the integral of the current;
  energy: the increase of ``EnrgTot`` (Wh), else the integral of voltage times current;
* resting voltage: the median voltage over the last ``rest_s`` before liftoff while the current
  is below ``rest_current_a`` (none when the vehicle took off at once);
* under load: the median voltage while airborne, and the sustained minimum (the lowest
  ``hold_s`` rolling median, so a single dip does not count); sag = resting - sustained minimum;
* internal resistance: least squares of ``V = V0 - R I - k Q`` over the airborne samples
  (``Q`` the charge drawn so far, so the slow fall of the open-circuit voltage as the pack
  empties is not taken for resistance). Its standard error is inflated for the residuals'
  autocorrelation (effective sample size ``n (1 - rho) / (1 + rho)``, ``rho`` their lag-1
  correlation). Where the current barely varies (standard deviation below ``min_current_std_a``)
  the resistance is not identifiable and none is given.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from flightlog.evaluation.logseries import (clean_dict, frame_of, instance_frames, logged_rate_hz, rows_between,
                                            values)
from flightlog.log import FlightLog


@dataclass(frozen=True)
class PowerParameters:
    """Settings of the battery analysis.

    Attributes
    ----------
    rest_s : float
        Seconds before liftoff over which the resting voltage is taken (10 s).
    rest_current_a : float
        Current below which the pack counts as resting, where current is logged (3 A).
    hold_s : float
        Rolling-median width of the sustained minimum voltage (2 s).
    min_current_std_a : float
        Current standard deviation (A) needed to identify the internal resistance (0.5 A).
    min_samples : int
        Samples needed for the resistance fit (30).
    """

    rest_s: float = 10.0
    rest_current_a: float = 3.0
    hold_s: float = 2.0
    min_current_std_a: float = 0.5
    min_samples: int = 30


DEFAULT_POWER_PARAMETERS = PowerParameters()


@dataclass(frozen=True)
class Resistance:
    """Internal resistance fit ``V = V0 - R I - k Q``: ``ohm`` with its standard error, the
    open-circuit voltage ``v0_v`` and the charge slope ``k_v_per_ah``; ``None`` values with
    ``note`` where the data cannot support it."""

    ohm: float | None
    stderr_ohm: float | None
    v0_v: float | None
    k_v_per_ah: float | None
    n: int
    n_effective: float | None
    current_std_a: float | None
    firmware_ohm: float | None = None
    note: str = ""

    def to_dict(self) -> dict:
        return clean_dict(dict(self.__dict__))


@dataclass(frozen=True, eq=False)
class Battery:
    """One battery instance over ``[start_s, end_s]`` (V, A, mAh, Wh, s)."""

    instance: int
    source: str
    start_s: float
    end_s: float
    rate_hz: float
    n: int
    has_current: bool
    voltage_start_v: float | None
    voltage_end_v: float | None
    voltage_min_v: float | None
    sustained_min_v: float | None
    sustained_min_time_s: float | None
    resting_v: float | None
    loaded_median_v: float | None
    sag_v: float | None
    sag_pct: float | None
    current_mean_a: float | None
    current_max_a: float | None
    consumed_mah: float | None
    consumed_source: str
    energy_wh: float | None
    energy_source: str
    resistance: Resistance | None
    note: str = ""
    time_s: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)
    voltage_v: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)
    current_a: np.ndarray = field(default_factory=lambda: np.array([]), repr=False)

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.__dict__.items() if k not in ("time_s", "voltage_v", "current_a", "resistance")}
        d["resistance"] = None if self.resistance is None else self.resistance.to_dict()
        return clean_dict(d)

    def to_frame(self) -> pd.DataFrame:
        return pd.DataFrame({"time_s": self.time_s, "voltage_v": self.voltage_v, "current_a": self.current_a})


@dataclass(frozen=True, eq=False)
class Power:
    """Every battery of a log over a window, and the board supply (``POWR.Vcc``, V)."""

    start_s: float
    end_s: float
    batteries: tuple[Battery, ...] = ()
    board_vcc_min_v: float | None = None
    board_vcc_max_v: float | None = None
    note: str = ""

    @property
    def available(self) -> bool:
        return bool(self.batteries)

    @property
    def primary(self) -> Battery | None:
        return self.batteries[0] if self.batteries else None

    def to_dict(self) -> dict:
        return clean_dict({"start_s": self.start_s, "end_s": self.end_s, "available": self.available,
                           "note": self.note, "batteries": [b.to_dict() for b in self.batteries],
                           "board_vcc_min_v": self.board_vcc_min_v, "board_vcc_max_v": self.board_vcc_max_v})


# ----------------------------------------------------------------------------- reading


def _scale(log: FlightLog, name: str, column: str, integer_scale: float) -> float:
    """1 for float columns; ``integer_scale`` where the column is stored as an integer."""
    fmt = log.formats.get(name)
    if fmt is None or column not in fmt.columns:
        return 1.0
    char = fmt.format[fmt.columns.index(column)] if fmt.format else ""
    return integer_scale if char in "hHiIbB" else 1.0


def _battery_frames(log: FlightLog) -> list[tuple[int, str, pd.DataFrame, dict]]:
    """(instance, source, frame, {volt, curr, tot, energy, res, voltr: (column, scale)})."""
    out = []
    for inst, frame in instance_frames(log, "BAT", "Inst").items():
        if "Volt" in frame.columns:
            cols = {"volt": ("Volt", 1.0), "curr": ("Curr", 1.0), "tot": ("CurrTot", 1.0), "energy": ("EnrgTot", 1.0),
                    "res": ("Res", 1.0), "voltr": ("VoltR", 1.0)}
            out.append((inst, "BAT" if inst == 0 else f"BAT instance {inst}", frame, cols))
    if out:
        return out
    for inst, frame in instance_frames(log, "CURR", None).items():
        if "Volt" in frame.columns:
            name = "CURR" if inst == 0 else f"CURR{inst + 1}"
            cols = {"volt": ("Volt", _scale(log, name, "Volt", 0.01)), "curr": ("Curr", _scale(log, name, "Curr", 0.01)),
                    "tot": ("CurrTot", 1.0)}
            out.append((inst, name, frame, cols))
    if out:
        return out
    frame = frame_of(log, "SYS_STATUS")
    if frame is not None and "voltage_battery" in frame.columns:
        out.append((0, "SYS_STATUS", frame, {"volt": ("voltage_battery", 1e-3), "curr": ("current_battery", 1e-2)}))
    return out


def _get(rows: pd.DataFrame, cols: dict, key: str) -> np.ndarray | None:
    if key not in cols or cols[key][0] not in rows.columns:
        return None
    return values(rows, cols[key][0]) * cols[key][1]


def _rolling_median(t: np.ndarray, v: np.ndarray, width_s: float) -> np.ndarray:
    n = v.size
    if n == 0:
        return v
    rate = logged_rate_hz(t)
    k = max(1, int(round(width_s * rate))) if np.isfinite(rate) else 1
    return pd.Series(v).rolling(k, min_periods=max(1, k // 2), center=True).median().to_numpy()


def _integral(t: np.ndarray, v: np.ndarray) -> float:
    ok = np.isfinite(v)
    if ok.sum() < 2:
        return float("nan")
    tt, vv = t[ok], v[ok]
    dt = np.diff(tt)
    dt = np.where(dt > 5 * np.median(dt), 0.0, dt)  # nothing is integrated across a logging pause
    return float(np.sum(0.5 * (vv[1:] + vv[:-1]) * dt))


def _total(counter: np.ndarray | None, name: str, t: np.ndarray, rate: np.ndarray | None, scale: float,
           integral_name: str) -> tuple[float | None, str]:
    """The increase of a logged running total over the window, else ``scale`` x the integral of
    ``rate`` (None and "" when neither is there)."""
    if counter is not None and np.isfinite(counter).any() and np.nanmax(counter) > 0:
        finite = counter[np.isfinite(counter)]
        return float(finite[-1] - finite[0]), f"{name} increase"
    if rate is not None:
        return _integral(t, rate) * scale, integral_name
    return None, ""


def fit_resistance(time_s: np.ndarray, voltage_v: np.ndarray, current_a: np.ndarray,
                   params: PowerParameters = DEFAULT_POWER_PARAMETERS) -> Resistance:
    """Least-squares internal resistance of ``V = V0 - R I - k Q`` with ``Q`` the charge drawn
    since the first sample (Ah); see the module docstring for the uncertainty."""
    ok = np.isfinite(voltage_v) & np.isfinite(current_a) & np.isfinite(time_s)
    t, v, i = time_s[ok], voltage_v[ok], current_a[ok]
    n = int(t.size)
    if n < params.min_samples:
        return Resistance(None, None, None, None, n, None, None, note=f"only {n} voltage/current samples "
                                                                       f"(at least {params.min_samples} needed)")
    std = float(np.std(i))
    if std < params.min_current_std_a:
        return Resistance(None, None, None, None, n, None, std,
                          note=f"the current barely varied (standard deviation {std:.2f} A < "
                               f"{params.min_current_std_a:g} A): the internal resistance cannot be identified")
    dt = np.diff(t, prepend=t[0])
    dt[dt > 5 * np.median(dt[1:])] = 0.0  # no charge is counted across a logging pause
    q = np.cumsum(i * dt) / 3600.0
    a = np.column_stack([np.ones(n), -i, -q])
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)
    resid = v - a @ coef
    dof = max(n - 3, 1)
    sigma2 = float(resid @ resid) / dof
    try:
        cov = sigma2 * np.linalg.inv(a.T @ a)
    except np.linalg.LinAlgError:
        return Resistance(None, None, None, None, n, None, std, note="the voltage/current data are degenerate")
    rho = float(np.corrcoef(resid[:-1], resid[1:])[0, 1]) if n > 3 and np.std(resid) > 0 else 0.0
    rho = min(max(rho, 0.0), 0.99)
    n_eff = n * (1.0 - rho) / (1.0 + rho)
    stderr = float(np.sqrt(cov[1, 1] * n / max(n_eff, 1.0)))
    r = float(coef[1])
    note = ""
    if r <= 0:
        note = f"the fit gives a non-physical resistance ({r * 1000:.1f} mOhm): voltage and current do not follow a pack's V-I line"
    return Resistance(r if r > 0 else None, stderr if r > 0 else None, float(coef[0]), float(coef[2]), n, float(n_eff),
                      std, note=note)


def battery(log: FlightLog, start_s: float, end_s: float, *, liftoff_s: float | None = None,
            touchdown_s: float | None = None, params: PowerParameters = DEFAULT_POWER_PARAMETERS) -> list[Battery]:
    """Every battery of ``log`` over ``[start_s, end_s]`` (usually the armed interval);
    ``liftoff_s`` / ``touchdown_s`` bound the loaded part (the whole window when None)."""
    out = []
    lo = start_s if liftoff_s is None else liftoff_s
    hi = end_s if touchdown_s is None else touchdown_s
    for inst, source, frame, cols in _battery_frames(log):
        rate = logged_rate_hz(frame["time_s"].to_numpy(dtype=np.float64))
        rest_rows = rows_between(frame, lo - params.rest_s, lo)
        rows = rows_between(frame, start_s, end_s)
        if rows is None:
            continue
        t = rows["time_s"].to_numpy(dtype=np.float64)
        v = _get(rows, cols, "volt")
        i = _get(rows, cols, "curr")
        if i is not None:
            i = np.where(i < 0, np.nan, i)  # -1: unknown (SYS_STATUS)
        if v is None or not np.isfinite(v).any() or np.nanmax(v) <= 0.5:
            out.append(_empty(inst, source, start_s, end_s, rate, t.size, "battery voltage reads 0 throughout: no "
                                                                          "battery monitor (BATT_MONITOR)"))
            continue
        has_current = i is not None and np.isfinite(i).any() and np.nanmax(i) > 0.05
        if not has_current:
            i = np.full(t.size, np.nan)
        loaded = (t >= lo) & (t <= hi)
        resting = None
        if rest_rows is not None:
            rv = _get(rest_rows, cols, "volt")
            ri = _get(rest_rows, cols, "curr")
            quiet = np.isfinite(rv)
            if has_current and ri is not None:
                quiet &= np.nan_to_num(ri, nan=np.inf) < params.rest_current_a
            resting = float(np.median(rv[quiet])) if quiet.sum() >= 3 else None
        vl = v[loaded]
        sustained = sustained_t = None
        smooth = _rolling_median(t[loaded], vl, params.hold_s) if np.isfinite(vl).any() else None
        if smooth is not None and np.isfinite(smooth).any():  # (a rolling median over NaN-only stretches is NaN)
            k = int(np.nanargmin(smooth))
            sustained, sustained_t = float(smooth[k]), float(t[loaded][k])
        loaded_median = float(np.nanmedian(vl)) if np.isfinite(vl).any() else None
        sag = resting - sustained if resting is not None and sustained is not None else None
        consumed, consumed_src = _total(_get(rows, cols, "tot"), f"{source}.CurrTot", t, i if has_current else None,
                                        1 / 3.6, "integral of the current")
        energy_wh, energy_src = _total(_get(rows, cols, "energy"), f"{source}.EnrgTot", t,
                                       v * i if has_current else None, 1 / 3600.0, "integral of voltage x current")
        res = None
        if has_current:
            res = fit_resistance(t[loaded], v[loaded], i[loaded], params)
            fw = _get(rows.loc[loaded], cols, "res")
            if fw is not None and np.isfinite(fw).any() and np.nanmax(fw) > 0:
                res = Resistance(**{**res.__dict__, "firmware_ohm": float(np.nanmedian(fw[fw > 0]))})
        fv = v[np.isfinite(v)]
        out.append(Battery(
            inst, source, start_s, end_s, rate, int(t.size), bool(has_current), float(fv[0]), float(fv[-1]),
            float(fv.min()), sustained, sustained_t, resting, loaded_median, sag,
            sag / resting * 100.0 if sag is not None and resting else None,
            float(np.nanmean(i[loaded])) if has_current and np.isfinite(i[loaded]).any() else None,
            float(np.nanmax(i[loaded])) if has_current and np.isfinite(i[loaded]).any() else None,
            consumed, consumed_src, energy_wh, energy_src, res,
            "" if has_current else "no current measurement (current reads 0 or is not logged)",
            t, v, i))
    return out


def _empty(inst: int, source: str, start_s: float, end_s: float, rate: float, n: int, note: str) -> Battery:
    return Battery(inst, source, start_s, end_s, rate, n, False, None, None, None, None, None, None, None, None, None,
                   None, None, None, "", None, "", None, note)


def power(log: FlightLog, start_s: float, end_s: float, *, liftoff_s: float | None = None,
          touchdown_s: float | None = None, params: PowerParameters = DEFAULT_POWER_PARAMETERS) -> Power:
    """Batteries and board supply of ``log`` over ``[start_s, end_s]``; see :func:`battery`."""
    bats = battery(log, start_s, end_s, liftoff_s=liftoff_s, touchdown_s=touchdown_s, params=params)
    vmin = vmax = None
    powr = rows_between(frame_of(log, "POWR"), start_s, end_s)
    if powr is not None and "Vcc" in powr.columns:
        vcc = values(powr, "Vcc")
        vcc = vcc[np.isfinite(vcc) & (vcc > 0)]
        if vcc.size:
            vmin, vmax = float(vcc.min()), float(vcc.max())
    note = "" if bats else "no battery data (BAT / CURR / SYS_STATUS) in the window"
    return Power(start_s, end_s, tuple(bats), vmin, vmax, note)
