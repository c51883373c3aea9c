"""ArduPilot tables and version parsing."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

from flightlog import ardupilot
from flightlog.log import Firmware


@pytest.mark.parametrize("vehicle, theirs", [
    ("copter", mavutil.mode_mapping_acm),
    ("plane", mavutil.mode_mapping_apm),
    ("rover", mavutil.mode_mapping_rover),
    ("sub", mavutil.mode_mapping_sub),
    ("tracker", mavutil.mode_mapping_tracker),
])
def test_mode_names_agree_with_pymavlink(vehicle, theirs):
    for number, name in theirs.items():
        assert ardupilot.mode_name(vehicle, number) == name, (vehicle, number)


def test_mode_name_edge_cases():
    assert ardupilot.mode_name("copter", 13) == "SPORT"
    assert ardupilot.mode_name("plane", 13) == "TAKEOFF"
    assert ardupilot.mode_name("heli", 9) == "LAND"
    assert ardupilot.mode_name("unknown", 5) == "LOITER"  # Copter table, like pymavlink for .bin
    assert ardupilot.mode_name("copter", 99) == "Mode(99)"
    assert ardupilot.mode_name("copter", None) == "UNKNOWN"
    assert ardupilot.mode_number("copter", "alt_hold") == 2
    assert ardupilot.mode_number("rover", "HOLD") == 4
    assert ardupilot.mode_number("copter", "NOPE") is None


def test_event_reason_error_and_method_names():
    assert ardupilot.event_name(10) == "ARMED"
    assert ardupilot.event_name(11) == "DISARMED"
    assert ardupilot.event_name(18) == "LAND_COMPLETE"
    assert ardupilot.event_name(28) == "NOT_LANDED"
    assert ardupilot.event_name(62) == "EKF_YAW_RESET"
    assert ardupilot.event_name(250) == "EVENT(250)"
    assert ardupilot.mode_reason_name(2) == "GCS_COMMAND"
    assert ardupilot.mode_reason_name(None) is None
    assert ardupilot.error_subsystem_name(10) == "FLIGHT_MODE"
    assert ardupilot.error_subsystem_name(12) == "CRASH_CHECK"
    assert ardupilot.arm_method_name(13) == "LANDED"
    assert ardupilot.arm_method_name(17) == "DISARMDELAY"


@pytest.mark.parametrize("text, expected", [
    ("ArduCopter V4.6.0-dev (b4a97eca)",
     Firmware("ArduCopter V4.6.0-dev (b4a97eca)", "copter", "4.6.0", 4, 6, 0, "dev", "b4a97eca")),
    ("APM:Copter V3.3-dev (ae3192b8)",
     Firmware("APM:Copter V3.3-dev (ae3192b8)", "copter", "3.3", 3, 3, None, "dev", "ae3192b8")),
    ("ArduPlane V3.1.2beta1 (834f90e8)",
     Firmware("ArduPlane V3.1.2beta1 (834f90e8)", "plane", "3.1.2", 3, 1, 2, "beta1", "834f90e8")),
    ("ArduRover v2.46beta2 (d01fa3bf)",
     Firmware("ArduRover v2.46beta2 (d01fa3bf)", "rover", "2.46", 2, 46, None, "beta2", "d01fa3bf")),
    ("ArduCopter V3.2.1-rc1 (0c3f43b2)",
     Firmware("ArduCopter V3.2.1-rc1 (0c3f43b2)", "copter", "3.2.1", 3, 2, 1, "rc1", "0c3f43b2")),
    ("ArduCopter V4.5.7 (2a3dc4b7)",
     Firmware("ArduCopter V4.5.7 (2a3dc4b7)", "copter", "4.5.7", 4, 5, 7, "official", "2a3dc4b7")),
    ("ArduSub V4.1.0", Firmware("ArduSub V4.1.0", "sub", "4.1.0", 4, 1, 0, "official", "")),
])
def test_parse_firmware_strings(text, expected):
    assert ardupilot.parse_firmware(text) == expected


@pytest.mark.parametrize("text", ["Frame: QUAD/X", "PreArm: Compass not calibrated", "", "V4.5.7"])
def test_non_banners_are_not_firmware(text):
    assert ardupilot.parse_firmware(text) is None


def test_parse_firmware_from_ver_record():
    ver = {"Maj": 4, "Min": 6, "Pat": 0, "FWT": 0, "GH": 3031006922, "FWS": "ArduCopter V4.6.0-dev (b4a97eca)",
           "BU": 2}
    fw = ardupilot.parse_firmware(ver)
    assert fw == Firmware("ArduCopter V4.6.0-dev (b4a97eca)", "copter", "4.6.0", 4, 6, 0, "dev", "b4a97eca")
    official = ardupilot.firmware_from_ver({"Maj": 4, "Min": 5, "Pat": 7, "FWT": 255, "GH": 0x2A3DC4B7, "BU": 3})
    assert (official.vehicle, official.version, official.release_type, official.git_hash) == \
        ("plane", "4.5.7", "official", "2a3dc4b7")
    rc = ardupilot.firmware_from_ver({"Maj": 4, "Min": 6, "Pat": 0, "FWT": 192, "FWS": "ArduCopter V4.6.0-rc2 (1)"})
    assert rc.release_type == "rc2"


@pytest.mark.parametrize("kwargs, vehicle", [
    ({"build": 2}, "copter"), ({"build": 3}, "plane"), ({"build": 1}, "rover"), ({"build": 7}, "sub"),
    ({"build": 13}, "copter"), ({"text": "APM:Copter V3.3-dev (ae3192b8)"}, "copter"),
    ({"text": "ArduPlane V3.1.2beta1"}, "plane"), ({"text": "APMrover2 v2.45"}, "rover"),
    ({"mav_type": 2}, "copter"), ({"mav_type": 13}, "copter"), ({"mav_type": 14}, "copter"),
    ({"mav_type": 4}, "copter"), ({"mav_type": 1}, "plane"), ({"mav_type": 10}, "rover"),
    ({"mav_type": 11}, "rover"), ({"mav_type": 12}, "sub"), ({"mav_type": 99}, "unknown"),
    ({"build": 2, "mav_type": 1}, "copter"), ({"text": "hello"}, "unknown"), ({}, "unknown"),
])
def test_vehicle_from(kwargs, vehicle):
    assert ardupilot.vehicle_from(**kwargs) == vehicle


def test_error_codes_named_per_subsystem():
    assert ardupilot.error_description(12, 1) == "CRASH_CHECK: CRASH_CHECK_CRASH"
    assert ardupilot.error_description(12, 2) == "CRASH_CHECK: CRASH_CHECK_LOSS_OF_CONTROL"
    assert ardupilot.error_description(16, 2) == "EKFCHECK: EKFCHECK_BAD_VARIANCE"
    assert ardupilot.error_description(16, 0) == "EKFCHECK: EKFCHECK_VARIANCE_CLEARED"
    assert ardupilot.error_description(6, 1) == "FAILSAFE_BATT: FAILSAFE_OCCURRED"
    assert ardupilot.error_description(11, 2) == "GPS: GPS_GLITCH"
    assert ardupilot.error_description(10, 9) == "FLIGHT_MODE: MODE_REFUSED(LAND)"
    assert ardupilot.error_description(24, 1) == "EKF_PRIMARY: PRIMARY_CORE(1)"
    assert ardupilot.error_description(3, 4) == "COMPASS: UNHEALTHY"
    assert ardupilot.error_description(99, 7) == "SUBSYS(99): CODE(7)"
    assert ardupilot.FAILSAFE_SUBSYSTEMS >= {5, 6, 8, 9, 17, 29}


def test_mode_sets_and_limits():
    assert ardupilot.COPTER_MODE_NUMBERS["LAND"] == 9 and ardupilot.COPTER_MODE_NUMBERS["ALT_HOLD"] == 2
    assert ardupilot.LOOP_MODES["attitude"] is None and 0 not in ardupilot.LOOP_MODES["z"]
    assert ardupilot.LAND_MODES <= ardupilot.LANDING_MODES and 6 in ardupilot.LANDING_MODES
    assert 1 in ardupilot.UNLIMITED_ATTITUDE_MODES and 0 not in ardupilot.UNLIMITED_ATTITUDE_MODES
    assert ardupilot.angle_max_deg({"ANGLE_MAX": 3000.0}) == (30.0, "ANGLE_MAX")
    assert ardupilot.angle_max_deg({"ATC_ANGLE_MAX": 35.0, "ANGLE_MAX": 4500.0}) == (35.0, "ATC_ANGLE_MAX")
    assert ardupilot.angle_max_deg({})[0] == 45.0
    assert ardupilot.hover_throttle({"MOT_THST_HOVER": 0.3}) == (0.3, "MOT_THST_HOVER")
    assert ardupilot.hover_throttle({"THR_MID": 500.0}) == (0.5, "THR_MID")
    assert ardupilot.motor_pwm_range({"MOT_PWM_MIN": 0.0, "MOT_PWM_MAX": 0.0, "RC3_MIN": 1100.0,
                                      "RC3_MAX": 1900.0})[:2] == (1100.0, 1900.0)


def test_units_per_generation_table():
    assert ardupilot.generation_unit((3, 3), "RATE", "R").scale == 0.01
    assert ardupilot.generation_unit((3, 3), "RATE", "Rll").scale == 0.01  # 3.3-dev column names
    assert ardupilot.generation_unit((3, 4), "RATE", "R").scale == 1.0
    assert ardupilot.generation_unit(None, "RATE", "R") is None  # depends on the version: not guessed
    assert ardupilot.generation_unit(None, "CTUN", "CRt").scale == 0.01  # the same in every generation
    assert ardupilot.generation_unit((3, 2), "CTUN", "ThrOut").scale == 0.001
    assert ardupilot.generation_unit((3, 2), "NTUN", "DPosX").unit == "m"
    assert all(row.source for row in ardupilot.GENERATION_UNITS)
