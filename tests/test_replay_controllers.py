"""Controllers: interface conformance, the backstepping Lyapunov property, adaptation, step responses."""

from __future__ import annotations

import importlib
import inspect
import math
import pkgutil

import numpy as np
import pytest

import flightlog.replay.controllers as controllers_pkg
from flightlog.replay.controllers.base import (
    MODE_ALTITUDE, MODE_ATTITUDE, MODE_IDLE, MODE_POSITION, O_DHAT, O_ROLL_D, O_SIZE, R_PD, R_PITCH,
    R_PN, R_ROLL, R_THROTTLE, R_YAW, ControlOutput, Controller, blank_reference, measurement_from_state,
)
from flightlog.replay.controllers.cascade_pid import CascadeGains, CascadePID
from flightlog.replay.controllers.hybrid_abs import HybridABS, HybridGains
from flightlog.replay.disturbances import ConstantTorque, DisturbanceSet
from flightlog.replay.plant import S_PD, S_PN, S_ROLL, S_ROLL_RATE, PlantOptions, initial_state
from flightlog.replay.simulate import constant_reference, simulate, simulate_python
from flightlog.replay.vehicle import preset

NO_GROUND = PlantOptions(ground=False)
VEHICLE = preset("penstock-quad")


def discover_controllers() -> list[type]:
    """Every class in flightlog.replay.controllers.* that declares a kernel (the Controller interface)."""
    found = []
    for info in pkgutil.iter_modules(controllers_pkg.__path__):
        module = importlib.import_module(f"flightlog.replay.controllers.{info.name}")
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if cls.__module__ == module.__name__ and hasattr(cls, "kernel_id") and hasattr(cls, "step"):
                found.append(cls)
    return found


CONTROLLERS = discover_controllers()


def hover_measurement(vehicle=VEHICLE, down_m=-5.0):
    return measurement_from_state(initial_state((0.0, 0.0, down_m), rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s))


def test_discovery_finds_both_controllers_with_unique_names_and_kernels():
    names = {cls.name for cls in CONTROLLERS}
    assert {"hybrid", "cascade_pid"} <= names
    assert len({cls.kernel_id for cls in CONTROLLERS}) == len(CONTROLLERS)
    assert len(names) == len(CONTROLLERS)


@pytest.mark.parametrize("cls", CONTROLLERS, ids=lambda c: c.name)
def test_controller_honours_the_interface(cls):
    ctrl = cls(VEHICLE)
    assert isinstance(ctrl, Controller)
    gains = ctrl.packed_gains()
    assert gains.dtype == np.float64 and gains.ndim == 1 and np.all(np.isfinite(gains))
    ref = blank_reference(MODE_POSITION)
    ref[R_PD] = -5.0
    out = ctrl.step(1.0 / 400, hover_measurement(), ref)
    assert isinstance(out, ControlOutput)
    assert out.values.shape == (O_SIZE,) and np.all(np.isfinite(out.values))
    # at hover on target, the thrust is the weight within 2 % and the torques are small
    assert out.thrust_n == pytest.approx(VEHICLE.weight_n, rel=0.02)
    assert np.all(np.abs(out.torque_nm) < 1e-6)
    # disarmed: nothing
    idle = ctrl.step(1.0 / 400, hover_measurement(), blank_reference(MODE_IDLE))
    assert idle.thrust_n == 0.0 and np.all(idle.torque_nm == 0.0)
    # reset really resets: the same inputs after reset give the first answer again
    ref[R_ROLL] = 0.1
    ref[R_PN] = 2.0
    ctrl.reset()
    first = ctrl.step(0.01, hover_measurement(), ref).values
    for _ in range(50):
        ctrl.step(0.01, hover_measurement(), ref)
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.step(0.01, hover_measurement(), ref).values, first)
    assert isinstance(ctrl.describe(), dict) and "gains" in ctrl.describe()


@pytest.mark.parametrize("cls", CONTROLLERS, ids=lambda c: c.name)
def test_compiled_loop_and_python_loop_give_the_same_numbers(cls):
    ref = blank_reference(MODE_POSITION)
    ref[R_PN], ref[R_PD], ref[R_YAW] = 1.0, -4.0, 0.3
    reference = constant_reference(1.5, ref)
    x0 = initial_state((0.0, 0.0, -3.0), rotor_speed_rad_s=VEHICLE.hover_rotor_speed_rad_s)
    dist = DisturbanceSet((ConstantTorque((0.1, -0.05, 0.02)),))
    args = dict(x0=x0, disturbances=dist, plant_options=NO_GROUND, record_every=5)
    fast = simulate(cls(VEHICLE), VEHICLE, reference, rng=np.random.default_rng(3), **args)
    slow = simulate_python(cls(VEHICLE), VEHICLE, reference, rng=np.random.default_rng(3), **args)
    np.testing.assert_allclose(fast.records, slow.records, rtol=0, atol=1e-9)
    assert np.ptp(fast.state[:, S_PN]) > 0.05  # something happened


class PythonHybrid:
    """A controller written in Python (no kernel): delegates each step to a HybridABS object."""

    name = "python_hybrid"
    kernel_id = None

    def __init__(self, vehicle):
        self._inner = HybridABS(vehicle)
        self.steps = 0

    def reset(self):
        self._inner.reset()
        self.steps = 0

    def step(self, dt_s, measurement, reference):
        self.steps += 1
        return self._inner.step(dt_s, measurement, reference)

    def describe(self):
        return {"controller": self.name, "gains": {}}


def test_a_python_controller_runs_through_simulate_with_the_same_loop():
    ref = blank_reference(MODE_POSITION)
    ref[R_PN], ref[R_PD] = 0.5, -4.0
    reference = constant_reference(1.0, ref)
    x0 = initial_state((0.0, 0.0, -3.0), rotor_speed_rad_s=VEHICLE.hover_rotor_speed_rad_s)
    python_ctrl = PythonHybrid(VEHICLE)
    slow = simulate(python_ctrl, VEHICLE, reference, x0=x0, plant_options=NO_GROUND, record_every=5)
    fast = simulate(HybridABS(VEHICLE), VEHICLE, reference, x0=x0, plant_options=NO_GROUND, record_every=5)
    assert python_ctrl.steps == len(reference.time_s)  # stepped from Python, once per step
    np.testing.assert_array_equal(slow.records, fast.records)
    assert slow.controller == "python_hybrid"


# ------------------------------------------------------------------ the backstepping law

def test_backstepping_lyapunov_derivative_is_negative_under_a_constant_disturbance():
    """Single axis q'' = tau / I + d with constant d: V' = -c1 e1^2 - c2 e2^2 <= 0 (DESIGN.md 6)."""
    gains = HybridGains()
    ctrl = HybridABS(VEHICLE, gains)
    inertia = VEHICLE.inertia_kg_m2[0]
    c1, c2, beta = gains.c1[0], gains.c2[0], gains.beta[0]
    d = 1.5  # rad/s^2
    q_cmd = 0.2
    ref = blank_reference(MODE_ATTITUDE)
    ref[R_ROLL] = q_cmd
    ref[R_THROTTLE] = VEHICLE.hover_throttle
    dt = 1e-4
    q, dq = 0.0, 0.0
    dhat = 0.0
    v_values, v_dot, bound = [], [], []
    for _ in range(40000):  # 4 s
        state = initial_state(rotor_speed_rad_s=0.0)
        state[S_ROLL], state[S_ROLL_RATE] = q, dq
        out = ctrl.step(dt, measurement_from_state(state), ref).values
        qd = out[O_ROLL_D]
        qd_dot = ctrl.memory[3]
        assert abs(qd - q_cmd) < 1e-12 and abs(qd_dot) < 1e-12  # constant setpoint: filter at rest
        tau = out[1]
        e1 = qd - q
        e2 = dq - (c1 * e1 + qd_dot)
        ddq = tau / inertia + d
        e1_dot = qd_dot - dq
        e2_dot = ddq - c1 * (qd_dot - dq)
        dhat_dot = beta * e2
        v_values.append(0.5 * e1 * e1 + 0.5 * e2 * e2 + (d - dhat) ** 2 / (2 * beta))
        v_dot.append(e1 * e1_dot + e2 * e2_dot - (d - dhat) * dhat_dot / beta)
        bound.append(-c1 * e1 * e1 - c2 * e2 * e2)
        dhat = out[O_DHAT]
        q += dq * dt + 0.5 * ddq * dt * dt
        dq += ddq * dt
    v_dot = np.array(v_dot)
    assert np.all(v_dot <= 1e-12)
    np.testing.assert_allclose(v_dot, bound, rtol=1e-9, atol=1e-12)
    v_values = np.array(v_values)
    assert np.all(np.diff(v_values) <= 1e-9 * v_values[0])
    assert v_values[-1] < 1e-3 * v_values[0]
    assert dhat == pytest.approx(d, rel=0.01)


def test_adaptive_estimate_converges_to_the_applied_disturbance_in_closed_loop():
    torque = np.array([0.2, -0.3, 0.05])
    ref = blank_reference(MODE_POSITION)
    ref[R_PD] = -5.0
    reference = constant_reference(6.0, ref)
    x0 = initial_state((0.0, 0.0, -5.0), rotor_speed_rad_s=VEHICLE.hover_rotor_speed_rad_s)
    result = simulate(HybridABS(VEHICLE), VEHICLE, reference, x0=x0,
                      disturbances=DisturbanceSet((ConstantTorque(tuple(torque)),)),
                      rng=np.random.default_rng(0), plant_options=NO_GROUND, record_every=4)
    expected = -torque / np.array(VEHICLE.inertia_kg_m2)  # d_q = -d_plant / I
    t = result.time_s
    dhat = result.output[:, O_DHAT:O_DHAT + 3]
    np.testing.assert_allclose(dhat[t >= 2.0], np.tile(expected, (np.sum(t >= 2.0), 1)), rtol=0.05, atol=0.01)
    assert np.degrees(np.abs(result.state[t >= 3.0, S_ROLL:S_ROLL + 3])).max() < 0.2


# ------------------------------------------------------------------ step responses

def step_response(ctrl, axis_ref: int, amount: float, duration_s: float, mode=MODE_POSITION, vehicle=VEHICLE):
    ref = blank_reference(mode)
    ref[R_PD] = -5.0
    ref[R_THROTTLE] = vehicle.hover_throttle
    ref[axis_ref] += amount
    reference = constant_reference(duration_s, ref)
    x0 = initial_state((0.0, 0.0, -5.0), rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    return simulate(ctrl, vehicle, reference, x0=x0, plant_options=NO_GROUND, record_every=4)


def overshoot_and_settling(t, y, target, start=0.0, band=0.05):
    span = target - start
    overshoot = max(0.0, (np.max((y - start) / span) - 1.0))
    outside = np.nonzero(np.abs(y - target) > band * abs(span))[0]
    settle = t[outside[-1]] if outside.size else 0.0
    return overshoot, settle


@pytest.mark.parametrize("cls, max_overshoot, max_settle_s", [(HybridABS, 0.30, 15.0), (CascadePID, 0.25, 8.0)],
                         ids=["hybrid", "cascade_pid"])
def test_one_metre_north_step_meets_bounds_and_pitches_nose_down(cls, max_overshoot, max_settle_s):
    result = step_response(cls(VEHICLE), R_PN, 1.0, 25.0)
    overshoot, settle = overshoot_and_settling(result.time_s, result.state[:, S_PN], 1.0)
    assert overshoot < max_overshoot
    assert settle < max_settle_s
    assert np.degrees(result.state[:, S_ROLL + 1]).min() < -1.0  # nose down to accelerate north
    assert result.state[-1, S_PN] == pytest.approx(1.0, abs=0.02)


@pytest.mark.parametrize("cls", [HybridABS, CascadePID], ids=["hybrid", "cascade_pid"])
def test_one_metre_climb_step_settles(cls):
    result = step_response(cls(VEHICLE), R_PD, -1.0, 20.0)
    overshoot, settle = overshoot_and_settling(result.time_s, result.state[:, S_PD], -6.0, start=-5.0)
    assert overshoot < 0.3 and settle < 10.0


@pytest.mark.parametrize("cls, max_settle_s", [(HybridABS, 1.5), (CascadePID, 2.0)], ids=["hybrid", "cascade_pid"])
def test_ten_degree_roll_step_in_attitude_mode(cls, max_settle_s):
    result = step_response(cls(VEHICLE), R_ROLL, math.radians(10.0), 4.0, mode=MODE_ATTITUDE)
    roll = np.degrees(result.state[:, S_ROLL])
    overshoot, settle = overshoot_and_settling(result.time_s, roll, 10.0, band=0.1)
    assert overshoot < 0.25 and settle < max_settle_s


def test_altitude_mode_holds_height_while_following_attitude():
    result = step_response(HybridABS(VEHICLE), R_PITCH, math.radians(5.0), 6.0, mode=MODE_ALTITUDE)
    assert np.abs(result.state[:, S_PD] + 5.0).max() < 0.1
    assert np.degrees(result.state[-1, S_ROLL + 1]) == pytest.approx(5.0, abs=0.2)


@pytest.mark.parametrize("preset_name", ["penstock-quad", "generic-quad-x", "hexa-x"])
def test_cascade_pid_with_ardupilot_default_gains_is_stable(preset_name):
    vehicle = preset(preset_name)
    ctrl = CascadePID(vehicle)
    assert ctrl.gains.rat_rll_p == 0.135 and ctrl.gains.ang_rll_p == 4.5 and ctrl.gains.posxy_p == 1.0
    ref = blank_reference(MODE_POSITION)
    ref[R_PD] = -5.0
    reference = constant_reference(40.0, ref)
    x0 = initial_state((0.5, -0.5, -4.0), euler_rad=(math.radians(10), math.radians(-8), math.radians(20)),
                       rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s)
    result = simulate(ctrl, vehicle, reference, x0=x0, plant_options=NO_GROUND, record_every=8)
    late = result.time_s > 30.0
    assert np.abs(result.state[late, S_PN:S_PD + 1] - [0.0, 0.0, -5.0]).max() < 0.05
    assert np.degrees(np.abs(result.state[late, S_ROLL:S_ROLL + 2])).max() < 0.5
    yaw_deg = np.degrees(np.abs(result.state[late, S_ROLL + 2]))
    assert yaw_deg[-1] < 2.0 and yaw_deg[-1] <= yaw_deg[0]  # yaw is ArduPilot's slow axis, but converging
    assert np.all(np.isfinite(result.records))


def test_cascade_gains_from_params_use_log_values_legacy_names_and_defaults():
    gains, used = CascadeGains.from_params({"ATC_RAT_RLL_P": 0.2, "PSC_ACCZ_IMAX": 700.0, "ANGLE_MAX": 4500.0,
                                            "RATE_PIT_P": 0.15})
    assert gains.rat_rll_p == 0.2 and gains.accz_imax == pytest.approx(0.7) and gains.angle_max_deg == 45.0
    assert gains.rat_pit_p == 0.15  # 3.x name
    assert gains.rat_yaw_p == 0.18  # default
    assert set(used) == {"ATC_RAT_RLL_P", "PSC_ACCZ_IMAX", "ANGLE_MAX", "RATE_PIT_P"}
    again, _ = CascadeGains.from_params(gains.to_params())
    assert again == gains
    old, _ = CascadeGains.from_params({"THR_ACCEL_P": 0.75, "LOITER_LAT_I": 0.4, "HLD_LAT_P": 1.5})  # Copter 3.2
    assert (old.accz_p, old.velxy_i, old.posxy_p) == (0.75, 0.4, 1.5)
