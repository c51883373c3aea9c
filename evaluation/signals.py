"""Desired/actual signal pairs: which setpoint and state a log holds for each axis, in SI units.

A pair is found by looking up a table of candidates per axis (:data:`CANDIDATES`), newest
message generation first, and taking the first one the log has. Same-message pairs
(ATT, RATE, PSCN/E/D, CTUN, NTUN, PSC) are used sample by sample; cross-message pairs (tlog)
interpolate the actual onto the desired time stamps, never across a gap longer than
``max(max_gap_s, gap_intervals * median actual interval)`` (:class:`SignalParameters`).

Samples where the loop was not in control are excluded and reported as intervals:

* ``mode``: a flight mode without that loop (Copter only; see :data:`LOOP_MODES`),
* ``mode_settle``: the first :attr:`SignalParameters.mode_settle_s` seconds after a mode change,
* ``ekf_reset``: the first :attr:`SignalParameters.ekf_reset_settle_s` seconds after an EKF
  reset event that moves this loop's state (EV 60 altitude reset, EV 62 yaw reset),
* ``gap``: (cross-message pairs) desired samples with no actual sample close enough,
* ``invalid``: non-finite values or a target flagged as ignored (tlog ``type_mask``),
* ``placeholder``: a position / altitude / velocity target logged as exactly 0 throughout while
  the actual varies (for a position: unless the vehicle stays within ``placeholder_far`` of 0 on
  median, which is a target of 0 it holds), or for at least :attr:`SignalParameters.placeholder_s` while the actual is
  far from 0 (ArduCopter 3.1's RTL
  final descent logs CTUN.DAlt = 0 at 15 m: the land controller tracks a climb rate, not that
  altitude), and attitude targets the loop does not follow (3.0/3.1 ATT.RollIn/PitchIn is the
  pilot's stick; in navigation modes the attitude loop follows NTUN.DRol/DPit, used where logged),
* ``kinematic``: (climb / vz pairs) a logged climb rate that contradicts the altitude estimate it
  belongs with (:data:`KINEMATIC_PARTNERS`): over every window of
  :attr:`SignalParameters.kinematic_window_s` the mean logged rate and the altitude's change
  divided by the window differ by more than :attr:`SignalParameters.kinematic_tolerance_mps` for
  at least :attr:`SignalParameters.kinematic_min_s` (:func:`kinematic_exclusions`). The actual
  is then not the vehicle's climb rate, so the pair is not scored there (and an ``ekf`` flag
  says so, :func:`pair_flags`).

Units come from the log's FMTU/MULT where it has them, else from ArduPilot's per-generation
table (:data:`flightlog.ardupilot.GENERATION_UNITS`: e.g. 3.3 RATE is centidegrees/s).

Units: ``deg`` (angles; errors wrapped to (-180, 180]), ``deg/s``, ``m``, ``m/s``. Heights are
up-positive: PSCD / LOCAL_POSITION_NED ``z`` (down) are reported with ``scale = -1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Iterable, Sequence

from typing import TYPE_CHECKING

import numpy as np

from flightlog import ardupilot
from flightlog.evaluation.flags import Flag, true_runs
from flightlog.formats import is_mavlink  # noqa: F401  (the one MAVLink-name test; evaluation.document uses it)
from flightlog.log import FlightLog
from flightlog.timegaps import isolated_stamps
from flightlog.table import Table, coerce_float
from flightlog.vehicle_rows import vehicle_table

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

# ----------------------------------------------------------------------------- parameters


@dataclass(frozen=True)
class SignalParameters:
    """Thresholds of pair alignment and loop-activity exclusion.

    Attributes
    ----------
    mode_settle_s : float
        Seconds excluded after every real flight-mode change (controllers re-initialise their
        targets to the current state). Default 1.0 s.
    ekf_reset_settle_s : float
        Seconds excluded after an EKF reset event (EV 60 altitude, EV 62 yaw). Default 1.0 s.
    max_gap_s, gap_intervals : float
        Longest gap between two actual samples across which a cross-message pair interpolates:
        ``max(max_gap_s, gap_intervals * median actual sample interval)``. Defaults 0.5 s and
        2.5 (a 2 Hz telemetry stream may skip one packet).
    gate_modes : bool
        Exclude modes without the loop (Copter mode numbers). Default True.
    placeholders : bool
        Exclude placeholder targets (see the module docstring). Default True.
    placeholder_s : float
        Shortest run of exact zeros that is a placeholder (1.0 s).
    placeholder_far : dict
        Per unit, how far from 0 the actual must be for a zero target to be a placeholder
        (0.5 m, 0.3 m/s).
    min_rate_hz : dict
        Per quantity, the lowest pair rate that resolves its loop; slower pairs are flagged
        ``low_rate`` and get no tracking metric (angle and rate 4 Hz, position / altitude /
        velocity 2 Hz).
    kinematic_window_s : float
        Window over which a climb rate is compared with its altitude estimate (2.0 s): the
        altitude's change over the window divided by its length against the mean logged rate
        over the same window (trapezoid), which are equal for a consistent estimate whatever the
        manoeuvre, and which average the 10 Hz altitude's centimetre steps and the filter's
        small position corrections away (a 0.2 m correction is 0.1 m/s over 2 s).
    kinematic_tolerance_mps : float
        Largest difference (m/s) of the two that is not a contradiction (0.75 m/s: 1.5 m of
        altitude per window). Over the flights of the shared real logs whose estimate is
        healthy its 99th percentile is 0.17-0.71 m/s (beastayyg, suweipeng, erlerobot 218,
        peterbarker 3, joeydouglas, Erle-Brain3); the contradictions reach 1-2 m/s (erlerobot
        2014-10-09: CTUN.CRt at -1 to -2 m/s under a flat CTUN.Alt; 2014-09-07), 2-6 m/s
        (peterbarker 1, whose CTUN.Alt also departs from the barometer) and 10-22 m/s
        (erlerobot 83).
    kinematic_min_s : float
        Shortest contradiction that is excluded and flagged (3.0 s). Longer than the window, so
        a single legitimate jump of the altitude (an EKF altitude reset, a baro step), which
        disagrees only in the windows spanning it, for at most the window's length, never
        suffices alone; windows containing an EV 60 altitude reset are not judged at all.
    """

    mode_settle_s: float = 1.0
    ekf_reset_settle_s: float = 1.0
    max_gap_s: float = 0.5
    gap_intervals: float = 2.5
    gate_modes: bool = True
    placeholders: bool = True
    placeholder_s: float = 1.0
    placeholder_far: dict = field(default_factory=lambda: {"m": 0.5, "m/s": 0.3})
    min_rate_hz: dict = field(default_factory=lambda: {"angle": 4.0, "rate": 4.0, "position": 2.0,
                                                       "altitude": 2.0, "velocity": 2.0})
    kinematic_window_s: float = 2.0
    kinematic_tolerance_mps: float = 0.75
    kinematic_min_s: float = 3.0


DEFAULT_SIGNAL_PARAMETERS = SignalParameters()

#: Copter modes in which each loop is in control (ArduPilot meaning: :mod:`flightlog.ardupilot`).
LOOP_MODES = ardupilot.LOOP_MODES
#: Copter mode names to numbers, for mode gating of logs that log the name.
COPTER_MODE_NUMBERS = ardupilot.COPTER_MODE_NUMBERS
#: EV ids of EKF resets and the loops whose state they step.
EKF_RESET_EVENTS = ardupilot.EKF_RESET_EVENTS

# ----------------------------------------------------------------------------- candidates


@dataclass(frozen=True)
class PairSpec:
    """One way a log can hold a desired/actual pair.

    Attributes
    ----------
    axis : str
        ``x``/``y`` (north/east, m), ``z`` (height up, m), ``alt`` (CTUN altitude, m),
        ``vx``/``vy``/``vz`` (m/s, z up), ``climb`` (CTUN climb rate, m/s), ``roll``/``pitch``/
        ``yaw`` (deg), ``roll_rate``/``pitch_rate``/``yaw_rate`` (deg/s).
    quantity : str
        ``position``, ``altitude``, ``velocity``, ``angle`` or ``rate``.
    unit : str
        Unit after scaling.
    desired_message, desired_field, actual_message, actual_field : str
        Where the values are. A field may name a derived value (``q.roll`` for a quaternion).
    desired_scale, actual_scale : float
        Multiply the logged (pymavlink-style) values into ``unit``.
    loop : str
        Key of :data:`LOOP_MODES`: ``attitude``, ``rate``, ``xy`` or ``z``.
    angle : bool
        Errors are wrapped to (-180, 180].
    heading : bool
        Values are headings, reported in [0, 360).
    note : str
        What the user should know about this source.
    nav_desired : str
        ``MSG.Field`` of the target the loop follows in navigation modes when ``desired`` is then
        only the pilot's input (3.0/3.1 ATT.RollIn: NTUN.DRol); "" when ``desired`` always is.
    frame_dependent : str
        Why the percentage of this pair depends on the reference frame ("" when it does not):
        positions relative to the EKF origin or home, headings.
    """

    axis: str
    quantity: str
    unit: str
    desired_message: str
    desired_field: str
    actual_message: str
    actual_field: str
    desired_scale: float = 1.0
    actual_scale: float = 1.0
    loop: str = "attitude"
    angle: bool = False
    heading: bool = False
    note: str = ""
    nav_desired: str = ""
    frame_dependent: str = ""

    @property
    def desired(self) -> str:
        return f"{self.desired_message}.{self.desired_field}"

    @property
    def actual(self) -> str:
        return f"{self.actual_message}.{self.actual_field}"

    @property
    def same_message(self) -> bool:
        return self.desired_message == self.actual_message

    @property
    def scale(self) -> float:
        """The scale of the actual (equal to the desired's for same-message pairs)."""
        return self.actual_scale


RAD2DEG = 180.0 / math.pi
AXES = ("x", "y", "z", "alt", "vx", "vy", "vz", "climb", "roll", "pitch", "yaw",
        "roll_rate", "pitch_rate", "yaw_rate")
#: what each axis is, in words, for tables and figures
AXIS_LABELS = {
    "x": "x (north)", "y": "y (east)", "z": "z (height)", "alt": "altitude",
    "vx": "vx (north)", "vy": "vy (east)", "vz": "vz (up)", "climb": "climb rate",
    "roll": "roll", "pitch": "pitch", "yaw": "yaw",
    "roll_rate": "roll rate", "pitch_rate": "pitch rate", "yaw_rate": "yaw rate",
}


_ORIGIN = "position relative to the EKF origin"
_HEADING = "heading: depends on where north is"


def _att(axis: str, msg: str, des: str, act: str, note: str = "", nav: str = "") -> PairSpec:
    return PairSpec(axis, "angle", "deg", msg, des, msg, act, loop="attitude", angle=True,
                    heading=axis == "yaw", note=note, nav_desired=nav, frame_dependent=_HEADING if axis == "yaw" else "")


def _pos(axis, msg, des, act, scale=1.0, loop="xy", note="", quantity="position", frame=_ORIGIN) -> PairSpec:
    return PairSpec(axis, quantity, "m", msg, des, msg, act, scale, scale, loop=loop, note=note, frame_dependent=frame)


def _candidates() -> dict[str, tuple[PairSpec, ...]]:
    c: dict[str, list[PairSpec]] = {a: [] for a in AXES}
    for axis, des, act in (("roll", "DesRoll", "Roll"), ("pitch", "DesPitch", "Pitch"), ("yaw", "DesYaw", "Yaw")):
        c[axis].append(_att(axis, "ATT", des, act))
        c[axis].append(_att(axis, "ANG", des, act, "4.6+ fast attitude"))
    for axis, des, act, nav in (("roll", "RollIn", "Roll", "NTUN.DRol"), ("pitch", "PitchIn", "Pitch", "NTUN.DPit"),
                                ("yaw", "NavYaw", "Yaw", "")):
        c[axis].append(_att(axis, "ATT", des, act, "3.0/3.1: the pilot's stick in manual modes; in navigation modes "
                                                   "the navigation target NTUN.DRol/DPit" if nav else
                                                   "3.0/3.1 navigation yaw", nav))
    # Plane: CTUN NavRoll/NavPitch against Roll/Pitch.
    c["roll"].append(_att("roll", "CTUN", "NavRoll", "Roll", "Plane navigation roll"))
    c["pitch"].append(_att("pitch", "CTUN", "NavPitch", "Pitch", "Plane navigation pitch"))
    for axis, names in (("roll_rate", (("RDes", "R"), ("RllDes", "Rll"))), ("pitch_rate", (("PDes", "P"), ("PitDes", "Pit"))),
                        ("yaw_rate", (("YDes", "Y"), ("YawDes", "Yaw")))):
        for des, act in names:
            c[axis].append(PairSpec(axis, "rate", "deg/s", "RATE", des, "RATE", act, loop="rate",
                                    note="" if des[1:] == "Des" else "3.3-dev column names"))
    # Position controller generations.
    for axis, n in (("x", "N"), ("y", "E")):
        c[axis].append(_pos(axis, f"PSC{n}", f"TP{n}", f"P{n}"))
    c["z"].append(_pos("z", "PSCD", "TPD", "PD", -1.0, "z", "NED down, reported as height up",
                       frame="height relative to the EKF origin"))
    c["z"].append(_pos("z", "PSCZ", "TPZ", "PZ", 1.0, "z", "4.1-rc up-positive", frame="height relative to the EKF origin"))
    for axis, n in (("vx", "N"), ("vy", "E")):
        c[axis].append(PairSpec(axis, "velocity", "m/s", f"PSC{n}", f"TV{n}", f"PSC{n}", f"V{n}", loop="xy"))
    c["vz"].append(PairSpec("vz", "velocity", "m/s", "PSCD", "TVD", "PSCD", "VD", -1.0, -1.0, loop="z",
                            note="NED down, reported as climb up"))
    c["vz"].append(PairSpec("vz", "velocity", "m/s", "PSCZ", "TVZ", "PSCZ", "VZ", loop="z", note="4.1-rc up-positive"))
    for axis, x in (("x", "X"), ("y", "Y")):
        c[axis].append(_pos(axis, "PSC", f"TP{x}", f"P{x}", 0.01, note="3.6-4.0 PSC in cm"))
        c[axis].append(_pos(axis, "NTUN", f"DPos{x}", f"Pos{x}", 0.01, note="3.2-3.5 NTUN in cm"))
    for axis, x in (("vx", "X"), ("vy", "Y")):
        c[axis].append(PairSpec(axis, "velocity", "m/s", "PSC", f"TV{x}", "PSC", f"V{x}", 0.01, 0.01, loop="xy",
                                note="3.6-4.0 PSC in cm/s"))
        c[axis].append(PairSpec(axis, "velocity", "m/s", "NTUN", f"DVel{x}", "NTUN", f"Vel{x}", 0.01, 0.01,
                                loop="xy", note="NTUN in cm/s"))
    c["alt"].append(_pos("alt", "CTUN", "DAlt", "Alt", 1.0, "z", "CTUN altitude above the EKF origin; DAlt is 0 in "
                                                                 "manual-throttle modes", "altitude",
                         "height relative to the EKF origin"))
    c["climb"].append(PairSpec("climb", "velocity", "m/s", "CTUN", "DCRt", "CTUN", "CRt", 0.01, 0.01, loop="z",
                               note="cm/s up"))
    c["climb"].append(PairSpec("climb", "velocity", "m/s", "CTUN", "DCRate", "CTUN", "CRate", 0.01, 0.01, loop="z",
                               note="3.1 CTUN, cm/s up"))
    # MAVLink telemetry.
    for axis, q in (("roll", "roll"), ("pitch", "pitch"), ("yaw", "yaw")):
        c[axis].append(PairSpec(axis, "angle", "deg", "ATTITUDE_TARGET", f"q.{q}", "ATTITUDE", q, 1.0, RAD2DEG,
                                loop="attitude", angle=True, heading=axis == "yaw",
                                note="quaternion target; Copter 4.2+ on request",
                                frame_dependent=_HEADING if axis == "yaw" else ""))
    c["roll"].append(PairSpec("roll", "angle", "deg", "NAV_CONTROLLER_OUTPUT", "nav_roll", "ATTITUDE", "roll",
                              1.0, RAD2DEG, loop="attitude", angle=True,
                              note="telemetry: the attitude target as sent to the ground station"))
    c["pitch"].append(PairSpec("pitch", "angle", "deg", "NAV_CONTROLLER_OUTPUT", "nav_pitch", "ATTITUDE", "pitch",
                               1.0, RAD2DEG, loop="attitude", angle=True,
                               note="telemetry: the attitude target as sent to the ground station"))
    c["yaw"].append(PairSpec("yaw", "angle", "deg", "NAV_CONTROLLER_OUTPUT", "nav_bearing", "ATTITUDE", "yaw",
                             1.0, RAD2DEG, loop="attitude", angle=True, heading=True,
                             note="Copter sends the yaw target as nav_bearing (whole degrees)", frame_dependent=_HEADING))
    for axis, f in (("roll_rate", "roll"), ("pitch_rate", "pitch"), ("yaw_rate", "yaw")):
        c[axis].append(PairSpec(axis, "rate", "deg/s", "ATTITUDE_TARGET", f"body_{f}_rate", "ATTITUDE", f"{f}speed",
                                RAD2DEG, RAD2DEG, loop="rate"))
    for axis, f, sc in (("x", "x", 1.0), ("y", "y", 1.0), ("z", "z", -1.0)):
        c[axis].append(PairSpec(axis, "position", "m", "POSITION_TARGET_LOCAL_NED", f, "LOCAL_POSITION_NED", f, sc, sc,
                                loop="xy" if axis != "z" else "z", note="Copter 4.0+ Guided only",
                                frame_dependent=_ORIGIN))
    for axis, f, sc in (("vx", "vx", 1.0), ("vy", "vy", 1.0), ("vz", "vz", -1.0)):
        c[axis].append(PairSpec(axis, "velocity", "m/s", "POSITION_TARGET_LOCAL_NED", f, "LOCAL_POSITION_NED", f, sc,
                                sc, loop="xy" if axis != "vz" else "z"))
    # NAV_CONTROLLER_OUTPUT.alt_error is the distance to the waypoint's altitude, not the altitude
    # controller's error: it is never scored (see NOT_TRACKING_ERRORS).
    return {a: tuple(v) for a, v in c.items()}


#: Telemetry fields that look like tracking errors but are not, and why (shown by ``info``).
NOT_TRACKING_ERRORS: dict[str, str] = {
    "NAV_CONTROLLER_OUTPUT.alt_error": "the distance to the current waypoint's altitude, not the altitude "
                                       "controller's tracking error: not scored",
    "NAV_CONTROLLER_OUTPUT.xtrack_error": "the cross-track distance to the mission leg, not a controller error",
}


#: Candidate pairs per axis, in order of preference.
CANDIDATES: dict[str, tuple[PairSpec, ...]] = _candidates()

# ----------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Interval:
    """A time interval ``[start_s, end_s)`` in seconds since boot, with why it is listed."""

    start_s: float
    end_s: float
    reason: str = ""

    def to_list(self) -> list[float]:
        return [self.start_s, self.end_s]


@dataclass(frozen=True, eq=False)
class SignalPair:
    """Aligned desired/actual samples of one axis, in ``spec.unit``.

    Attributes
    ----------
    spec : PairSpec
    time_s : ndarray
        Sample times (seconds since boot), sorted.
    desired, actual : ndarray
        Scaled values; headings in [0, 360).
    valid : ndarray of bool
        Samples in which the loop was in control and both values are usable.
    excluded : tuple of Interval
        Merged intervals that were excluded, each with its reason.
    nominal_dt_s : float
        Median sample interval (used for coverage).
    """

    spec: PairSpec
    time_s: np.ndarray
    desired: np.ndarray
    actual: np.ndarray
    valid: np.ndarray
    excluded: tuple[Interval, ...] = ()
    nominal_dt_s: float = float("nan")

    @property
    def axis(self) -> str:
        return self.spec.axis

    @cached_property
    def error(self) -> np.ndarray:
        """``desired - actual``; angles wrapped to (-180, 180] (computed once)."""
        e = self.desired - self.actual
        return wrap_deg(e) if self.spec.angle else e

    @property
    def rate_hz(self) -> float:
        return 1.0 / self.nominal_dt_s if self.nominal_dt_s > 0 else float("nan")

    def window(self, start_s: float, end_s: float) -> np.ndarray:
        """Boolean mask of the samples with ``start_s <= time_s < end_s``."""
        return (self.time_s >= start_s) & (self.time_s < end_s)

    def to_frame(self) -> "pd.DataFrame":
        """Columns ``time_s, desired, actual, error, valid`` (for plots)."""
        import pandas as pd

        return pd.DataFrame({"time_s": self.time_s, "desired": self.desired, "actual": self.actual,
                             "error": self.error, "valid": self.valid})


def wrap_deg(angle_deg: np.ndarray | float) -> np.ndarray:
    """Wrap angles in degrees to (-180, 180] (NaN for non-finite angles, without a warning)."""
    a = np.asarray(angle_deg, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        return 180.0 - np.mod(180.0 - a, 360.0)


# ----------------------------------------------------------------------------- value access


def _quaternion(frame: Table) -> np.ndarray | None:
    """(n, 4) quaternion w, x, y, z from a ``q`` list column or ``q1..q4`` / ``q[0]..`` columns."""
    for names in (("q1", "q2", "q3", "q4"), ("q[0]", "q[1]", "q[2]", "q[3]"), ("q_0", "q_1", "q_2", "q_3"),
                  ("q0", "q1", "q2", "q3")):
        if all(n in frame.columns for n in names):
            return np.column_stack([frame.numbers(n) for n in names])
    if "q" in frame.columns:
        try:
            return np.array([list(v) for v in frame["q"]], dtype=np.float64).reshape(-1, 4)
        except (TypeError, ValueError):
            return None
    return None


def _euler_deg(q: np.ndarray, which: str) -> np.ndarray:
    w, x, y, z = q.T
    if which == "roll":
        return np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
    if which == "pitch":
        return np.degrees(np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0)))
    return np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


#: POSITION_TARGET_LOCAL_NED / ATTITUDE_TARGET type_mask bits that mark a field as ignored.
_IGNORE_BITS = {"x": 1, "y": 2, "z": 4, "vx": 8, "vy": 16, "vz": 32,
                "body_roll_rate": 1, "body_pitch_rate": 2, "body_yaw_rate": 4}


def _field_values(frame: Table, message: str, fieldname: str) -> np.ndarray | None:
    """Raw (unscaled) values of a possibly derived field; None when the frame lacks it."""
    if fieldname.startswith("q."):
        q = _quaternion(frame)
        if q is None:
            return None
        values = _euler_deg(q, fieldname[2:])
        if "type_mask" in frame.columns:  # bit 7: attitude ignored
            values = np.where(frame["type_mask"].astype(np.int64) & 128, np.nan, values)
        return values
    if fieldname not in frame.columns:
        return None
    values = coerce_float(frame[fieldname])
    if message in ("POSITION_TARGET_LOCAL_NED", "ATTITUDE_TARGET") and "type_mask" in frame.columns:
        bit = _IGNORE_BITS.get(fieldname)
        if bit:
            values = np.where(frame["type_mask"].astype(np.int64) & bit, np.nan, values)
    return values


def _frame(log: FlightLog, name: str) -> Table | None:
    """The vehicle's rows of message ``name`` (numpy columns), None without timed rows."""
    frame = vehicle_table(log, name)
    if frame is None or len(frame) == 0 or "time_s" not in frame.columns:
        return None
    return frame


def spec_available(log: FlightLog, spec: PairSpec) -> bool:
    """True when the log holds both members of ``spec`` with at least one row."""
    d = _frame(log, spec.desired_message)
    a = _frame(log, spec.actual_message)
    if d is None or a is None:
        return False
    if spec.desired_field.startswith("q."):
        ok = _quaternion(d) is not None
    else:
        ok = spec.desired_field in d.columns
    return ok and spec.actual_field in a.columns


def _firmware_version(log: FlightLog) -> tuple[int, int] | None:
    return log.firmware.major_minor if log.firmware is not None else None


def column_scale(log: FlightLog, message: str, column: str) -> tuple[float, str] | None:
    """(factor into SI, source) for a DataFlash column: from the log's FMTU multiplier where it
    gives one, else from the per-generation table; None when neither knows."""
    fmt = log.formats.get(message)
    if fmt is not None and fmt.multipliers and column in fmt.columns:
        k = fmt.columns.index(column)
        mult = fmt.multipliers[k] if k < len(fmt.multipliers) else None
        if mult is not None:
            from flightlog.formats.dfformat import builtin_scale

            builtin = builtin_scale(fmt.format[k]) if k < len(fmt.format) else None
            return (mult / builtin if builtin else mult), "FMTU"
        return None
    row = ardupilot.generation_unit(_firmware_version(log), message, column)
    return (row.scale, row.source) if row is not None else None


def _scaled_for(log: FlightLog, spec: PairSpec) -> PairSpec:
    """``spec`` with its scales taken from the log (FMTU, else the per-generation table)."""
    if is_mavlink(spec.desired_message):
        return spec
    sign = -1.0 if spec.actual_scale < 0 else 1.0
    found = column_scale(log, spec.actual_message, spec.actual_field)
    if found is None:
        if spec.desired_message == "RATE" and _firmware_version(log) is None:
            return replace(spec, note=(spec.note + "; " if spec.note else "") +
                           "unit assumed deg/s: the firmware is unknown (3.3 logged centidegrees/s)")
        return spec
    scale = sign * found[0]
    if scale == spec.actual_scale:
        return spec
    return replace(spec, desired_scale=scale, actual_scale=scale,
                   note=(spec.note + "; " if spec.note else "") + f"scale {abs(scale):g} from {found[1][:60]}")


def resolve(log: FlightLog, axis: str) -> PairSpec | None:
    """The first candidate of ``axis`` that ``log`` holds (with scales fixed for the log)."""
    for spec in CANDIDATES[axis]:
        if spec_available(log, spec):
            return _scaled_for(log, spec)
    return None


# ----------------------------------------------------------------------------- alignment


def _sorted_times(frame: Table) -> tuple[np.ndarray, np.ndarray]:
    t = frame.numbers("time_s")
    order = np.argsort(t, kind="stable")
    return t, order


def _interp_onto(t_src: np.ndarray, v_src: np.ndarray, t_dst: np.ndarray, max_gap_s: float,
                 angle: bool) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation of ``v_src`` at ``t_dst``; mask False where bracketing samples are too far."""
    ok = np.isfinite(t_src) & np.isfinite(v_src)
    t_src, v_src = t_src[ok], v_src[ok]
    out = np.full(t_dst.shape, np.nan)
    good = np.zeros(t_dst.shape, dtype=bool)
    if t_src.size == 0:
        return out, good
    if angle:
        v_src = np.degrees(np.unwrap(np.radians(v_src)))
    idx = np.searchsorted(t_src, t_dst, side="right")
    lo = np.clip(idx - 1, 0, t_src.size - 1)
    hi = np.clip(idx, 0, t_src.size - 1)
    inside = (idx > 0) & (idx < t_src.size)
    exact = np.isclose(t_src[lo], t_dst, rtol=0, atol=1e-9)
    span = t_src[hi] - t_src[lo]
    good = (inside & (span <= max_gap_s)) | exact
    out = np.interp(t_dst, t_src, v_src)
    out[~good] = np.nan
    return out, good


def _nominal_dt(time_s: np.ndarray) -> float:
    """Median positive sample interval (s); NaN with fewer than two distinct times."""
    steps = np.diff(time_s[np.isfinite(time_s)])
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else float("nan")


def _gap_limit_s(time_s: np.ndarray, params: SignalParameters) -> float:
    """The longest step between samples of ``time_s`` that is no logging gap (module docstring)."""
    return max(params.max_gap_s, params.gap_intervals * _nominal_dt(time_s))


def _mode_number(mode) -> int | None:
    if mode.number is not None:
        return int(mode.number)
    return COPTER_MODE_NUMBERS.get(str(mode.name).upper())


def mode_changes(log: FlightLog) -> list[tuple[float, int | None, str]]:
    """Real mode changes ``(time_s, number, name)``: repeated records of the same mode dropped."""
    changes: list[tuple[float, int | None, str]] = []
    prev: object = object()
    for m in sorted(log.modes, key=lambda m: m.time_s):
        key = _mode_number(m)
        key_cmp = key if key is not None else str(m.name)
        if key_cmp != prev:
            changes.append((float(m.time_s), key, str(m.name)))
            prev = key_cmp
    return changes


def _merge(intervals: Iterable[Interval]) -> tuple[Interval, ...]:
    """Merge overlapping intervals that share a reason; then sort by start."""
    by_reason: dict[str, list[Interval]] = {}
    for iv in intervals:
        if iv.end_s > iv.start_s:
            by_reason.setdefault(iv.reason, []).append(iv)
    merged: list[Interval] = []
    for reason, ivs in by_reason.items():
        ivs.sort(key=lambda i: i.start_s)
        cur = ivs[0]
        for iv in ivs[1:]:
            if iv.start_s <= cur.end_s:
                cur = Interval(cur.start_s, max(cur.end_s, iv.end_s), reason)
            else:
                merged.append(cur)
                cur = iv
        merged.append(cur)
    return tuple(sorted(merged, key=lambda i: (i.start_s, i.end_s)))


def _mask_runs(time_s: np.ndarray, bad: np.ndarray, reason: str, dt: float) -> list[Interval]:
    """Intervals covering runs of ``bad`` samples (each sample counts ``dt`` wide)."""
    if not bad.any():
        return []
    b = np.concatenate(([False], bad, [False])).astype(np.int8)
    starts = np.flatnonzero(np.diff(b) == 1)
    ends = np.flatnonzero(np.diff(b) == -1) - 1
    width = dt if np.isfinite(dt) else 0.0
    return [Interval(float(time_s[s]), float(time_s[e]) + width, reason) for s, e in zip(starts, ends)]


def activity_exclusions(log: FlightLog, spec: PairSpec, params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS,
                        end_s: float | None = None) -> list[Interval]:
    """Intervals in which the loop of ``spec`` was not in control (mode, mode settle, EKF reset)."""
    out: list[Interval] = []
    changes = mode_changes(log)
    t_end = log.time_range_s[1] if end_s is None else end_s
    if not np.isfinite(t_end):
        t_end = max((c[0] for c in changes), default=0.0)
    allowed = LOOP_MODES.get(spec.loop)
    gate = params.gate_modes and allowed is not None and log.vehicle in ("copter", "unknown")
    for i, (t, number, name) in enumerate(changes):
        t_next = changes[i + 1][0] if i + 1 < len(changes) else t_end
        if gate and number is not None and number not in allowed:
            out.append(Interval(t, t_next, f"mode {name} has no {spec.loop} loop"))
        if i > 0 and params.mode_settle_s > 0:  # the first record is no change
            out.append(Interval(t, t + params.mode_settle_s, "mode_settle"))
    if params.ekf_reset_settle_s > 0:
        for ev in log.events:
            loops = EKF_RESET_EVENTS.get(int(ev.id))
            if loops and (spec.loop in loops or spec.axis in loops):
                out.append(Interval(float(ev.time_s), float(ev.time_s) + params.ekf_reset_settle_s,
                                    f"ekf_reset ({ev.name})"))
    return out


#: The altitude estimate each logged climb rate belongs with (same message, same estimator, same
#: sign convention: PSCD is NED down for both). The 3.1 CTUN.CRate has none: its BarAlt is the
#: barometer, which an inertial climb rate legitimately leads, not the estimate it integrates to.
KINEMATIC_PARTNERS: dict[tuple[str, str], str] = {("CTUN", "CRt"): "Alt", ("PSCD", "VD"): "PD",
                                                  ("PSCZ", "VZ"): "PZ"}


def kinematic_exclusions(log: FlightLog, spec: PairSpec, time_s: np.ndarray, actual: np.ndarray,
                         altitude_raw: np.ndarray | None,
                         params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS) -> list[Interval]:
    """Where the climb rate ``actual`` (m/s, sorted ``time_s``) contradicts the altitude estimate
    it belongs with (:data:`KINEMATIC_PARTNERS`; ``altitude_raw`` its logged values at the same
    samples): for each window ``[t_i, t_i + kinematic_window_s]`` the altitude's change over the
    window divided by its length against the mean rate over it (trapezoid), equal for a
    consistent estimate. Runs of windows differing by more than ``kinematic_tolerance_mps``
    whose starts span at least ``kinematic_min_s`` become one interval covering those windows.
    Windows across a logging gap or containing an EKF altitude reset (EV 60) are not judged.
    """
    partner = KINEMATIC_PARTNERS.get((spec.actual_message, spec.actual_field))
    window, tol = params.kinematic_window_s, params.kinematic_tolerance_mps
    if partner is None or altitude_raw is None or not spec.same_message or window <= 0 or time_s.size < 3:
        return []
    found = column_scale(log, spec.actual_message, partner)
    sign = -1.0 if spec.actual_scale < 0 else 1.0
    ok = np.isfinite(time_s) & np.isfinite(actual) & np.isfinite(altitude_raw)
    t, rate = time_s[ok], actual[ok]
    alt = altitude_raw[ok] * sign * (found[0] if found else 1.0)
    if t.size < 3:
        return []
    steps = np.diff(t)
    limit = _gap_limit_s(t, params)
    gaps = np.concatenate(([0], np.cumsum(steps > limit)))
    j = np.searchsorted(t, t + window, side="left")
    inside = j < t.size
    j = np.clip(j, 0, t.size - 1)
    span = t[j] - t
    integral = np.concatenate(([0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * steps)))
    with np.errstate(divide="ignore", invalid="ignore"):
        mean_rate = (integral[j] - integral) / span
        alt_rate = (alt[j] - alt) / span
    judged = inside & (span > 0) & (span <= window + limit) & (gaps[j] == gaps)
    for ev in log.events:
        if int(ev.id) == ardupilot.EV_EKF_ALT_RESET:
            judged &= ~((t <= ev.time_s) & (t[j] >= ev.time_s))
    diff = mean_rate - alt_rate
    bad = judged & (np.abs(np.where(np.isfinite(diff), diff, 0.0)) > tol)
    out = []
    for s, e in true_runs(bad):
        if t[e] - t[s] < params.kinematic_min_s:
            continue
        worst = float(np.max(np.abs(diff[s:e + 1])))
        mean = float(np.mean(diff[s:e + 1]))
        out.append(Interval(float(t[s]), float(t[j[e]]),
                            f"kinematic: {spec.actual} departs from the rate of change of {spec.actual_message}."
                            f"{partner} by up to {worst:.1f} m/s (on average {mean:+.1f} m/s over {window:g} s "
                            f"windows) for {t[e] - t[s]:.1f} s: the logged climb rate contradicts its own altitude "
                            f"estimate"))
    return out


def in_intervals(time_s: np.ndarray, intervals: Sequence) -> np.ndarray:
    """Mask of the sorted times (s) inside any half-open ``[start_s, end_s)`` interval.

    ``intervals`` are anything with ``start_s`` and ``end_s`` (s): :class:`Interval`, flights,
    phases.
    """
    hit = np.zeros(time_s.shape, dtype=bool)
    for iv in intervals:
        lo = np.searchsorted(time_s, iv.start_s, side="left")
        hi = np.searchsorted(time_s, iv.end_s, side="left")
        hit[lo:hi] = True
    return hit


def _hold_onto(t_src: np.ndarray, v_src: np.ndarray, t_dst: np.ndarray, max_gap_s: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order hold of a setpoint ``v_src`` at ``t_dst`` (the last sample at or before, at most
    ``max_gap_s`` old); mask of the times that got a value."""
    ok = np.isfinite(t_src) & np.isfinite(v_src)
    t_src, v_src = t_src[ok], v_src[ok]
    if t_src.size == 0:
        return np.full(t_dst.shape, np.nan), np.zeros(t_dst.shape, dtype=bool)
    i = np.searchsorted(t_src, t_dst, side="right") - 1
    have = (i >= 0) & (t_dst - t_src[np.clip(i, 0, None)] <= max_gap_s)
    out = np.where(have, v_src[np.clip(i, 0, None)], np.nan)
    return out, have


def mode_intervals(log: FlightLog, modes: frozenset[int] | tuple[int, ...]) -> list[tuple[float, float]]:
    """``(start_s, end_s)`` of each stretch in which one of the mode numbers ``modes`` was in
    force (:func:`mode_changes`; the last mode lasts to the end, ``inf``; a mode logged by name
    only is numbered as a copter mode)."""
    changes = mode_changes(log)
    return [(t, changes[k + 1][0] if k + 1 < len(changes) else np.inf)
            for k, (t, number, _) in enumerate(changes) if number is not None and number in modes]


def mode_mask(log: FlightLog, time_s: np.ndarray, modes: frozenset[int] | tuple[int, ...]) -> np.ndarray:
    """Samples taken while one of the mode numbers ``modes`` was in force (:func:`mode_intervals`)."""
    out = np.zeros(time_s.shape, dtype=bool)
    for start, end in mode_intervals(log, modes):
        out |= (time_s >= start) & (time_s < end)
    return out


def _navigation_target(log: FlightLog, spec: PairSpec, td: np.ndarray, des: np.ndarray,
                       params: SignalParameters) -> tuple[np.ndarray, list[Interval]]:
    """In navigation modes, replace a pilot-input desired by ``spec.nav_desired`` (held onto the
    desired's times); where that is not logged, those samples are placeholders."""
    in_nav = mode_mask(log, td, ardupilot.NAVIGATION_MODES) if log.vehicle in ("copter", "unknown") \
        else np.zeros(td.shape, dtype=bool)
    if not in_nav.any():
        return des, []
    msg, _, fld = spec.nav_desired.partition(".")
    frame = _frame(log, msg)
    have = np.zeros(td.shape, dtype=bool)
    if frame is not None and fld in frame.columns:
        tn, order = _sorted_times(frame)
        found = column_scale(log, msg, fld)
        vn = _field_values(frame, msg, fld)[order] * (found[0] if found else 1.0)
        held, have = _hold_onto(tn[order], vn, td, _gap_limit_s(tn[order], params))
        des = np.where(in_nav & have, held, des)
    missing = in_nav & ~have
    reason = (f"placeholder: {spec.desired} is the pilot's stick, which the attitude loop ignores in navigation "
              f"modes, and {spec.nav_desired} is not logged there")
    return des, _mask_runs(td, missing, reason, _nominal_dt(td))


def _placeholders(spec: PairSpec, td: np.ndarray, raw_des: np.ndarray, act: np.ndarray, active: np.ndarray,
                  params: SignalParameters) -> list[Interval]:
    """Runs of exactly-zero position / altitude / velocity targets while the actual is far from 0."""
    far = params.placeholder_far.get(spec.unit)
    if not params.placeholders or far is None or spec.loop not in ("xy", "z") or td.size == 0:
        return []
    zero = (raw_des == 0.0) & active & np.isfinite(act)
    out = []
    dt = _nominal_dt(td)
    # a position held around 0 (a pipe's centre line, the origin) is a real target of 0; a velocity
    # target of 0 through climbs and descents is not
    held_at_zero = spec.unit == "m" and float(np.median(np.abs(act[active]))) <= far if active.any() else False
    if active.sum() >= 10 and zero.sum() >= 0.95 * active.sum() and np.std(act[active]) > far / 3 \
            and not held_at_zero:
        return [Interval(float(td[0]), float(td[-1]) + (dt if np.isfinite(dt) else 0.0),
                         f"placeholder: {spec.desired} is exactly 0 throughout while {spec.actual} varies "
                         f"(this firmware does not log the target)")]
    for iv in _mask_runs(td, zero, "", dt):
        inside = (td >= iv.start_s) & (td < iv.end_s) & zero
        if iv.end_s - iv.start_s < params.placeholder_s or not inside.any():
            continue
        level = float(np.median(np.abs(act[inside])))
        if level > far:
            out.append(Interval(iv.start_s, iv.end_s,
                                f"placeholder: {spec.desired} logged as exactly 0 while {spec.actual} is "
                                f"{level:.3g} {spec.unit} (a target the active mode does not drive)"))
    return out


def extract(log: FlightLog, spec: PairSpec, params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS, *,
            log_end_s: float | None = None) -> SignalPair:
    """Align the samples of ``spec`` in ``log`` and mark which are valid.

    ``log_end_s`` (the last ``time_s`` of the log, where the last mode lasts until) is computed
    from the log when not given; pass it when extracting many pairs of one log.

    Returns
    -------
    SignalPair
        Values scaled into ``spec.unit``; ``valid`` False inside every excluded interval.
    """
    dframe = _frame(log, spec.desired_message)
    aframe = _frame(log, spec.actual_message)
    if dframe is None or aframe is None:
        raise KeyError(f"{spec.desired} / {spec.actual} not in the log")
    td, order = _sorted_times(dframe)
    bad_stamp = isolated_stamps(td)[order]
    td = td[order]
    raw_des = _field_values(dframe, spec.desired_message, spec.desired_field)[order]
    des = raw_des * spec.desired_scale
    altitude_raw = None
    if spec.same_message:
        act = _field_values(aframe, spec.actual_message, spec.actual_field)[order] * spec.actual_scale
        gap_ok = np.ones(td.shape, dtype=bool)
        partner = KINEMATIC_PARTNERS.get((spec.actual_message, spec.actual_field))
        if partner is not None and partner in aframe.columns:
            altitude_raw = _field_values(aframe, spec.actual_message, partner)[order]
    else:
        ta, aorder = _sorted_times(aframe)
        araw = _field_values(aframe, spec.actual_message, spec.actual_field)[aorder] * spec.actual_scale
        limit = _gap_limit_s(ta[aorder], params)
        act, gap_ok = _interp_onto(ta[aorder], araw, td, limit, spec.angle)
    log_end = log.time_range_s[1] if log_end_s is None else log_end_s
    t_end = max(float(td[-1]), log_end if np.isfinite(log_end) else -np.inf) if td.size else None
    intervals: list[Interval] = []
    if spec.nav_desired and td.size:
        des, nav_missing = _navigation_target(log, spec, td, des, params)
        intervals += nav_missing
    if spec.heading:
        des = np.mod(des, 360.0)
        act = np.mod(act, 360.0)
    dt = _nominal_dt(td)
    finite = np.isfinite(des) & np.isfinite(act) & np.isfinite(td) & ~bad_stamp
    intervals += _mask_runs(td, ~gap_ok & np.isfinite(td), f"gap in {spec.actual_message}", dt)
    intervals += _mask_runs(td, gap_ok & ~finite, "invalid", dt)
    intervals += kinematic_exclusions(log, spec, td, np.where(bad_stamp, np.nan, act), altitude_raw, params)
    inactive = activity_exclusions(log, spec, params, end_s=t_end)
    active = finite & gap_ok & ~in_intervals(td, inactive) & ~in_intervals(td, intervals)
    intervals += _placeholders(spec, td, raw_des, act, active, params)
    valid = finite & gap_ok & ~in_intervals(td, inactive) & ~in_intervals(td, intervals)
    return SignalPair(spec=spec, time_s=td, desired=des, actual=act, valid=valid,
                      excluded=_merge(intervals + inactive), nominal_dt_s=dt)


def _too_slow(spec: PairSpec, rate_hz: float, params: SignalParameters) -> str:
    """"too slow to resolve the ... loop (needs N Hz)" when ``rate_hz`` is below
    :attr:`SignalParameters.min_rate_hz` for the quantity of ``spec``, else ""."""
    need = params.min_rate_hz.get(spec.quantity)
    if need is None or not np.isfinite(rate_hz) or rate_hz >= need:
        return ""
    return f"too slow to resolve the {spec.loop} loop (needs {need:g} Hz)"


def rate_shortfall(pair: SignalPair, params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS) -> str:
    """Why ``pair`` is logged too slowly to resolve its loop ("" when it is not): below
    :attr:`SignalParameters.min_rate_hz` for its quantity. Its samples then describe the samples,
    not the loop, so no tracking metric of it is given (:func:`flightlog.evaluation.document.evaluate`)."""
    slow = _too_slow(pair.spec, pair.rate_hz, params) if pair.time_s.size else ""
    return f"at {pair.rate_hz:.2g} Hz: {slow}" if slow else ""


def pair_flags(pairs: "dict[str, SignalPair]", params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS) -> list[Flag]:
    """``low_rate`` flags for pairs logged too slowly to resolve their loop,
    ``placeholder_setpoint`` flags for every placeholder interval of every pair and ``ekf`` flags
    for every climb rate that contradicts its altitude estimate (``kinematic`` intervals)."""
    flags: list[Flag] = []
    for pair in pairs.values():
        spec = pair.spec
        slow = rate_shortfall(pair, params)
        if slow:
            flags.append(Flag("low_rate", float(pair.time_s[0]), float(pair.time_s[-1]),
                              f"{spec.desired} vs {spec.actual} {slow}; its tracking metrics are not given"))
        for iv in pair.excluded:
            if iv.reason.startswith("placeholder"):
                flags.append(Flag("placeholder_setpoint", iv.start_s, iv.end_s, f"{spec.axis}: {iv.reason}"))
            elif iv.reason.startswith("kinematic"):
                flags.append(Flag("ekf", iv.start_s, iv.end_s, f"{spec.axis}: {iv.reason.partition(': ')[2]}; "
                                                               f"{spec.axis} not scored there"))
    return flags


def extract_once(log: FlightLog, spec: PairSpec, params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS, *,
                 log_end_s: float | None = None) -> SignalPair:
    """:func:`extract`, computed once per log, spec and parameters (:attr:`FlightLog.memo`): the
    crash detector, the step responses and the evaluation read the same pairs. The pair returned
    is shared: never mutate its arrays."""
    end = log.time_range_s[1] if log_end_s is None else log_end_s
    key = ("pair", spec, repr(params), end)  # the parameters hold dicts: their repr is the key
    memo = log.memo
    if key not in memo:
        memo[key] = extract(log, spec, params, log_end_s=end)
    return memo[key]


def discover(log: FlightLog, axes: Iterable[str] | None = None) -> dict[str, PairSpec]:
    """The pair found for each axis (axes without any are left out)."""
    found: dict[str, PairSpec] = {}
    for axis in (AXES if axes is None else axes):
        if axis not in CANDIDATES:
            raise ValueError(f"unknown axis {axis!r}; known: {', '.join(AXES)}")
        spec = resolve(log, axis)
        if spec is not None:
            found[axis] = spec
    return found


def signal_pairs(log: FlightLog, axes: Iterable[str] | None = None,
                 params: SignalParameters = DEFAULT_SIGNAL_PARAMETERS) -> dict[str, SignalPair]:
    """:func:`discover` then :func:`extract` every pair found."""
    end = log.time_range_s[1]
    return {axis: extract(log, spec, params, log_end_s=end) for axis, spec in discover(log, axes).items()}


def setpoint_messages() -> tuple[str, ...]:
    """Every desired-value message any candidate reads (for 'needs ...' errors)."""
    return tuple(sorted({s.desired_message for specs in CANDIDATES.values() for s in specs}))


# ----------------------------------------------------------------------------- sufficiency


@dataclass(frozen=True)
class SufficiencyRow:
    """One axis of :func:`data_sufficiency`.

    Attributes
    ----------
    axis : str
    desired, actual : str
        ``MSG.Field`` used (or, when absent, the alternatives separated by ``" | "``).
    present : bool
    rate_hz : float
        Median sample rate of the pair (NaN when absent).
    n : int
        Number of samples.
    note : str
    """

    axis: str
    desired: str
    actual: str
    present: bool
    rate_hz: float
    n: int
    note: str

    @property
    def pair(self) -> str:
        return f"{self.desired} vs {self.actual}"

    def to_dict(self) -> dict:
        return {"axis": self.axis, "pair": self.pair, "desired": self.desired, "actual": self.actual,
                "present": self.present, "rate_hz": self.rate_hz, "n": self.n, "note": self.note}


def data_sufficiency(log: FlightLog) -> list[SufficiencyRow]:
    """Which desired/actual pairs the log holds and at what rate, one row per axis."""
    rows: list[SufficiencyRow] = []
    tlog = log.source.format == "tlog"
    for axis in AXES:
        spec = resolve(log, axis)
        if spec is None:
            alts = [s for s in CANDIDATES[axis] if is_mavlink(s.desired_message) == tlog] or list(CANDIDATES[axis])
            note = "not logged"
            for field_name, why in NOT_TRACKING_ERRORS.items():
                msg, _, col = field_name.partition(".")
                if axis == "alt" and col == "alt_error" and log.has(msg, col):
                    note = f"not logged ({field_name} is {why})"
            rows.append(SufficiencyRow(axis, " | ".join(dict.fromkeys(s.desired for s in alts)),
                                       " | ".join(dict.fromkeys(s.actual for s in alts)), False, float("nan"), 0,
                                       note))
            continue
        frame = _frame(log, spec.desired_message)
        t = np.sort(frame.numbers("time_s"))
        dt = _nominal_dt(t)
        rate = 1.0 / dt if dt > 0 else float("nan")
        note = spec.note
        if not spec.same_message:
            note = (note + "; " if note else "") + "cross-message: actual interpolated"
        slow = _too_slow(spec, rate, DEFAULT_SIGNAL_PARAMETERS)
        if slow:
            note = (note + "; " if note else "") + f"{slow}: no tracking metric"
        rows.append(SufficiencyRow(axis, spec.desired, spec.actual, True, rate, int(t.size), note))
    return rows
