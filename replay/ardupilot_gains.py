"""The gains and limits ArduPilot flew with, read from a log's PARM per firmware generation.

:func:`as_flown_gains` turns a log's parameters into :class:`AsFlownGains`, the configuration of
the ``as_flown`` controller (``flightlog.replay.controllers.as_flown``), in one set of units
whatever the generation: angle P in 1/s, rate PID gains acting on rad/s errors with outputs
normalised to -1..1, filters in Hz, accelerations in rad/s^2 or m/s^2, speeds in m/s.

Generations (told apart by the parameter names the log carries, then by the firmware version):

``4.x``
    ``ATC_RAT_*_P/I/D/FF/IMAX/FLTT/FLTE/FLTD``, ``ATC_ANG_*_P``, ``ATC_INPUT_TC`` (from 3.6),
    ``ATC_ACCEL_*_MAX`` (cdeg/s^2), ``ATC_RATE_*_MAX`` (deg/s), ``ATC_RATE_FF_ENAB``;
    ``PSC_POSXY_P``, ``PSC_VELXY_P/I/D/IMAX/FLTE/FLTD/FF``, ``PSC_POSZ_P``, ``PSC_VELZ_*``,
    ``PSC_ACCZ_*`` (AC_PID on cm/s^2, output x 0.001 is throttle).
``3.4-3.6``
    ``ATC_RAT_*_FILT`` is one filter: on the derivative only for roll and pitch
    (``set_input_filter_d``), on the whole input for yaw (``set_input_filter_all``); input
    shaping from ``ATC_INPUT_TC`` where logged (3.6), else ``RC_FEEL_RP`` (smoothing gain
    ``2 + RC_FEEL_RP / 10``, i.e. a time constant of its inverse); position gains ``POS_XY_P``, ``VEL_XY_*``, ``POS_Z_P``, ``VEL_Z_P``,
    ``ACCEL_Z_*`` (3.6 spells some ``PSC_*``).
``3.3``
    ``RATE_RLL_P/I/D/IMAX/FILT_HZ`` and ``STB_*_P``: the rate loop works in centidegrees/s and
    its output spans +-4500 (``AC_AttitudeControl`` 3.3 ``rate_bf_to_motor_*``), so P/I/D are
    scaled by ``(18000 / pi) / 4500`` and IMAX by ``1 / 4500`` into the normalised units, and
    the log's RATE outputs by ``1 / 4500`` (:attr:`AsFlownGains.output_scale`). Rate limits
    ``ATC_RATE_RP_MAX`` / ``ATC_RATE_Y_MAX`` in cdeg/s.

Every field records where its value came from (:attr:`AsFlownGains.sources`): a parameter
name, or ``default`` (ArduPilot's default for that generation, used where the log lacks it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Mapping


GENERATIONS = ("3.3", "3.4-3.6", "4.x")
#: 3.3 rate loop: centidegrees/s in, +-4500 out
CDEG_PER_RAD = 18000.0 / math.pi
OUTPUT_SPAN_3_3 = 4500.0
AXIS_NAMES = ("RLL", "PIT", "YAW")

#: ArduPilot's controller constants (AC_AttitudeControl.h): the angle controller's
#: acceleration limit is half the axis limit, kept within these bounds, rad/s^2
ACCEL_RP_CONTROLLER_RAD_S2 = (math.radians(40.0), math.radians(720.0))
ACCEL_Y_CONTROLLER_RAD_S2 = (math.radians(10.0), math.radians(120.0))


def _per_axis(default):
    return field(default=default, metadata={"axes": ("roll", "pitch", "yaw")})


@dataclass(frozen=True)
class AsFlownGains:
    """ArduPilot's attitude and position controller configuration in one set of units.

    Attitude (per axis roll, pitch, yaw): ``ang_p`` 1/s; ``accel_max_rad_s2`` the axis
    acceleration limit (0 = off: plain P angle controller, no input shaping); ``rate_max_rad_s``
    (0 = none); rate PID ``rat_p`` (per rad/s), ``rat_i`` (per rad), ``rat_d`` (per rad/s^2),
    ``rat_ff`` (per rad/s), ``rat_imax`` (output units); filters ``rat_fltt_hz`` (target),
    ``rat_flte_hz`` (error), ``rat_fltd_hz`` (derivative), 0 = off. ``input_tc_s`` is the input
    shaping time constant; ``rate_ff_enable`` ArduPilot's ATC_RATE_FF_ENAB (shaping and target
    rate feed-forward); ``yaw_rate_ff_always`` the 3.3 structure that feeds the yaw target's
    rate forward whatever ATC_RATE_FF_ENAB says. ``velocity_target_ff``: the position controller
    feeds the derivative of its velocity target forward instead of the desired acceleration (up to
    3.5: no PSC_VELXY_D; 3.3-3.5 then also have no velocity D term, ``velxy_d`` 0).
    ``position_lean_shaping`` whether the
    position controller's lean angles go through input shaping and feed their rates forward
    (with ATC_RATE_FF_ENAB; 3.3's position modes call ``angle_ef_roll_pitch_rate_ef_yaw``, which
    neither shapes nor feeds roll and pitch forward); ``error_precession`` the term that rotates
    the roll and pitch errors with the body's yaw rate (rate target x += error y x gyro z, y -=
    error x x gyro z), set for 3.3 (``update_rate_bf_targets``). 3.4 to 4.4 have it too
    (``attitude_controller_run_quat``, later clamped to +-45 deg of error) but it is not set there:
    on the 3.4 and 3.6 logs it made the controller check's outputs worse (docs/replay_real_logs.md);
    recent 4.x rotates the target's feed-forward into the body frame instead.

    Position (NED): ``posxy_p`` 1/s, velocity PID ``velxy_p`` 1/s, ``velxy_i`` 1/s^2,
    ``velxy_d`` -, ``velxy_imax_mps2``, filters Hz, ``accel_xy_mps2`` the limit of the position
    P's square-root section (0 = linear); ``posz_p``, ``velz_p``/``velz_i``/``velz_d``,
    ``velz_imax_mps2``; the acceleration PID ``accz_*`` acts on cm/s^2 and its output x 0.001
    is throttle (``accz_imax`` in throttle units); ``thr_hover`` (MOT_THST_HOVER);
    ``angle_max_rad`` the lean limit; ``speed_up_mps`` / ``speed_dn_mps`` climb limits;
    ``angle_boost`` ATC_ANGLE_BOOST; ``gyro_filter_hz`` INS_GYRO_FILTER (the two-pole low-pass
    on the gyro the rate loop reads).

    ``output_scale``: logged RATE outputs divided by this are in the normalised units (4500
    for 3.3, else 1). ``generation`` and ``sources`` (field -> parameter or ``default``) say
    what was read.
    """

    generation: str = "4.x"
    ang_p: tuple[float, float, float] = _per_axis((4.5, 4.5, 4.5))
    accel_max_rad_s2: tuple[float, float, float] = _per_axis(
        (math.radians(1100.0), math.radians(1100.0), math.radians(270.0)))
    rate_max_rad_s: tuple[float, float, float] = _per_axis((0.0, 0.0, 0.0))
    rat_p: tuple[float, float, float] = _per_axis((0.135, 0.135, 0.18))
    rat_i: tuple[float, float, float] = _per_axis((0.135, 0.135, 0.018))
    rat_d: tuple[float, float, float] = _per_axis((0.0036, 0.0036, 0.0))
    rat_ff: tuple[float, float, float] = _per_axis((0.0, 0.0, 0.0))
    rat_imax: tuple[float, float, float] = _per_axis((0.5, 0.5, 0.5))
    rat_fltt_hz: tuple[float, float, float] = _per_axis((20.0, 20.0, 20.0))
    rat_flte_hz: tuple[float, float, float] = _per_axis((0.0, 0.0, 2.5))
    rat_fltd_hz: tuple[float, float, float] = _per_axis((20.0, 20.0, 0.0))
    input_tc_s: float = 0.15
    rate_ff_enable: bool = True
    yaw_rate_ff_always: bool = False
    velocity_target_ff: bool = False
    position_lean_shaping: bool = True
    error_precession: bool = False
    posxy_p: float = 1.0
    velxy_p: float = 2.0
    velxy_i: float = 1.0
    velxy_d: float = 0.5
    velxy_ff: float = 0.0
    velxy_imax_mps2: float = 10.0
    velxy_flte_hz: float = 5.0
    velxy_fltd_hz: float = 5.0
    accel_xy_mps2: float = 5.0
    posz_p: float = 1.0
    velz_p: float = 5.0
    velz_i: float = 0.0
    velz_d: float = 0.0
    velz_imax_mps2: float = 10.0
    accz_p: float = 0.5
    accz_i: float = 1.0
    accz_d: float = 0.0
    accz_imax: float = 0.8
    accz_flte_hz: float = 20.0
    accz_fltd_hz: float = 0.0
    thr_hover: float = 0.35
    angle_max_rad: float = math.radians(30.0)
    speed_up_mps: float = 2.5
    speed_dn_mps: float = 1.5
    angle_boost: bool = True
    gyro_filter_hz: float = 20.0
    output_scale: float = 1.0
    sources: Mapping[str, str] = field(default_factory=dict, compare=False)

    def describe(self) -> dict:
        """Gains and their sources as plain data."""
        out = {f.name: getattr(self, f.name) for f in fields(self) if f.name != "sources"}
        out = {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}
        return {"gains": out, "sources": dict(self.sources)}

    def to_params(self) -> dict[str, float]:
        """ArduPilot 4.x parameters that :func:`as_flown_gains` reads back as these gains (the
        3.x generations and ``output_scale`` are not written: a simulated log is 4.x)."""
        deg = math.degrees
        out: dict[str, float] = {}
        for i, axis in enumerate(AXIS_NAMES):
            out[f"ATC_ANG_{axis}_P"] = self.ang_p[i]
            for key, value in (("P", self.rat_p), ("I", self.rat_i), ("D", self.rat_d), ("FF", self.rat_ff),
                               ("IMAX", self.rat_imax), ("FLTT", self.rat_fltt_hz), ("FLTE", self.rat_flte_hz),
                               ("FLTD", self.rat_fltd_hz)):
                out[f"ATC_RAT_{axis}_{key}"] = value[i]
            letter = axis[0]
            out[f"ATC_ACCEL_{letter}_MAX"] = deg(self.accel_max_rad_s2[i]) * 100.0
            out[f"ATC_RATE_{letter}_MAX"] = deg(self.rate_max_rad_s[i])
        out.update({
            "ATC_INPUT_TC": self.input_tc_s, "ATC_RATE_FF_ENAB": float(self.rate_ff_enable),
            "ATC_ANGLE_BOOST": float(self.angle_boost), "PSC_POSXY_P": self.posxy_p, "PSC_VELXY_P": self.velxy_p,
            "PSC_VELXY_I": self.velxy_i, "PSC_VELXY_D": self.velxy_d, "PSC_VELXY_FF": self.velxy_ff,
            "PSC_VELXY_IMAX": self.velxy_imax_mps2 * 100.0, "PSC_VELXY_FLTE": self.velxy_flte_hz,
            "PSC_VELXY_FLTD": self.velxy_fltd_hz, "LOIT_ACC_MAX": self.accel_xy_mps2 * 100.0,
            "PSC_POSZ_P": self.posz_p, "PSC_VELZ_P": self.velz_p, "PSC_VELZ_I": self.velz_i, "PSC_VELZ_D": self.velz_d,
            "PSC_VELZ_IMAX": self.velz_imax_mps2 * 100.0, "PSC_ACCZ_P": self.accz_p, "PSC_ACCZ_I": self.accz_i,
            "PSC_ACCZ_D": self.accz_d, "PSC_ACCZ_IMAX": self.accz_imax * 1000.0, "PSC_ACCZ_FLTE": self.accz_flte_hz,
            "PSC_ACCZ_FLTD": self.accz_fltd_hz, "MOT_THST_HOVER": self.thr_hover,
            "ANGLE_MAX": deg(self.angle_max_rad) * 100.0, "PILOT_SPEED_UP": self.speed_up_mps * 100.0,
            "PILOT_SPEED_DN": self.speed_dn_mps * 100.0, "INS_GYRO_FILTER": self.gyro_filter_hz,
        })
        return out

    @property
    def accel_angle_controller_rad_s2(self) -> tuple[float, float, float]:
        """The angle controller's square-root limit per axis (half the axis limit, bounded;
        0 where the axis limit is off)."""
        out = []
        for axis, value in enumerate(self.accel_max_rad_s2):
            lo, hi = ACCEL_Y_CONTROLLER_RAD_S2 if axis == 2 else ACCEL_RP_CONTROLLER_RAD_S2
            out.append(0.0 if value <= 0.0 else min(max(value / 2.0, lo), hi))
        return tuple(out)


def generation_of(params: Mapping[str, float], version: tuple[int, int] | None = None) -> str:
    """``"4.x"``, ``"3.4-3.6"`` or ``"3.3"`` from the parameter names (then the version)."""
    if "ATC_RAT_RLL_FLTD" in params or "ATC_RAT_RLL_FLTT" in params:
        return "4.x"
    if "ATC_RAT_RLL_P" in params:
        return "3.4-3.6"
    if "RATE_RLL_P" in params:
        return "3.3"
    if version is not None:
        return "4.x" if version >= (4, 0) else ("3.4-3.6" if version >= (3, 4) else "3.3")
    return "4.x"


class _Reader:
    """Reads parameters with a scale, remembering which one gave each field."""

    def __init__(self, params: Mapping[str, float]):
        self.params = params
        self.values: dict = {}
        self.sources: dict[str, str] = {}

    def get(self, names: tuple[str, ...] | str, scale: float = 1.0) -> tuple[float, str] | None:
        for name in (names,) if isinstance(names, str) else names:
            value = self.params.get(name)
            if value is not None and math.isfinite(float(value)):
                return float(value) * scale, name
        return None

    def scalar(self, key: str, names, scale: float = 1.0, *, positive: bool = False) -> None:
        found = self.get(names, scale)
        if found is not None and (not positive or found[0] > 0.0):
            self.values[key] = found[0]
            self.sources[key] = found[1]

    def axes(self, key: str, pattern: str, scale: float = 1.0, defaults: tuple = ()) -> None:
        """Per-axis values from ``pattern.format(axis)`` for RLL, PIT, YAW."""
        current = list(self.values.get(key, defaults))
        used = []
        for i, axis in enumerate(AXIS_NAMES):
            names = tuple(p.format(axis) for p in ((pattern,) if isinstance(pattern, str) else pattern))
            found = self.get(names, scale)
            if found is not None:
                current[i] = found[0]
                used.append(found[1])
        if used:
            self.values[key] = tuple(current)
            self.sources[key] = ", ".join(used)


def as_flown_gains(params: Mapping[str, float], version: tuple[int, int] | None = None) -> AsFlownGains:
    """The controller configuration a log flew with (module docstring).

    Parameters
    ----------
    params : mapping
        The log's final PARM values.
    version : (major, minor), optional
        Firmware version, used only when the parameter names do not tell the generation.
    """
    generation = generation_of(params, version)
    base = AsFlownGains(generation=generation)
    r = _Reader(params)
    r.values = {f.name: getattr(base, f.name) for f in fields(base) if f.name not in ("sources", "generation")}
    if generation == "3.3":
        r.values["error_precession"] = True
        r.sources["error_precession"] = "3.3 update_rate_bf_targets: roll/pitch errors rotated by the gyro's yaw rate"
    rad = math.radians
    if generation == "3.3":
        unit = CDEG_PER_RAD / OUTPUT_SPAN_3_3
        r.values["output_scale"] = OUTPUT_SPAN_3_3
        r.values["yaw_rate_ff_always"] = True
        r.sources["yaw_rate_ff_always"] = "3.3 adds the yaw rate feed-forward with ATC_RATE_FF_ENAB off"
        r.values["position_lean_shaping"] = False
        r.sources["position_lean_shaping"] = ("3.3 position modes (angle_ef_roll_pitch_rate_ef_yaw): lean angles "
                                              "unshaped, no roll/pitch feed-forward")
        r.sources["output_scale"] = "3.3 rate outputs span +-4500"
        r.axes("ang_p", "STB_{}_P")
        r.axes("rat_p", "RATE_{}_P", unit)
        r.axes("rat_i", "RATE_{}_I", unit)
        r.axes("rat_d", "RATE_{}_D", unit)
        r.axes("rat_imax", "RATE_{}_IMAX", 1.0 / OUTPUT_SPAN_3_3)
        _single_filter(r, "RATE_{}_FILT_HZ")
        rp = r.get("ATC_RATE_RP_MAX", rad(0.01))
        yaw = r.get("ATC_RATE_Y_MAX", rad(0.01))
        if rp is not None or yaw is not None:
            r.values["rate_max_rad_s"] = (rp[0] if rp else 0.0, rp[0] if rp else 0.0, yaw[0] if yaw else 0.0)
            r.sources["rate_max_rad_s"] = "ATC_RATE_RP_MAX, ATC_RATE_Y_MAX"
    else:
        r.axes("ang_p", "ATC_ANG_{}_P")
        r.axes("rat_p", "ATC_RAT_{}_P")
        r.axes("rat_i", "ATC_RAT_{}_I")
        r.axes("rat_d", "ATC_RAT_{}_D")
        r.axes("rat_ff", "ATC_RAT_{}_FF")
        r.axes("rat_imax", "ATC_RAT_{}_IMAX")
        if generation == "4.x":
            r.axes("rat_fltt_hz", "ATC_RAT_{}_FLTT")
            r.axes("rat_flte_hz", "ATC_RAT_{}_FLTE")
            r.axes("rat_fltd_hz", "ATC_RAT_{}_FLTD")
        else:
            _single_filter(r, "ATC_RAT_{}_FILT")
        found = [r.get(f"ATC_RATE_{a}_MAX", rad(1.0)) for a in ("R", "P", "Y")]
        if any(found):
            r.values["rate_max_rad_s"] = tuple(f[0] if f else 0.0 for f in found)
            r.sources["rate_max_rad_s"] = ", ".join(f[1] for f in found if f)
    r.scalar("input_tc_s", "ATC_INPUT_TC", positive=True)  # 3.6+
    if "input_tc_s" not in r.sources:
        feel = r.get("RC_FEEL_RP")
        if feel is not None:
            r.values["input_tc_s"] = 1.0 / (2.0 + feel[0] / 10.0)
            r.sources["input_tc_s"] = "RC_FEEL_RP (smoothing gain 2 + RC_FEEL_RP/10)"
    accel = [r.get(f"ATC_ACCEL_{a}_MAX", rad(0.01)) for a in ("R", "P", "Y")]
    if any(accel):
        current = list(r.values["accel_max_rad_s2"])
        r.values["accel_max_rad_s2"] = tuple(a[0] if a else current[i] for i, a in enumerate(accel))
        r.sources["accel_max_rad_s2"] = ", ".join(a[1] for a in accel if a)
    ff = r.get("ATC_RATE_FF_ENAB")
    if ff is not None:
        r.values["rate_ff_enable"] = ff[0] > 0.5
        r.sources["rate_ff_enable"] = ff[1]
    _position(r, generation)
    _limits(r)
    return AsFlownGains(generation=generation, sources=r.sources, **r.values)


def _single_filter(r: _Reader, pattern: str) -> None:
    """One ``FILT`` per axis (3.3-3.6): the derivative filter for roll and pitch, the input
    filter for yaw; no target filter."""
    found = [r.get(pattern.format(a)) for a in AXIS_NAMES]
    if not any(found):
        return
    hz = [f[0] if f else 20.0 for f in found]
    r.values["rat_fltt_hz"] = (0.0, 0.0, 0.0)
    r.values["rat_flte_hz"] = (0.0, 0.0, hz[2])
    r.values["rat_fltd_hz"] = (hz[0], hz[1], 0.0)
    names = ", ".join(f[1] for f in found if f)
    r.sources["rat_fltt_hz"] = "none before 4.0"
    r.sources["rat_flte_hz"] = f"{names} (yaw: input filter)"
    r.sources["rat_fltd_hz"] = f"{names} (roll/pitch: derivative filter)"


def _position(r: _Reader, generation: str) -> None:
    cm = 0.01
    r.scalar("posxy_p", ("PSC_POSXY_P", "POS_XY_P", "HLD_LAT_P"))
    r.scalar("velxy_p", ("PSC_VELXY_P", "VEL_XY_P", "LOITER_LAT_P"))
    r.scalar("velxy_i", ("PSC_VELXY_I", "VEL_XY_I", "LOITER_LAT_I"))
    r.scalar("velxy_d", ("PSC_VELXY_D", "LOITER_LAT_D"))
    if generation != "4.x" and "PSC_VELXY_D" not in r.params:
        # up to 3.5 (3.3-3.5: VEL_XY_P/I/IMAX/FILT_HZ) AC_PosControl feeds the derivative of the velocity
        # target forward (rate_to_accel_xy), and 3.3-3.5's velocity controller is an AC_PI_2D (no D term)
        r.values["velocity_target_ff"] = True
        r.sources["velocity_target_ff"] = "structure before PSC_VELXY_D (3.6)"
        if "velxy_d" not in r.sources:
            r.values["velxy_d"] = 0.0
            r.sources["velxy_d"] = "none before PSC_VELXY_D (the 3.3-3.5 velocity controller is PI)"
    r.scalar("velxy_ff", "PSC_VELXY_FF")
    r.scalar("velxy_imax_mps2", ("PSC_VELXY_IMAX", "VEL_XY_IMAX", "LOITER_LAT_IMAX"), cm)
    if generation == "4.x":
        r.scalar("velxy_flte_hz", "PSC_VELXY_FLTE")
        r.scalar("velxy_fltd_hz", "PSC_VELXY_FLTD")
    else:
        r.scalar("velxy_flte_hz", ("PSC_VELXY_FILT", "VEL_XY_FILT_HZ"))
        r.scalar("velxy_fltd_hz", ("PSC_VELXY_D_FILT", "VEL_XY_FILT_HZ"))
    r.scalar("accel_xy_mps2", ("LOIT_ACC_MAX", "WPNAV_LOIT_MAXA", "WPNAV_ACCEL"), cm, positive=True)
    r.scalar("posz_p", ("PSC_POSZ_P", "POS_Z_P", "THR_ALT_P"))
    r.scalar("velz_p", ("PSC_VELZ_P", "VEL_Z_P", "THR_RATE_P"))
    r.scalar("velz_i", "PSC_VELZ_I")
    r.scalar("velz_d", "PSC_VELZ_D")
    r.scalar("velz_imax_mps2", "PSC_VELZ_IMAX", cm)
    r.scalar("accz_p", ("PSC_ACCZ_P", "ACCEL_Z_P", "THR_ACCEL_P"))
    r.scalar("accz_i", ("PSC_ACCZ_I", "ACCEL_Z_I", "THR_ACCEL_I"))
    r.scalar("accz_d", ("PSC_ACCZ_D", "ACCEL_Z_D", "THR_ACCEL_D"))
    r.scalar("accz_imax", ("PSC_ACCZ_IMAX", "ACCEL_Z_IMAX", "THR_ACCEL_IMAX"), 0.001)
    r.scalar("accz_flte_hz", ("PSC_ACCZ_FLTE", "PSC_ACCZ_FILT", "ACCEL_Z_FILT", "ACCEL_Z_FILT_HZ"))
    r.scalar("accz_fltd_hz", "PSC_ACCZ_FLTD")


def _limits(r: _Reader) -> None:
    hover = r.get("MOT_THST_HOVER")
    if hover is not None and 0.05 <= hover[0] <= 0.9:
        r.values["thr_hover"], r.sources["thr_hover"] = hover
    else:
        mid = r.get("THR_MID", 0.001)
        if mid is not None and 0.05 <= mid[0] <= 0.9:
            r.values["thr_hover"], r.sources["thr_hover"] = mid
    angle = r.get("ATC_ANGLE_MAX", math.radians(1.0))
    if angle is None or not 0.05 < angle[0] < 1.6:
        angle = r.get("ANGLE_MAX", math.radians(0.01))
    if angle is not None and 0.05 < angle[0] < 1.6:
        r.values["angle_max_rad"], r.sources["angle_max_rad"] = angle
    psc = r.get("PSC_ANGLE_MAX", math.radians(1.0))
    if psc is not None and 0.05 < psc[0] < r.values["angle_max_rad"]:
        r.values["angle_max_rad"], r.sources["angle_max_rad"] = psc
    r.scalar("speed_up_mps", ("PILOT_SPEED_UP", "PILOT_VELZ_MAX", "WPNAV_SPEED_UP"), 0.01, positive=True)
    r.scalar("speed_dn_mps", ("PILOT_SPEED_DN", "PILOT_VELZ_MAX", "WPNAV_SPEED_DN"), 0.01, positive=True)
    r.scalar("gyro_filter_hz", "INS_GYRO_FILTER", positive=True)
    boost = r.get("ATC_ANGLE_BOOST")
    if boost is not None:
        r.values["angle_boost"] = boost[0] > 0.5
        r.sources["angle_boost"] = boost[1]
