"""ArduPilot semantics as module-level tables and pure functions.

Mode numbers per vehicle, ModeReason, EV event ids, ERR subsystems, ARM methods, firmware
version strings, and the vehicle type from a VER record, a MSG text or a MAVLink HEARTBEAT.
The tables follow ArduPilot's own enums (``mode.h``, ``ModeReason.h``, ``AP_Logger.h``
``LogEvent`` / ``LogErrorSubsystem``, ``AP_Arming::Method``); see LOGFORMAT.md sections 2-3.
Nothing here reads files: the functions map numbers and strings to names.
"""

from __future__ import annotations

import re
from typing import Any, Mapping

from flightlog.log import Firmware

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
EV_LAND_COMPLETE = 18
EV_NOT_LANDED = 28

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
