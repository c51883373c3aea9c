"""The replay's frames: ArduPilot's motor layouts (AP_MotorsMatrix order, spin and angle) for
quad, hexa, octa and octaquad, the frame a log names (FRAME_CLASS / FRAME_TYPE, or a 3.x banner
or MOT format with FRAME as the orientation), and a known-truth octa flight that the replay
identifies as one and reproduces."""

from __future__ import annotations

import numpy as np
import pytest

import flightlog
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.replay.controllers.base import torque_per_unit_output
from flightlog.replay.disturbances import BoundedRandomTorque, DisturbanceSet, DrydenWind
from flightlog.replay.frames import FRAME_BANNERS
from flightlog.replay.identify import _frame
from flightlog.replay.log_replay import replay_log
from flightlog.replay.mission import fly
from flightlog.replay.mixer import mix
from flightlog.replay.plant import E_SIZE, E_THRUST_SCALE, S_SIZE, S_W0, PlantOptions, pack_plant, rotor_forces
from flightlog.replay.scenarios import outdoor_wind
from flightlog.replay.vehicle import AP_FRAME_IDS, FRAME_LAYOUTS, MAX_MOTORS, SIM_PARAMS, preset

MOTORS = {"quad": 4, "hexa": 6, "octa": 8, "octaquad": 8}


def _forces(vehicle, thrust_n, torque_nm):
    """Thrust (N) and body torques (N m) the plant's rotors make of a mixer command."""
    plant = pack_plant(vehicle, PlantOptions(ground=False))
    wcmd, work = np.zeros(MAX_MOTORS), np.zeros(2 * MAX_MOTORS)
    mix(thrust_n, *torque_nm, plant, wcmd, work)
    x, ext, out = np.zeros(S_SIZE), np.zeros(E_SIZE), np.zeros(5)
    ext[E_THRUST_SCALE] = 1.0
    x[S_W0:S_W0 + MAX_MOTORS] = wcmd
    rotor_forces(x, ext, plant, out)
    return out


@pytest.mark.parametrize("frame", sorted(FRAME_LAYOUTS))
def test_each_layout_mixes_thrust_and_torques_back_to_themselves(frame):
    """Hover thrust plus small torques on every axis through the mixer and the rotors: the same
    thrust and torques come out (the layout's allocation is a true inverse), and the motor count
    is the class's."""
    vehicle = preset("hexa-x").with_changes(frame=frame)
    assert vehicle.n_motors == MOTORS[frame.split("-")[0]] and frame in FRAME_BANNERS
    torque = 0.05 * torque_per_unit_output(vehicle) * np.array([1.0, -0.7, 0.4])
    out = _forces(vehicle, vehicle.weight_n, torque)
    assert out[0] == pytest.approx(vehicle.weight_n, rel=1e-9)
    assert out[1:4] == pytest.approx(torque, rel=1e-9, abs=1e-12)


def test_octa_x_layout_follows_ardupilot_motor_order():
    """AP_MotorsMatrix octa X: motor 1 front right at 22.5 deg spinning CW, motor 3 at 67.5 deg
    CCW; a positive (right-down) roll torque raises the left motors' thrust; the ArduPilot-scaled
    roll torque per unit output is 0.5 x max motor thrust x sum(y^2) / max|y|."""
    vehicle = preset("hexa-x").with_changes(frame="octa-x")
    x_m, y_m, spin = vehicle.motor_geometry()
    assert (x_m[0] > 0 and y_m[0] > 0 and spin[0] == -1) and spin[2] == 1
    assert np.degrees(np.arctan2(y_m[2], x_m[2])) == pytest.approx(67.5)
    motor_max = vehicle.thrust_coeff_n_s2 * vehicle.rotor_speed_max_rad_s ** 2
    arm = vehicle.arm_length_m
    expected = 0.5 * motor_max * arm * sum(np.sin(np.radians(a)) ** 2 for a, _ in FRAME_LAYOUTS["octa-x"]) / np.sin(
        np.radians(67.5))
    assert torque_per_unit_output(vehicle)[0] == pytest.approx(expected, rel=1e-12)
    plant = pack_plant(vehicle, PlantOptions(ground=False))
    wcmd = np.zeros(MAX_MOTORS)
    mix(vehicle.weight_n, 0.2, 0.0, 0.0, plant, wcmd, np.zeros(2 * MAX_MOTORS))
    assert np.all(wcmd[:8][y_m < 0] > wcmd[:8][y_m > 0].max())


@pytest.mark.parametrize("params, hint, frame", [
    ({"FRAME_CLASS": 3, "FRAME_TYPE": 1}, None, "octa-x"),
    ({"FRAME_CLASS": 2, "FRAME_TYPE": 0}, None, "hexa-plus"),
    ({"FRAME_CLASS": 4, "FRAME_TYPE": 1}, None, "octaquad-x"),
    ({"FRAME_CLASS": 1, "FRAME_TYPE": 3}, None, "quad-h"),
    ({"FRAME": 0}, (2, "frame HEXA (firmware banner)"), "hexa-plus"),
    ({"FRAME": 1}, (3, "MOT format with Mot1-Mot8"), "octa-x"),
    ({"FRAME": 1}, (1, "frame QUAD (firmware banner)"), "quad-x"),
])
def test_the_frame_comes_from_the_class_and_orientation_the_log_names(params, hint, frame):
    assert _frame(params, hint)[0] == frame


def test_an_unmodelled_or_unnamed_frame_is_said():
    frame, source, notes = _frame({"FRAME_CLASS": 5, "FRAME_TYPE": 10})
    assert frame == "quad-x" and source.startswith("prior") and "FRAME_CLASS=5, FRAME_TYPE=10 is not modelled" in notes[0]
    frame, _, notes = _frame({"FRAME": 1}, (None, "no FRAME_CLASS, frame banner or MOT format"))
    assert frame == "quad-x" and "names no frame class" in notes[0]


def test_a_nan_frame_class_is_said_and_not_read():
    """A damaged PARM (fuzz: a tlog's FRAME_CLASS NaN) falls back to what else the log names,
    with a note, instead of failing on int(NaN)."""
    frame, source, notes = _frame({"FRAME_CLASS": float("nan"), "FRAME": 1}, (3, "MOT format with Mot1-Mot8"))
    assert frame == "octa-x" and "MOT format" in source
    assert any("FRAME_CLASS is nan" in n for n in notes)


def test_a_known_truth_octa_flight_is_identified_as_one_and_reproduced(tmp_path):
    """An octa X flown by the as_flown controller through turbulence, logged at 50 Hz: the log
    carries FRAME_CLASS 3 / FRAME_TYPE 1; with its vehicle (FLOG_*) the self-replay reproduces it,
    and without it the identified plant is an octa X too."""
    vehicle = preset("hexa-x").with_changes(frame="octa-x", name="octa")
    disturbances = DisturbanceSet((BoundedRandomTorque(bound_nm=(0.05, 0.05, 0.01)), DrydenWind(mean_speed_mps=5.0)))
    mission = fly(outdoor_wind(180.0, vehicle=vehicle, disturbances=disturbances), "as_flown", seed=2,
                  log_rate_hz=50.0)
    assert AP_FRAME_IDS["octa-x"] == (3, 1)
    result = replay_log(mission.log(), mode="attitude", controllers=["as_flown"], spreads=False)
    assert result.vehicle.frame == "octa-x" and result.vehicle.n_motors == 8
    for axis in ("roll", "pitch", "yaw"):
        assert result.runs[0].fidelity[axis]["ratio"] < 0.05, (axis, result.runs[0].fidelity[axis])
    frames = dict(mission.frames)
    parm = frames["PARM"]
    frames["PARM"] = parm[~parm["Name"].isin(list(SIM_PARAMS))].reset_index(drop=True)
    write_dataflash(tmp_path / "octa.bin", frames)
    unknown = replay_log(flightlog.read(tmp_path / "octa.bin"), mode="attitude", controllers=["as_flown"],
                         spreads=False)
    assert unknown.identified.frame == "octa-x" and unknown.identified.frame_source == "FRAME_CLASS=3, FRAME_TYPE=1"
