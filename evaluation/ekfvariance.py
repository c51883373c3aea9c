"""EKF innovation test ratios ("variances") over a window, judged as ArduCopter's EKF check does.

The EKF logs normalised innovation test ratios — 1.0 is the innovation gate; ArduCopter's EKF
failsafe compares them with ``FS_EKF_THRESH`` (0.8 by default): when two of compass, velocity and
position are at or above it for about 1 s (10 checks at 10 Hz), it logs ERR EKFCHECK and runs the
EKF failsafe (ArduCopter/ekf_check.cpp, ``ekf_over_threshold``).

Sources: ``XKF4`` (EKF3) or ``NKF4`` (EKF2) — ``SV`` velocity, ``SP`` horizontal position, ``SH``
height, ``SM`` magnetometer — and ``EKF4`` (3.2-3.3 EKF1: ``SMX/SMY/SMZ``, whose vector length
is the compass ratio). With several cores (``XKF4.C``) the primary core (``PI``) is used, as
the failsafe does; else core 0.

ArduCopter 3.2-3.3 ran the EKF beside DCM and steered by it only with ``AHRS_EKF_USE`` = 1: with
``AHRS_EKF_USE`` = 0 the ratios describe an estimate the vehicle did not fly on (``in_use``
False), and nothing is judged from them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.evaluation.logseries import clean_dict, frame_of, rows_between, values
from flightlog.log import FlightLog

#: ArduCopter's FS_EKF_THRESH default
DEFAULT_EKF_THRESHOLD = 0.8
NAMES = {"velocity": "SV", "position": "SP", "height": "SH", "compass": "SM"}


@dataclass(frozen=True)
class EkfVariance:
    """Test ratios of the primary core over ``[start_s, end_s]``.

    ``max_ratio``: largest value per quantity; ``above_s``: time each spent at or above
    ``threshold``; ``failsafe_condition_s``: time two of compass, velocity and position were at
    or above it together (the firmware's failsafe condition). ``available`` False with ``note``
    where the log has no such message in the window.
    """

    start_s: float
    end_s: float
    source: str
    threshold: float
    threshold_source: str
    max_ratio: dict
    above_s: dict
    failsafe_condition_s: float
    longest_above_s: dict
    note: str = ""
    in_use: bool = True

    @property
    def available(self) -> bool:
        return bool(self.max_ratio)

    def to_dict(self) -> dict:
        return clean_dict({"start_s": self.start_s, "end_s": self.end_s, "source": self.source,
                           "threshold": self.threshold, "threshold_source": self.threshold_source,
                           "available": self.available, "note": self.note, "max_ratio": dict(self.max_ratio),
                           "above_s": dict(self.above_s), "longest_above_s": dict(self.longest_above_s),
                           "failsafe_condition_s": self.failsafe_condition_s, "in_use": self.in_use})


def _durations(t: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    """(total, longest run) seconds of ``mask`` over samples at times ``t``."""
    if t.size == 0:
        return 0.0, 0.0
    nominal = float(np.median(np.diff(t))) if t.size > 1 else 0.1
    dt = np.clip(np.diff(t, append=t[-1] + nominal), 0.0, 3.0 * nominal)
    total = float(dt[mask].sum())
    longest, run = 0.0, 0.0
    for on, d in zip(mask, dt):
        run = run + d if on else 0.0
        longest = max(longest, run)
    return total, float(longest)


def ekf_threshold(log: FlightLog, override: float | None = None) -> tuple[float, str]:
    """The variance threshold: ``override``, else the log's ``FS_EKF_THRESH`` (when > 0), else 0.8."""
    if override is not None:
        return float(override), "given"
    value = log.params.get("FS_EKF_THRESH")
    if value is not None and value > 0:
        return float(value), "FS_EKF_THRESH"
    return DEFAULT_EKF_THRESHOLD, "ArduCopter's FS_EKF_THRESH default 0.8"


def ekf_variance(log: FlightLog, start_s: float, end_s: float, threshold: float | None = None) -> EkfVariance:
    """EKF test ratios of ``log`` over ``[start_s, end_s]`` (see the module docstring)."""
    thr, thr_source = ekf_threshold(log, threshold)
    for name in ("XKF4", "NKF4", "EKF4"):
        rows = rows_between(frame_of(log, name), start_s, end_s)
        if rows is None:
            continue
        if "C" in rows.columns:
            core = rows["C"].to_numpy()
            primary = rows["PI"].to_numpy() if "PI" in rows.columns else np.zeros(core.size)
            rows = rows.loc[core == primary]
            if len(rows) == 0:
                continue
        t = rows["time_s"].to_numpy(dtype=np.float64)
        ratios: dict[str, np.ndarray] = {}
        for quantity, col in NAMES.items():
            if col in rows.columns:
                ratios[quantity] = values(rows, col)
        if "compass" not in ratios and {"SMX", "SMY", "SMZ"} <= set(rows.columns):
            ratios["compass"] = np.sqrt(values(rows, "SMX") ** 2 + values(rows, "SMY") ** 2 + values(rows, "SMZ") ** 2)
        if not ratios:
            continue
        max_ratio, above, longest = {}, {}, {}
        for q, r in ratios.items():
            finite = r[np.isfinite(r)]
            max_ratio[q] = float(finite.max()) if finite.size else float("nan")
            above[q], longest[q] = _durations(t, np.nan_to_num(r, nan=0.0) >= thr)
        count = sum((np.nan_to_num(ratios[q], nan=0.0) >= thr).astype(int) for q in ("compass", "velocity", "position")
                    if q in ratios)
        both, _ = _durations(t, np.asarray(count) >= 2) if np.ndim(count) else (0.0, 0.0)
        use = log.params.get("AHRS_EKF_USE")
        in_use = not (use is not None and int(use) == 0 and "AHRS_EKF_TYPE" not in log.params)
        note = "" if in_use else "the EKF did not steer this vehicle (AHRS_EKF_USE = 0: DCM and inertial navigation)"
        return EkfVariance(start_s, end_s, name, thr, thr_source, max_ratio, above, both, longest, note, in_use)
    return EkfVariance(start_s, end_s, "", thr, thr_source, {}, {}, 0.0, {},
                       note="no EKF test ratios (XKF4 / NKF4 / EKF4) in the window")
