"""Scenarios, disturbances, simulated logs and replaying a simulated flight."""

from __future__ import annotations

import numpy as np
import pytest

import flightlog
from flightlog.evaluation.phases import segment
from flightlog.replay.disturbances import BoundedRandomTorque, DisturbanceContext, DisturbanceSet, GroundEffect, parse_spec
from flightlog.replay.sensors import IDEAL
from flightlog.replay.log_replay import replay_log
from flightlog.replay.mission import fly, truth_path, write_mission
from flightlog.replay.scenarios import PipeGeometry, outdoor_wind, penstock, scenario

PHASE_TOLERANCE_S = 3.0
EXPECTED_MESSAGES = ("ATT", "RATE", "PSCN", "PSCE", "PSCD", "CTUN", "RCOU", "MODE", "ARM", "EV", "PARM", "MSG", "VER")


@pytest.fixture(scope="module")
def penstock_mission():
    return fly(penstock(), "hybrid", seed=7)


@pytest.fixture(scope="module")
def penstock_bin(penstock_mission, tmp_path_factory):
    path = tmp_path_factory.mktemp("sim") / "penstock.bin"
    write_mission(penstock_mission, path)
    return path


# ------------------------------------------------------------------ disturbances

def test_disturbances_are_seeded_and_bounded():
    t = np.arange(0, 60.0, 0.01)
    torque = BoundedRandomTorque(bound_nm=(0.05, 0.04, 0.02))
    a = torque.sample(t, np.random.default_rng(5))
    b = torque.sample(t, np.random.default_rng(5))
    c = torque.sample(t, np.random.default_rng(6))
    np.testing.assert_array_equal(a.torque_nm, b.torque_nm)
    assert not np.array_equal(a.torque_nm, c.torque_nm)
    assert np.all(np.abs(a.torque_nm) <= [0.05, 0.04, 0.02])
    assert np.abs(a.torque_nm).max(axis=0)[0] > 0.02  # uses its range


def test_disturbance_spec_parses_and_rejects_nonsense():
    spec = parse_spec("chimney:6.5,torque:0.05,dryden:9@180,ground,recirc:0.5,walls")
    kinds = [m.kind for m in spec.members]
    assert kinds == ["chimney", "torque", "dryden", "ground", "recirc", "walls"]
    assert spec.members[4].pipe_coeff == 0.5
    assert spec.members[2].direction_from_deg == 180.0 and spec.members[1].bound_nm[0] == 0.05
    assert "ground_effect" in spec.plant_flags
    assert parse_spec("none").members == ()
    with pytest.raises(ValueError, match="unknown disturbance 'hurricane'"):
        parse_spec("hurricane:40")
    with pytest.raises(ValueError, match="not a number"):
        parse_spec("chimney:fast")
    assert isinstance(GroundEffect().describe(), dict)


# ------------------------------------------------------------------ scenarios

def test_penstock_geometry_rises_64_3_m_over_five_sections():
    pipe = PipeGeometry()
    names = [name for name, _ in pipe.sections]
    assert names == ["lower horizontal", "lower bend", "inclined straight", "upper bend", "upper horizontal"]
    end = pipe.invert_north_up(np.array([pipe.length_m]))[0]
    assert end[1] == pytest.approx(64.3, abs=1e-3)
    assert pipe.diameter_m == 12.4


def test_penstock_mission_timeline_and_truth(penstock_mission):
    truth = penstock_mission.truth
    phases = {p["name"]: p for p in truth["phases"]}
    assert list(phases) == ["takeoff", "flight", "land"]
    total = phases["land"]["end_s"] - truth["arm_s"]
    assert 1400 < total < 1550
    assert phases["land"]["end_s"] - phases["land"]["start_s"] > 200  # about 250 s of landing
    stages = {s["name"]: s for s in truth["scenario"]["stages"]}
    assert stages["system checks"]["end_s"] - truth["arm_s"] > 150  # the paper's ~200 s takeoff stage
    ref = penstock_mission.reference
    height = -ref.values[:, 2]
    assert height[int(150 / ref.dt_s)] == pytest.approx(8.0) and height[int(209 / ref.dt_s)] == pytest.approx(9.0)
    assert height.max() > 64.3  # up the penstock
    assert truth["disturbances"]["members"][0]["speed_mps"] == 6.5
    assert truth["seed"] == 7


def test_simulated_penstock_segments_back_to_its_truth(penstock_bin):
    log = flightlog.read(penstock_bin)
    truth = __import__("json").loads(truth_path(penstock_bin).read_text())
    flights = segment(log)
    assert len(flights) == 1
    found = {p.name: p for p in flights[0].phases}
    for phase in truth["phases"]:
        assert found[phase["name"]].start_s == pytest.approx(phase["start_s"], abs=PHASE_TOLERANCE_S)
        assert found[phase["name"]].end_s == pytest.approx(phase["end_s"], abs=PHASE_TOLERANCE_S)


def test_simulated_log_has_the_ardupilot_records(penstock_bin):
    log = flightlog.read(penstock_bin)
    for name in EXPECTED_MESSAGES:
        assert log.has(name), name
    assert "GPS" not in log.messages  # GPS-denied
    assert [e.id for e in log.events] == [10, 28, 18, 11]
    assert [m.name for m in log.modes] == ["LOITER", "GUIDED", "AUTO", "LAND"]
    assert log.firmware.version == "4.5.7" and "simulated by flightlog" in log.firmware.string
    assert any(t.text.startswith("Frame: QUAD/X") for t in log.texts)
    assert log.params["ATC_RAT_RLL_P"] == pytest.approx(0.135) and log.params["FRAME_CLASS"] == 1
    att = log.messages["ATT"]
    assert att["Yaw"].between(0, 360).all()
    psc = log.messages["PSCD"]
    ctun = log.messages["CTUN"]
    np.testing.assert_allclose(-psc["PD"].to_numpy(), ctun["Alt"].to_numpy(), atol=1e-4)  # NED vs up
    assert (psc["PD"] < -60).any()  # PSCD is down-positive: far up the pipe


def test_pymavlink_reads_every_listed_message(penstock_bin):
    mavutil = pytest.importorskip("pymavlink.mavutil")
    reader = mavutil.mavlink_connection(str(penstock_bin))
    seen: dict[str, int] = {}
    first_att = None
    while True:
        msg = reader.recv_msg()
        if msg is None:
            break
        kind = msg.get_type()
        seen[kind] = seen.get(kind, 0) + 1
        if kind == "ATT" and first_att is None:
            first_att = msg
    for name in EXPECTED_MESSAGES:
        assert seen.get(name, 0) > 0, name
    assert seen["ATT"] == len(flightlog.read(penstock_bin).messages["ATT"])
    assert hasattr(first_att, "DesRoll") and hasattr(first_att, "TimeUS")


def test_outdoor_wind_scenario_holds_position_in_force_5():
    mission = fly(outdoor_wind(300.0), "cascade-pid", seed=2)
    result = mission.result
    flying = result.armed & ~result.contact & (result.time_s > 60) & (result.time_s < 250)
    horizontal = np.hypot(result.state[flying, 0], result.state[flying, 1])
    assert horizontal.max() < 0.5
    assert np.degrees(np.abs(result.state[flying, 6:8])).max() > 2.0  # leaning into the wind
    assert mission.truth["disturbances"]["members"][0]["kind"] == "dryden"


def test_unknown_scenario_and_short_duration_are_usage_errors():
    with pytest.raises(ValueError, match="unknown scenario"):
        scenario("moon")
    with pytest.raises(ValueError, match="at least 180"):
        penstock(60.0)


# ------------------------------------------------------------------ replay of a simulated flight

@pytest.fixture(scope="module")
def clean_flight(tmp_path_factory):
    mission = fly(penstock(300.0, disturbances=DisturbanceSet(()), sensors=IDEAL), "hybrid", seed=1)
    path = tmp_path_factory.mktemp("clean") / "clean.bin"
    write_mission(mission, path)
    return flightlog.read(path)


def test_replaying_a_clean_simulated_flight_with_its_controller_reproduces_it(clean_flight):
    result = replay_log(clean_flight, mode="full", controllers=["hybrid"], spreads=False)
    assert result.mode == "full"
    fid = result.runs[0].fidelity
    # through the disturbance reconstructed from the 10 Hz log: what is left is what 10 Hz cannot resolve
    assert fid["x"]["rmse"] < 0.005 and fid["z"]["rmse"] < 0.03 and fid["y"]["rmse"] < 1e-6
    assert fid["pitch"]["rmse"] < 0.03 and fid["roll"]["rmse"] < 1e-6
    assert fid["pitch"]["n"] > 2000


def test_replay_swaps_controllers_and_documents_the_runs(clean_flight):
    result = replay_log(clean_flight, mode="attitude", controllers=["hybrid", "cascade-pid"], spreads=False)
    doc = result.to_dict()
    assert doc["schema"] == "flightlog.replay/2" and doc["mode"] == "attitude"
    assert [r["name"] for r in doc["runs"]] == ["recorded", "hybrid", "cascade_pid"]
    assert "fidelity" not in doc["runs"][0]
    for run in doc["runs"][1:]:
        assert run["fidelity"]["pitch"]["rmse"] < 1.0
        assert run["flights"][0]["phases"][1]["name"] == "flight"
    assert "x" not in doc["runs"][1]["fidelity"]  # attitude mode: no position


def test_simulated_log_records_its_vehicle_so_replays_rebuild_it(penstock_bin):
    from flightlog.replay.vehicle import preset, vehicle_from_params

    vehicle, notes = vehicle_from_params(flightlog.read(penstock_bin).params)
    original = preset("penstock-quad")
    assert notes == [] and vehicle.frame == original.frame
    for key in ("mass_kg", "arm_length_m", "thrust_coeff_n_s2", "torque_coeff_nm_s2", "rotor_speed_max_rad_s",
                "rotor_inertia_kg_m2", "drag_coeff_n_s_m"):
        assert getattr(vehicle, key) == pytest.approx(getattr(original, key), rel=1e-6), key
    np.testing.assert_allclose(vehicle.inertia_kg_m2, original.inertia_kg_m2, rtol=1e-6)


def test_every_disturbance_model_honours_the_interface():
    import inspect

    import flightlog.replay.disturbances as module
    from flightlog.replay.disturbances import Disturbance, DisturbanceSeries

    models = [cls for _, cls in inspect.getmembers(module, inspect.isclass)
              if cls.__module__ == module.__name__ and hasattr(cls, "kind") and hasattr(cls, "sample")]
    assert len(models) >= 6
    t = np.arange(0.0, 5.0, 0.01)
    for cls in models:
        model = cls()
        assert isinstance(model, Disturbance), cls
        out = model.sample(t, np.random.default_rng(0), DisturbanceContext())
        assert isinstance(out, DisturbanceSeries)
        assert out.wind_ned_mps.shape == (len(t), 3) and out.thrust_scale.shape == (len(t),)
        assert np.all(np.isfinite(out.packed()))
        assert model.describe()["kind"] == cls.kind


def test_missions_are_deterministic_per_seed():
    a = fly(penstock(200.0), "hybrid", seed=11).result.records
    b = fly(penstock(200.0), "hybrid", seed=11).result.records
    c = fly(penstock(200.0), "hybrid", seed=12).result.records
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
