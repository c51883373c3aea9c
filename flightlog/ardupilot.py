"""ArduPilot semantics as module-level tables and pure functions.

Mode numbers per vehicle, which controller loops each Copter mode runs, ModeReason, EV event
ids, ERR subsystems and codes, ARM methods, firmware version strings, the vehicle type from a
VER record, a MSG text or a MAVLink HEARTBEAT, vehicle limits read from parameters, and the
units of columns per firmware generation where a log carries no FMTU/MULT.
The tables follow ArduPilot's own enums (``mode.h``, ``ModeReason.h``, ``AP_Logger.h``
``LogEvent`` / ``LogErrorSubsystem`` / ``LogErrorCode``, ``AP_Arming::Method``); see
LOGFORMAT.md sections 2-3. Nothing here reads files: the functions map numbers and strings to
names.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Mapping


# --------------------------------------------------------------------------- firmware record
@dataclass(frozen=True)
class Firmware:
    """Firmware identification from VER or the first version MSG."""

    string: str  # e.g. "ArduCopter V4.6.0-dev (b4a97eca)"
    vehicle: str  # "copter" | "plane" | "rover" | "sub" | "tracker" | "blimp" | "unknown"
    version: str  # "4.6.0"
    major: int | None = None
    minor: int | None = None
    patch: int | None = None
    release_type: str = ""  # "dev" | "rc1" | "beta2" | "official" | ""
    git_hash: str = ""

    @property
    def major_minor(self) -> tuple[int, int] | None:
        """(major, minor), or None when either is unknown."""
        return (self.major, self.minor) if self.major is not None and self.minor is not None else None

    def to_dict(self) -> dict:
        return {
            "string": self.string,
            "vehicle": self.vehicle,
            "version": self.version,
            "major": self.major,
            "minor": self.minor,
            "patch": self.patch,
            "release_type": self.release_type,
            "git_hash": self.git_hash,
        }



# --------------------------------------------------------------------------- flight modes
COPTER_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 5: "LOITER", 6: "RTL",
    7: "CIRCLE", 8: "POSITION", 9: "LAND", 10: "OF_LOITER", 11: "DRIFT", 13: "SPORT", 14: "FLIP",
    15: "AUTOTUNE", 16: "POSHOLD", 17: "BRAKE", 18: "THROW", 19: "AVOID_ADSB",
    20: "GUIDED_NOGPS", 21: "SMART_RTL", 22: "FLOWHOLD", 23: "FOLLOW", 24: "ZIGZAG",
    25: "SYSTEMID", 26: "AUTOROTATE", 27: "AUTO_RTL", 28: "TURTLE", 29: "RATE_ACRO",
}

PLANE_MODES: dict[int, str] = {
    0: "MANUAL", 1: "CIRCLE", 2: "STABILIZE", 3: "TRAINING", 4: "ACRO", 5: "FBWA", 6: "FBWB",
    7: "CRUISE", 8: "AUTOTUNE", 10: "AUTO", 11: "RTL", 12: "LOITER", 13: "TAKEOFF",
    14: "AVOID_ADSB", 15: "GUIDED", 16: "INITIALISING", 17: "QSTABILIZE", 18: "QHOVER",
    19: "QLOITER", 20: "QLAND", 21: "QRTL", 22: "QAUTOTUNE", 23: "QACRO", 24: "THERMAL",
    25: "LOITERALTQLAND", 26: "AUTOLAND",
}

ROVER_MODES: dict[int, str] = {
    0: "MANUAL", 1: "ACRO", 2: "LEARNING", 3: "STEERING", 4: "HOLD", 5: "LOITER", 6: "FOLLOW",
    7: "SIMPLE", 8: "DOCK", 9: "CIRCLE", 10: "AUTO", 11: "RTL", 12: "SMART_RTL", 15: "GUIDED",
    16: "INITIALISING",
}

SUB_MODES: dict[int, str] = {
    0: "STABILIZE", 1: "ACRO", 2: "ALT_HOLD", 3: "AUTO", 4: "GUIDED", 7: "CIRCLE", 9: "SURFACE",
    16: "POSHOLD", 19: "MANUAL", 20: "MOTOR_DETECT", 21: "SURFTRAK",
}

TRACKER_MODES: dict[int, str] = {0: "MANUAL", 1: "STOP", 2: "SCAN", 3: "SERVO_TEST",
                                 4: "GUIDED", 10: "AUTO", 16: "INITIALISING"}

BLIMP_MODES: dict[int, str] = {0: "LAND", 1: "MANUAL", 2: "VELOCITY", 3: "LOITER", 4: "RTL"}

#: vehicle name -> mode table ("heli" flies Copter's modes; "boat" Rover's)
MODES_BY_VEHICLE: dict[str, dict[int, str]] = {
    "copter": COPTER_MODES, "heli": COPTER_MODES, "plane": PLANE_MODES, "rover": ROVER_MODES,
    "boat": ROVER_MODES, "sub": SUB_MODES, "tracker": TRACKER_MODES, "blimp": BLIMP_MODES,
}


def mode_name(vehicle: str, number: int | None) -> str:
    """Name of flight mode ``number`` for ``vehicle`` ("copter", "plane", "rover", "sub", ...).

    Unknown vehicles use Copter's table (pymavlink's default for DataFlash logs); unknown
    numbers give ``"Mode(N)"``.
    """
    if number is None:
        return "UNKNOWN"
    table = MODES_BY_VEHICLE.get(vehicle, COPTER_MODES)
    return table.get(int(number), f"Mode({int(number)})")


def mode_number(vehicle: str, name: str) -> int | None:
    """Inverse of :func:`mode_name` (case-insensitive); ``None`` when the name is unknown."""
    table = MODES_BY_VEHICLE.get(vehicle, COPTER_MODES)
    wanted = name.strip().upper()
    for number, label in table.items():
        if label == wanted:
            return number
    return None


#: Copter mode names to numbers (text logs and old MODE records log the name).
COPTER_MODE_NUMBERS: dict[str, int] = {name: number for number, name in COPTER_MODES.items()}

#: Copter modes in which each controller loop is in control (MODE.ModeNum / HEARTBEAT
#: custom_mode); ``None`` means every mode. ``xy``: the horizontal position controller (Auto,
#: Guided, Loiter, RTL, Circle, Land, Brake, SmartRTL, Follow, ZigZag, AutoRTL); ``z``:
#: automatic throttle (those plus AltHold, Sport, AutoTune, PosHold, FlowHold). LOGFORMAT.md
#: section 3, from ``mode.h`` ``has_manual_throttle()`` / ``requires_GPS()``.
LOOP_MODES: dict[str, frozenset[int] | None] = {
    "attitude": None,
    "rate": None,
    "xy": frozenset({3, 4, 5, 6, 7, 9, 17, 21, 23, 24, 27}),
    "z": frozenset({2, 3, 4, 5, 6, 7, 9, 13, 15, 16, 17, 21, 22, 23, 24, 27}),
}

#: Copter LAND mode.
LAND_MODES = frozenset({9})
#: Copter modes that end in a landing on their own: LAND, RTL, SMART_RTL, AUTO_RTL (and AUTO
#: running a NAV_LAND, which the mode number alone does not tell).
LANDING_MODES = frozenset({9, 6, 21, 27})
#: Copter modes in which the attitude may legitimately leave ANGLE_MAX (rate-only or
#: scripted attitude): ACRO, FLIP, TURTLE, RATE_ACRO.
UNLIMITED_ATTITUDE_MODES = frozenset({1, 14, 28, 29})
#: Copter modes whose roll/pitch target comes from the navigation (position) controller,
#: not the pilot's stick: the ``xy`` loop modes.
NAVIGATION_MODES = LOOP_MODES["xy"]


# --------------------------------------------------------------------------- mode reasons
MODE_REASONS: dict[int, str] = {
    0: "UNKNOWN", 1: "RC_COMMAND", 2: "GCS_COMMAND", 3: "RADIO_FAILSAFE", 4: "BATTERY_FAILSAFE",
    5: "GCS_FAILSAFE", 6: "EKF_FAILSAFE", 7: "GPS_GLITCH", 8: "MISSION_END",
    9: "THROTTLE_LAND_ESCAPE", 10: "FENCE_BREACHED", 11: "TERRAIN_FAILSAFE", 12: "BRAKE_TIMEOUT",
    13: "FLIP_COMPLETE", 14: "AVOIDANCE", 15: "AVOIDANCE_RECOVERY", 16: "THROW_COMPLETE",
    17: "TERMINATE", 18: "TOY_MODE", 19: "CRASH_FAILSAFE", 20: "SOARING_FBW_B_WITH_MOTOR_RUNNING",
    21: "SOARING_THERMAL_DETECTED", 22: "SOARING_THERMAL_ESTIMATE_DETERIORATED",
    23: "VTOL_FAILED_TRANSITION", 24: "VTOL_FAILED_TAKEOFF", 25: "FAILSAFE", 26: "INITIALISED",
    27: "SURFACE_COMPLETE", 28: "BAD_DEPTH", 29: "LEAK_FAILSAFE", 30: "SERVOTEST", 31: "STARTUP",
    32: "SCRIPTING", 33: "UNAVAILABLE", 34: "AUTOROTATION_START", 35: "AUTOROTATION_BAILOUT",
    36: "SOARING_ALT_TOO_HIGH", 37: "SOARING_ALT_TOO_LOW", 38: "SOARING_DRIFT_EXCEEDED",
    39: "RTL_COMPLETE_SWITCHING_TO_VTOL_LAND_RTL",
    40: "RTL_COMPLETE_SWITCHING_TO_FIXEDWING_AUTOLAND", 41: "MISSION_CMD", 42: "FRSKY_COMMAND",
    43: "FENCE_RETURN_PREVIOUS_MODE", 44: "QRTL_INSTEAD_OF_RTL", 45: "AUTO_RTL_EXIT",
    46: "LOITER_ALT_REACHED_QLAND", 47: "LOITER_ALT_IN_VTOL", 48: "RADIO_FAILSAFE_RECOVERY",
    49: "QLAND_INSTEAD_OF_RTL", 50: "DEADRECKON_FAILSAFE", 51: "MODE_TAKEOFF_FAILSAFE",
    52: "DDS_COMMAND",
}


def mode_reason_name(reason: int | None) -> str | None:
    """ModeReason name (``None`` for ``None``; ``"REASON(N)"`` when unknown)."""
    if reason is None:
        return None
    return MODE_REASONS.get(int(reason), f"REASON({int(reason)})")


# --------------------------------------------------------------------------- events (EV.Id)
EV_ARMED = 10
EV_DISARMED = 11
EV_AUTO_ARMED = 15
EV_LAND_COMPLETE_MAYBE = 17
EV_LAND_COMPLETE = 18
EV_FLIP_START = 21
EV_FLIP_END = 22
EV_NOT_LANDED = 28
EV_PARACHUTE_RELEASED = 51
EV_MOTORS_EMERGENCY_STOPPED = 54
EV_EKF_ALT_RESET = 60
EV_LAND_CANCELLED_BY_PILOT = 61
EV_EKF_YAW_RESET = 62
EV_GPS_PRIMARY_CHANGED = 67

#: EV ids of EKF resets and the loops / axes whose state they step (LOGFORMAT.md section 5:
#: "EKF resets (EV 60/62) step target and actual").
EKF_RESET_EVENTS: dict[int, frozenset[str]] = {EV_EKF_ALT_RESET: frozenset({"z"}),
                                                EV_EKF_YAW_RESET: frozenset({"yaw"})}
#: EV ids that mean an EKF reset or source / lane change (flags of kind ``ekf``).
EKF_EVENTS = frozenset({60, 62, 67, 85, 86, 87})

EVENTS: dict[int, str] = {
    10: "ARMED", 11: "DISARMED", 15: "AUTO_ARMED", 16: "TAKEOFF", 17: "LAND_COMPLETE_MAYBE",
    18: "LAND_COMPLETE", 19: "LOST_GPS", 21: "FLIP_START", 22: "FLIP_END", 25: "SET_HOME",
    26: "SET_SIMPLE_ON", 27: "SET_SIMPLE_OFF", 28: "NOT_LANDED", 29: "SET_SUPERSIMPLE_ON",
    30: "AUTOTUNE_INITIALISED", 31: "AUTOTUNE_OFF", 32: "AUTOTUNE_RESTART",
    33: "AUTOTUNE_SUCCESS", 34: "AUTOTUNE_FAILED", 35: "AUTOTUNE_REACHED_LIMIT",
    36: "AUTOTUNE_PILOT_TESTING", 37: "AUTOTUNE_SAVEDGAINS", 38: "SAVE_TRIM", 39: "SAVEWP_ADD_WP",
    41: "FENCE_ENABLE", 42: "FENCE_DISABLE", 43: "ACRO_TRAINER_OFF", 44: "ACRO_TRAINER_LEVELING",
    45: "ACRO_TRAINER_LIMITED", 46: "GRIPPER_GRAB", 47: "GRIPPER_RELEASE",
    49: "PARACHUTE_DISABLED", 50: "PARACHUTE_ENABLED", 51: "PARACHUTE_RELEASED",
    52: "LANDING_GEAR_DEPLOYED", 53: "LANDING_GEAR_RETRACTED", 54: "MOTORS_EMERGENCY_STOPPED",
    55: "MOTORS_EMERGENCY_STOP_CLEARED", 56: "MOTORS_INTERLOCK_DISABLED",
    57: "MOTORS_INTERLOCK_ENABLED", 58: "ROTOR_RUNUP_COMPLETE", 59: "ROTOR_SPEED_BELOW_CRITICAL",
    60: "EKF_ALT_RESET", 61: "LAND_CANCELLED_BY_PILOT", 62: "EKF_YAW_RESET",
    63: "AVOIDANCE_ADSB_ENABLE", 64: "AVOIDANCE_ADSB_DISABLE", 65: "AVOIDANCE_PROXIMITY_ENABLE",
    66: "AVOIDANCE_PROXIMITY_DISABLE", 67: "GPS_PRIMARY_CHANGED", 68: "WINCH_RELAXED",
    69: "WINCH_LENGTH_CONTROL", 70: "WINCH_RATE_CONTROL", 71: "ZIGZAG_STORE_A",
    72: "ZIGZAG_STORE_B", 73: "LAND_REPO_ACTIVE", 74: "STANDBY_ENABLE", 75: "STANDBY_DISABLE",
    80: "FENCE_FLOOR_ENABLE", 81: "FENCE_FLOOR_DISABLE", 85: "EK3_SRC_PRIMARY",
    86: "EK3_SRC_SECONDARY", 87: "EK3_SRC_TERTIARY", 90: "AIRSPEED_PRIMARY_CHANGED",
    163: "SURFACED", 164: "NOT_SURFACED", 165: "BOTTOMED", 166: "NOT_BOTTOMED",
}


def event_name(event_id: int) -> str:
    """Name of EV id ``event_id`` (``"EVENT(N)"`` when unknown)."""
    return EVENTS.get(int(event_id), f"EVENT({int(event_id)})")


# --------------------------------------------------------------------------- ERR subsystems
ERROR_SUBSYSTEMS: dict[int, str] = {
    1: "MAIN", 2: "RADIO", 3: "COMPASS", 4: "OPTFLOW", 5: "FAILSAFE_RADIO", 6: "FAILSAFE_BATT",
    7: "FAILSAFE_GPS", 8: "FAILSAFE_GCS", 9: "FAILSAFE_FENCE", 10: "FLIGHT_MODE", 11: "GPS",
    12: "CRASH_CHECK", 13: "FLIP", 14: "AUTOTUNE", 15: "PARACHUTES", 16: "EKFCHECK",
    17: "FAILSAFE_EKFINAV", 18: "BARO", 19: "CPU", 20: "FAILSAFE_ADSB", 21: "TERRAIN",
    22: "NAVIGATION", 23: "FAILSAFE_TERRAIN", 24: "EKF_PRIMARY", 25: "THRUST_LOSS_CHECK",
    26: "FAILSAFE_SENSORS", 27: "FAILSAFE_LEAK", 28: "PILOT_INPUT", 29: "FAILSAFE_VIBE",
    30: "INTERNAL_ERROR", 31: "FAILSAFE_DEADRECKON",
}


def error_subsystem_name(subsystem: int) -> str:
    """Name of ERR.Subsys ``subsystem`` (``"SUBSYS(N)"`` when unknown)."""
    return ERROR_SUBSYSTEMS.get(int(subsystem), f"SUBSYS({int(subsystem)})")


ERR_FLIGHT_MODE = 10
ERR_GPS = 11
ERR_CRASH_CHECK = 12
ERR_EKFCHECK = 16
ERR_FAILSAFE_EKFINAV = 17
ERR_BARO = 18
ERR_EKF_PRIMARY = 24
ERR_THRUST_LOSS_CHECK = 25

#: ERR subsystems that are failsafes (ECode 1 = occurred, 0 = resolved).
FAILSAFE_SUBSYSTEMS = frozenset({5, 6, 7, 8, 9, 17, 20, 23, 26, 27, 29, 31})
#: ERR subsystems about the state estimate (EKF variance check, EKF lane / primary change).
EKF_SUBSYSTEMS = frozenset({ERR_EKFCHECK, ERR_EKF_PRIMARY})

#: ERR.ECode meanings shared by every subsystem (``LogErrorCode`` in ``AP_Logger.h``).
ERROR_CODES: dict[int, str] = {0: "ERROR_RESOLVED", 1: "FAILED_TO_INITIALISE", 4: "UNHEALTHY"}

#: ERR.ECode meanings of one subsystem, where ``LogErrorCode`` gives it its own (the enum
#: reuses numbers per subsystem).
SUBSYSTEM_ERROR_CODES: dict[int, dict[int, str]] = {
    1: {1: "MAIN_INS_DELAY"},
    2: {2: "RADIO_LATE_FRAME"},
    **{sub: {0: "FAILSAFE_RESOLVED", 1: "FAILSAFE_OCCURRED"} for sub in FAILSAFE_SUBSYSTEMS},
    11: {0: "ERROR_RESOLVED", 2: "GPS_GLITCH"},
    12: {1: "CRASH_CHECK_CRASH", 2: "CRASH_CHECK_LOSS_OF_CONTROL"},
    13: {2: "FLIP_ABANDONED"},
    15: {2: "PARACHUTE_TOO_LOW", 3: "PARACHUTE_LANDED"},
    16: {0: "EKFCHECK_VARIANCE_CLEARED", 2: "EKFCHECK_BAD_VARIANCE"},
    18: {2: "BARO_GLITCH", 3: "BAD_DEPTH"},
    21: {2: "MISSING_TERRAIN_DATA"},
    22: {2: "FAILED_TO_SET_DESTINATION", 3: "RESTARTED_RTL", 4: "FAILED_CIRCLE_INIT",
         5: "DEST_OUTSIDE_FENCE", 6: "RTL_MISSING_RNGFND"},
    25: {0: "FAILSAFE_RESOLVED", 1: "FAILSAFE_OCCURRED"},
    30: {1: "INTERNAL_ERRORS_DETECTED"},
}


def error_code_name(subsystem: int, code: int) -> str:
    """Name of ERR.ECode ``code`` of subsystem ``subsystem``.

    FLIGHT_MODE errors carry the refused mode number as the code (``"MODE_REFUSED(LAND)"``),
    EKF_PRIMARY the new primary core (``"PRIMARY_CORE(1)"``); unknown codes give ``"CODE(N)"``.
    """
    subsystem, code = int(subsystem), int(code)
    if subsystem == ERR_FLIGHT_MODE:
        return f"MODE_REFUSED({mode_name('copter', code)})"
    if subsystem == ERR_EKF_PRIMARY:
        return f"PRIMARY_CORE({code})"
    own = SUBSYSTEM_ERROR_CODES.get(subsystem, {})
    return own.get(code, ERROR_CODES.get(code, f"CODE({code})"))


def error_description(subsystem: int, code: int) -> str:
    """``"SUBSYSTEM: CODE"`` for an ERR record, e.g. ``"CRASH_CHECK: CRASH_CHECK_CRASH"``."""
    return f"{error_subsystem_name(subsystem)}: {error_code_name(subsystem, code)}"


# --------------------------------------------------------------------------- ARM methods
ARM_METHODS: dict[int, str] = {
    0: "RUDDER", 1: "MAVLINK", 2: "AUXSWITCH", 3: "MOTORTEST", 4: "SCRIPTING", 5: "TERMINATION",
    6: "CPUFAILSAFE", 7: "BATTERYFAILSAFE", 8: "SOLOPAUSEWHENLANDED", 9: "AFS",
    10: "ADSBCOLLISIONACTION", 11: "PARACHUTE_RELEASE", 12: "CRASH", 13: "LANDED",
    14: "MISSIONEXIT", 15: "FENCEBREACH", 16: "RADIOFAILSAFE", 17: "DISARMDELAY",
    18: "GCSFAILSAFE", 19: "TERRRAINFAILSAFE", 20: "FAILSAFE_ACTION_TERMINATE",
    21: "TERRAINFAILSAFE", 22: "MOTORDETECTDONE", 23: "BADFLOWOFHOLD", 24: "EKFFAILSAFE",
    25: "GCS_FAILSAFE_SURFACEFAILED", 26: "GCS_FAILSAFE_HOLDFAILED", 27: "TAKEOFFTIMEOUT",
    28: "AUTOLANDED", 29: "PILOT_INPUT_FAILSAFE", 30: "TOYMODELANDTHROTTLE",
    31: "TOYMODELANDFORCE", 32: "LANDING", 33: "DEADRECKON_FAILSAFE", 34: "BLACKBOX", 35: "DDS",
    36: "AUTO_ARM_ONCE", 37: "TURTLE_MODE", 38: "TOYMODE", 100: "UNKNOWN",
}


ARM_METHOD_CRASH = 12
ARM_METHOD_LANDED = 13
ARM_METHOD_DISARMDELAY = 17


def arm_method_name(method: int | None) -> str | None:
    """Name of ARM.Method (``None`` for ``None``; ``"METHOD(N)"`` when unknown)."""
    if method is None:
        return None
    return ARM_METHODS.get(int(method), f"METHOD({int(method)})")


# --------------------------------------------------------------------------- vehicles
#: VER.BU (APM_BUILD_DIRECTORY) -> vehicle
BUILD_VEHICLES: dict[int, str] = {
    1: "rover", 2: "copter", 3: "plane", 4: "tracker", 7: "sub", 9: "periph", 12: "blimp",
    13: "copter",  # traditional helicopter build of ArduCopter
}

#: MAVLink MAV_TYPE (HEARTBEAT.type) -> vehicle (the firmware family: a helicopter flies
#: ArduCopter, a boat ArduRover)
MAV_TYPE_VEHICLES: dict[int, str] = {
    1: "plane", 2: "copter", 3: "copter", 4: "copter", 5: "tracker", 7: "blimp", 10: "rover",
    11: "rover", 12: "sub", 13: "copter", 14: "copter", 15: "copter", 19: "plane", 20: "plane",
    21: "plane", 22: "plane", 23: "plane", 24: "plane", 25: "plane", 29: "copter", 35: "copter",
}

#: Parameters only ArduCopter's helicopter motors (AP_MotorsHeli) have: swashplate, collective and
#: rotor speed control (3.0 to 4.x spellings).
HELI_PARAMETERS: tuple[str, ...] = ("H_SWASH_TYPE", "H_SW_TYPE", "H_COL_MIN", "H_COL_MAX", "H_RSC_MODE",
                                     "H_SV1_POS", "H_TAIL_TYPE")
#: FRAME_CLASS of the helicopter frames (AP_Motors_Class::motor_frame_class)
HELI_FRAME_CLASSES: dict[int, str] = {6: "helicopter", 11: "dual helicopter", 13: "helicopter quad"}
#: VER.BU of the traditional-helicopter build, MAV_TYPE_HELICOPTER
HELI_BUILD, HELI_MAV_TYPE = 13, 4


def heli_evidence(params: Mapping[str, Any], *, build: int | None = None,
                  mav_type: int | None = None) -> str | None:
    """Why a log is a traditional (collective-pitch) helicopter, or ``None``.

    ArduCopter flies helicopters with the same modes and attitude loops as multirotors, so a
    heli log reads like a copter log (``Firmware.vehicle`` is ``"copter"``); but its
    ``CTUN.ThrOut`` is the collective, not the motor throttle, its outputs drive swashplate
    servos, and lift comes from a governed rotor. The evidence, first found: ``VER.BU`` 13,
    ``HEARTBEAT.type`` 4, a helicopter ``FRAME_CLASS``, or any of :data:`HELI_PARAMETERS`.
    """
    if build is not None and int(build) == HELI_BUILD:
        return f"VER.BU {HELI_BUILD} (the traditional-helicopter build)"
    if mav_type is not None and int(mav_type) == HELI_MAV_TYPE:
        return f"HEARTBEAT type {HELI_MAV_TYPE} (MAV_TYPE_HELICOPTER)"
    fc = params.get("FRAME_CLASS")
    if fc is not None and fc == fc and int(fc) in HELI_FRAME_CLASSES:
        return f"FRAME_CLASS {int(fc)} ({HELI_FRAME_CLASSES[int(fc)]})"
    found = [name for name in HELI_PARAMETERS if name in params]
    if found:
        return f"helicopter parameters {', '.join(found[:3])}"
    return None


#: MAVLink FIRMWARE_VERSION_TYPE (VER.FWT) -> release type
FIRMWARE_TYPES: dict[int, str] = {0: "dev", 64: "alpha", 128: "beta", 192: "rc", 255: "official"}

# Case-sensitive, like pymavlink: "Rover" before "Copter" so "APMrover2" needs its own entry.
_TEXT_VEHICLES: tuple[tuple[str, str], ...] = (
    ("AntennaTracker", "tracker"), ("Rover", "rover"), ("APMrover", "rover"), ("Plane", "plane"),
    ("Copter", "copter"), ("ArduSub", "sub"), ("Blimp", "blimp"),
)


def vehicle_from(*, build: int | None = None, text: str | None = None,
                 mav_type: int | None = None) -> str:
    """Vehicle name from VER.BU (``build``), a firmware MSG/STATUSTEXT (``text``) or
    HEARTBEAT.type (``mav_type``), first match in that order; ``"unknown"`` otherwise.

    The names are firmware families, as in :class:`~flightlog.log.Firmware`: a
    traditional-helicopter build (BU 13, MAV_TYPE 4) is ``"copter"``, a boat (MAV_TYPE 11)
    ``"rover"``.
    """
    if build is not None and int(build) in BUILD_VEHICLES:
        return BUILD_VEHICLES[int(build)]
    if text:
        found = _vehicle_in_text(text)
        if found:
            return found
    if mav_type is not None and int(mav_type) in MAV_TYPE_VEHICLES:
        return MAV_TYPE_VEHICLES[int(mav_type)]
    return "unknown"


def _vehicle_in_text(text: str) -> str | None:
    for needle, vehicle in _TEXT_VEHICLES:
        if needle in text:
            return vehicle
    return None


# --------------------------------------------------------------------------- firmware
# "ArduCopter V4.6.0-dev (b4a97eca)", "APM:Copter V3.3-dev (ae3192b8)",
# "ArduPlane V3.1.2beta1 (834f90e8)", "ArduRover v2.46beta2 (d01fa3bf)", "APMrover2 v2.45"
_FIRMWARE_RE = re.compile(
    r"(?P<name>(?:Ardu|APM:)?(?:Copter|Plane|Rover|Sub|Tracker|Blimp)\w*|APMrover2|AntennaTracker)"
    r"\s+[Vv](?P<major>\d+)\.(?P<minor>\d+)(?:\.(?P<patch>\d+))?"
    r"(?P<suffix>[-\w.]*)"
    r"(?:\s*\((?P<hash>[0-9a-fA-F]{6,40})\))?"
)


def parse_firmware(source: str | Mapping[str, Any] | None) -> Firmware | None:
    """Firmware from a version string or a VER record.

    Parameters
    ----------
    source : str or mapping
        A MSG / STATUSTEXT text such as ``"ArduCopter V4.6.0-dev (b4a97eca)"``, or a VER
        record (a dict or a pandas row with ``Maj, Min, Pat, FWT, GH, FWS, BU``).

    Returns
    -------
    Firmware or None
        ``None`` when the text is no firmware banner.
    """
    if source is None:
        return None
    if isinstance(source, str):
        return _firmware_from_text(source)
    return firmware_from_ver(source)


def _firmware_from_text(text: str) -> Firmware | None:
    match = _FIRMWARE_RE.search(text)
    if match is None:
        return None
    major, minor = int(match["major"]), int(match["minor"])
    patch = int(match["patch"]) if match["patch"] is not None else None
    version = f"{major}.{minor}" + (f".{patch}" if patch is not None else "")
    suffix = match["suffix"].lstrip("-.")
    release = suffix.lower() if suffix else "official"
    string = text[match.start():match.end()].strip()
    return Firmware(
        string=string,
        vehicle=_vehicle_in_text(match["name"]) or "unknown",
        version=version,
        major=major,
        minor=minor,
        patch=patch,
        release_type=release,
        git_hash=(match["hash"] or "").lower(),
    )


def firmware_from_ver(ver: Mapping[str, Any]) -> Firmware | None:
    """Firmware from one VER record (``Maj, Min, Pat, FWT, GH, FWS, BU``; missing keys allowed).

    The numbers come from Maj/Min/Pat, the release type from FWT, the git hash from GH (as
    8 hex digits) and the vehicle from BU, falling back to the FWS string for each.
    """
    def get(key: str) -> Any:
        try:
            value = ver[key]
        except (KeyError, IndexError):
            return None
        return value

    fws = get("FWS")
    fws = str(fws).strip() if fws is not None else ""
    from_text = _firmware_from_text(fws) if fws else None
    major, minor, patch = get("Maj"), get("Min"), get("Pat")
    if major is None or minor is None:
        return from_text
    major, minor = int(major), int(minor)
    patch = int(patch) if patch is not None else None
    fwt = get("FWT")
    release = from_text.release_type if from_text else ""
    if fwt is not None and int(fwt) in FIRMWARE_TYPES:
        kind = FIRMWARE_TYPES[int(fwt)]
        # FWT says "rc"/"beta" without the number; the string may say "rc2".
        if not (from_text and from_text.release_type.startswith(kind)):
            release = kind
    gh = get("GH")
    git_hash = f"{int(gh):08x}" if gh is not None else (from_text.git_hash if from_text else "")
    build = get("BU")
    vehicle = vehicle_from(build=int(build) if build is not None else None, text=fws)
    version = f"{major}.{minor}" + (f".{patch}" if patch is not None else "")
    return Firmware(
        string=fws or f"{vehicle} V{version}",
        vehicle=vehicle,
        version=version,
        major=major,
        minor=minor,
        patch=patch,
        release_type=release,
        git_hash=git_hash,
    )


# --------------------------------------------------------------------------- vehicle limits
def angle_max_deg(params: Mapping[str, float]) -> tuple[float, str]:
    """The vehicle's lean-angle limit (deg) and where it came from.

    ``ATC_ANGLE_MAX`` (degrees, 4.6+) or ``ANGLE_MAX`` (centidegrees, earlier); ArduCopter's
    default of 45 deg when neither is logged.
    """
    value = params.get("ATC_ANGLE_MAX")
    if value is not None and 5.0 <= float(value) <= 90.0:
        return float(value), "ATC_ANGLE_MAX"
    value = params.get("ANGLE_MAX")
    if value is not None and 500.0 <= float(value) <= 9000.0:
        return float(value) / 100.0, "ANGLE_MAX"
    return 45.0, "default (ANGLE_MAX not logged)"


def hover_throttle(params: Mapping[str, float]) -> tuple[float | None, str]:
    """The hover throttle (0..1) and its parameter: ``MOT_THST_HOVER`` (3.4+, learned) or
    ``THR_MID`` (3.0-3.3, 0..1000); ``None`` when neither is usable."""
    value = params.get("MOT_THST_HOVER")
    if value is not None and 0.05 <= float(value) <= 0.95:
        return float(value), "MOT_THST_HOVER"
    value = params.get("THR_MID")
    if value is not None and 50.0 <= float(value) <= 950.0:
        return float(value) / 1000.0, "THR_MID"
    return None, ""


def motor_pwm_range(params: Mapping[str, float]) -> tuple[float, float, str]:
    """(min, max) motor PWM in microseconds and its source: ``MOT_PWM_MIN/MAX`` when set (3.4+;
    0 means "use the throttle channel's range"), else ``RC3_MIN/RC3_MAX``, else 1000-2000."""
    lo, hi = params.get("MOT_PWM_MIN"), params.get("MOT_PWM_MAX")
    if lo and hi and 500.0 <= lo < hi <= 2500.0:
        return float(lo), float(hi), "MOT_PWM_MIN/MAX"
    lo, hi = params.get("RC3_MIN"), params.get("RC3_MAX")
    if lo and hi and 500.0 <= lo < hi <= 2500.0:
        return float(lo), float(hi), "RC3_MIN/RC3_MAX"
    return 1000.0, 2000.0, "default 1000-2000 us"


def spin_max(params: Mapping[str, float]) -> float:
    """``MOT_SPIN_MAX``: the fraction of the PWM range at full thrust.

    The parameter came with the 3.4 motors library (with MOT_SPIN_MIN and MOT_THST_EXPO; default
    0.95). Logs of older firmware, whose parameter dump has none of them, drive the motors up to the
    top of the throttle channel's range (RC3_MAX): 1.0.
    """
    value = params.get("MOT_SPIN_MAX")
    if value is not None and 0.5 <= float(value) <= 1.0:
        return float(value)
    if params and not any(name in params for name in ("MOT_SPIN_MIN", "MOT_THST_EXPO", "MOT_SPIN_MAX")):
        return 1.0
    return 0.95


# --------------------------------------------------------------------------- units per generation
@dataclass(frozen=True)
class GenerationUnit:
    """The unit of some columns in one range of firmware versions, for logs without FMTU/MULT.

    Attributes
    ----------
    message : str
    columns : tuple of str
    unit : str
        The unit after multiplying by ``scale``.
    scale : float
        Multiplies the value as read (format-character scaling already applied, as pymavlink
        does) into ``unit``.
    first, last : tuple of int or None
        Inclusive (major, minor) range of firmware versions; None = open.
    source : str
        How the unit is known.
    """

    message: str
    columns: tuple[str, ...]
    unit: str
    scale: float
    first: tuple[int, int] | None
    last: tuple[int, int] | None
    source: str

    def applies(self, version: tuple[int, int] | None) -> bool:
        if version is None:
            return self.first is None and self.last is None
        return (self.first is None or version >= self.first) and (self.last is None or version <= self.last)


_RATE_ANGULAR = ("RDes", "R", "PDes", "P", "YDes", "Y", "RllDes", "Rll", "PitDes", "Pit", "YawDes", "Yaw")
_NTUN_POS = ("DPosX", "DPosY", "PosX", "PosY", "PErX", "PErY")
_NTUN_VEL = ("DVelX", "DVelY", "VelX", "VelY")

#: Units of columns in logs that carry no FMTU/MULT (Copter before 3.6), per generation. Each
#: row says how it is known: ArduCopter's Log.cpp / LogStructure.h of that generation, or a
#: comparison against a column of known unit in a real log.
GENERATION_UNITS: tuple[GenerationUnit, ...] = (
    GenerationUnit("RATE", _RATE_ANGULAR, "deg/s", 0.01, None, (3, 3),
                   "3.3 Log_Write_Rate logs centidegrees/s: dronekitla log171 (3.3-dev) RATE.R p95 3150 "
                   "against IMU.GyrX p95 42 deg/s; erlerobot 83 RATE.Rll p95 12864 against 127 deg/s"),
    GenerationUnit("RATE", _RATE_ANGULAR, "deg/s", 1.0, (3, 4), None,
                   "3.4+ logs degrees/s: Erle-Brain3 (3.4-rc2) RATE.R p95 57.8 against IMU.GyrX 57.8 deg/s"),
    GenerationUnit("RATE", ("ADes", "A"), "m/s/s", 0.01, None, None,
                   "vertical acceleration in cm/s/s (FMTU multiplier B from 3.6)"),
    GenerationUnit("CTUN", ("DCRt", "CRt", "DCRate", "CRate"), "m/s", 0.01, None, None,
                   "int16 climb rates in cm/s (FMTU multiplier B from 3.6)"),
    GenerationUnit("CTUN", ("ThrIn", "ThrOut"), "1", 0.001, None, (3, 3), "throttle 0..1000 up to 3.3"),
    GenerationUnit("CTUN", ("ThI", "ThO", "ThH"), "1", 1.0, (3, 4), None, "throttle 0..1 from 3.4"),
    GenerationUnit("CTUN", ("DAlt", "Alt", "BarAlt", "BAlt", "SAlt", "DSAlt", "TAlt"), "m", 1.0, (3, 2), None,
                   "float metres (BarAlt/BAlt 'e' already scaled to m)"),
    GenerationUnit("CTUN", ("BarAlt",), "m", 1.0, None, (3, 1), "3.1 'e' baro altitude, scaled to m"),
    GenerationUnit("NTUN", _NTUN_POS, "m", 0.01, None, (3, 5), "3.1-3.5 NTUN positions in cm"),
    GenerationUnit("NTUN", _NTUN_VEL, "m/s", 0.01, None, (3, 5), "3.1-3.5 NTUN velocities in cm/s"),
    GenerationUnit("NTUN", ("DAccX", "DAccY", "DAcX", "DAcY"), "m/s/s", 0.01, None, (3, 5),
                   "3.1-3.5 NTUN accelerations in cm/s/s"),
    GenerationUnit("NTUN", ("DRol", "DPit"), "deg", 1.0, None, (3, 1),
                   "3.1 navigation roll/pitch ('e' centidegrees, scaled to deg)"),
    GenerationUnit("ATT", ("DesRoll", "Roll", "DesPitch", "Pitch", "DesYaw", "Yaw", "RollIn", "PitchIn",
                           "YawIn", "NavYaw"), "deg", 1.0, None, None,
                   "'c'/'C' centidegrees, scaled to deg by the format character"),
    GenerationUnit("PSC", ("TPX", "TPY", "PX", "PY"), "m", 0.01, (3, 6), (4, 0), "3.6-4.0 PSC in cm"),
    GenerationUnit("PSC", ("TVX", "TVY", "VX", "VY"), "m/s", 0.01, (3, 6), (4, 0), "3.6-4.0 PSC in cm/s"),
    GenerationUnit("PSC", ("TPX", "TPY", "PX", "PY"), "m", 1.0, (4, 1), None, "4.1-dev PSC in metres (Sept 2020)"),
    GenerationUnit("PSC", ("TVX", "TVY", "VX", "VY"), "m/s", 1.0, (4, 1), None, "4.1-dev PSC in m/s"),
    GenerationUnit("GPS", ("Alt", "RelAlt"), "m", 1.0, None, None, "'e' centimetres, scaled to m"),
    GenerationUnit("GPS", ("Spd", "VZ"), "m/s", 1.0, None, None, "m/s"),
    GenerationUnit("BARO", ("Alt",), "m", 1.0, None, None, "float metres"),
    GenerationUnit("IMU", ("GyrX", "GyrY", "GyrZ"), "rad/s", 1.0, None, None, "rad/s"),
    GenerationUnit("IMU", ("AccX", "AccY", "AccZ"), "m/s/s", 1.0, None, None, "m/s/s"),
)


def generation_unit(version: tuple[int, int] | None, message: str, column: str) -> GenerationUnit | None:
    """The :data:`GENERATION_UNITS` row for ``message.column`` in firmware ``(major, minor)``;
    ``None`` when the table does not know (or the version is unknown and the unit depends on it)."""
    for row in GENERATION_UNITS:
        if row.message == message and column in row.columns and row.applies(version):
            return row
    return None


def log_heli_evidence(log: Any) -> str | None:
    """Why the :class:`~flightlog.log.FlightLog` ``log`` is a traditional helicopter
    (:func:`heli_evidence` on its parameters, ``VER.BU`` and the autopilot's ``HEARTBEAT.type``), or
    ``None`` for a multirotor or another vehicle. Reads the log's tables only (no pandas)."""
    if log.vehicle not in ("copter", "unknown"):
        return None

    def first(name: str, column: str) -> int | None:
        table = log.table(name)
        if table is None or column not in table.columns or not len(table):
            return None
        try:
            values = [v for v in table.numbers(column).tolist() if v == v]
        except (TypeError, ValueError):
            return None
        return int(values[0]) if values else None

    return heli_evidence(log.params, build=first("VER", "BU"), mav_type=first("HEARTBEAT", "type"))


#: what a multirotor analysis cannot say about a traditional helicopter
HELI_SCOPE = ("traditional helicopter ({why}): the multirotor results do not apply: CTUN.ThrOut is the "
              "collective, not a motor throttle, so lift, hover-throttle and saturation read from it mean "
              "nothing, the outputs drive swashplate servos, not motors, and the replay's plant is a "
              "multirotor; the attitude and height tracking errors are the helicopter's own")


def int_setting(params, name: str, default: int = 0) -> int:
    """An integer setting (a bitmask, an enable) from ``params``; ``default`` when absent, not a
    number or not finite (a damaged PARM row must not stop the analysis)."""
    try:
        value = float(params.get(name, default))
    except (TypeError, ValueError):
        return default
    return int(value) if math.isfinite(value) else default


def non_finite_params(params) -> list[str]:
    """Names (sorted) of the parameters whose value is NaN or infinite. ArduPilot computes with
    such a value wherever it reads it (e.g. COMPASS_MOT_* at NaN zero the compass whenever the
    throttle is up, and the attitude estimate drifts), so a log that has one says so."""
    out = []
    for name, value in params.items():
        try:
            if not math.isfinite(float(value)):
                out.append(name)
        except (TypeError, ValueError):
            out.append(name)
    return sorted(out)


def non_finite_params_note(names) -> str:
    """One line naming NaN / infinite parameters (:func:`non_finite_params`), or ''."""
    names = list(names)
    if not names:
        return ""
    shown = ", ".join(names[:8]) + (f" and {len(names) - 8} more" if len(names) > 8 else "")
    return f"{len(names)} not a number: {shown} (the firmware computes with NaN wherever it reads them)"
