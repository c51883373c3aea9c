"""Rotor aerodynamics in the plant, proximity effects and recirculation against analytic answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flightlog.replay import aero
from flightlog.replay.disturbances import Clearance, DisturbanceContext, PipeProximity, RotorWashRecirculation
from flightlog.replay.plant import (
    E_WIND, P_GE_H0, S_PD, S_PITCH_RATE, S_ROLL_RATE, S_SIZE, S_VD, S_VE, S_VN, S_W0, S_YAW, PlantOptions,
    derivative, ground_effect_factor, initial_state, neutral_input, pack_plant,
)
from flightlog.replay.scenarios import PipeGeometry
from flightlog.replay.vehicle import GRAVITY_MPS2, MAX_MOTORS, preset

NO_GROUND = PlantOptions(ground=False)


@pytest.fixture(scope="module")
def quad():
    vehicle = preset("penstock-quad")
    assert vehicle.rotor_drag_n_per_rad_s_mps > 0 and vehicle.inflow_thrust_gain_per_mps > 0
    return vehicle


def hover(vehicle, **kwargs):
    x = initial_state(rotor_speed_rad_s=vehicle.hover_rotor_speed_rad_s, **kwargs)
    x[S_W0 + vehicle.n_motors:] = 0.0
    return x


def deriv(vehicle, x, ext=None):
    dx = np.zeros(S_SIZE)
    derivative(x, x[S_W0:S_W0 + MAX_MOTORS].copy(), neutral_input() if ext is None else ext,
               pack_plant(vehicle, NO_GROUND), dx, np.zeros(5))
    return dx


def speed_sum(vehicle):
    return vehicle.n_motors * vehicle.hover_rotor_speed_rad_s


def test_rotor_drag_is_rotor_speed_times_in_plane_airspeed(quad):
    ext = neutral_input()
    ext[E_WIND:E_WIND + 3] = (3.0, -2.0, 0.0)
    dx = deriv(quad, hover(quad), ext)
    per_mps = (quad.drag_coeff_n_s_m + quad.rotor_drag_n_per_rad_s_mps * speed_sum(quad)) / quad.mass_kg
    assert dx[S_VN] == pytest.approx(3.0 * per_mps)
    assert dx[S_VE] == pytest.approx(-2.0 * per_mps)
    # the design value: 0.3 (m/s^2) per m/s of rotor drag at hover rotor speed
    assert quad.rotor_drag_n_per_rad_s_mps * speed_sum(quad) / quad.mass_kg == pytest.approx(0.3, rel=0.01)
    slow = hover(quad)
    slow[S_W0:S_W0 + 4] *= 0.5  # half the rotor speed: half the rotor drag
    half = deriv(quad, slow, ext)
    assert half[S_VN] == pytest.approx(3.0 * (quad.drag_coeff_n_s_m + 0.5 * quad.rotor_drag_n_per_rad_s_mps
                                              * speed_sum(quad)) / quad.mass_kg)


def test_flapping_moment_tilts_the_vehicle_away_from_the_relative_wind(quad):
    coeff = quad.rotor_hub_height_m * quad.rotor_drag_n_per_rad_s_mps + quad.flapping_moment_nm_per_rad_s_mps
    moving_north = hover(quad, velocity_ned_mps=(2.0, 0.0, 0.0))
    dx = deriv(quad, moving_north)
    # air from the nose: pitch up (FRD pitch positive nose-up), by (h k_h + k_b) sum(w) v / I_y
    assert dx[S_PITCH_RATE] == pytest.approx(coeff * speed_sum(quad) * 2.0 / quad.inertia_kg_m2[1])
    assert dx[S_ROLL_RATE] == pytest.approx(0.0, abs=1e-9)
    # facing east while moving north: the air comes from the left, the right side goes down (roll +)
    facing_east = hover(quad, velocity_ned_mps=(2.0, 0.0, 0.0), euler_rad=(0.0, 0.0, math.pi / 2))
    dx = deriv(quad, facing_east)
    assert dx[S_ROLL_RATE] == pytest.approx(coeff * speed_sum(quad) * 2.0 / quad.inertia_kg_m2[0])
    assert abs(dx[S_PITCH_RATE]) < 1e-9
    # the same relative wind from a wind instead of the vehicle's motion gives the same moment
    ext = neutral_input()
    ext[E_WIND] = -2.0
    assert deriv(quad, hover(quad), ext)[S_PITCH_RATE] == pytest.approx(coeff * speed_sum(quad) * 2.0
                                                                        / quad.inertia_kg_m2[1])
    # about 0.13 N m per m/s on the penstock quad at hover
    assert coeff * speed_sum(quad) == pytest.approx(0.134, rel=0.02)


def test_axial_inflow_raises_thrust_when_descending_and_is_limited(quad):
    thrust = quad.weight_n  # hover rotor speed
    sinking = hover(quad, velocity_ned_mps=(0.0, 0.0, 1.0))
    dx = deriv(quad, sinking)
    expected = GRAVITY_MPS2 - (thrust * (1.0 + quad.inflow_thrust_gain_per_mps) + quad.drag_coeff_n_s_m) / quad.mass_kg
    assert dx[S_VD] == pytest.approx(expected)
    climbing = deriv(quad, hover(quad, velocity_ned_mps=(0.0, 0.0, -1.0)))
    assert climbing[S_VD] > 0  # thrust lost while climbing: the vehicle decelerates its climb
    fast = deriv(quad, hover(quad, velocity_ned_mps=(0.0, 0.0, 100.0)))
    assert fast[S_VD] == pytest.approx(GRAVITY_MPS2 - (thrust * 1.3 + 100 * quad.drag_coeff_n_s_m) / quad.mass_kg)


def test_bemt_inflow_gain_and_induced_velocity(quad):
    v_i = aero.hover_induced_velocity_mps(quad)
    assert v_i == pytest.approx(math.sqrt(quad.weight_n / 4 / (2 * 1.225 * math.pi * 0.19**2)))
    lam = v_i / (quad.hover_rotor_speed_rad_s * quad.rotor_radius_m)
    term = 0.08 * 5.7 / 16
    assert aero.inflow_thrust_gain_per_mps(quad) == pytest.approx(term / (v_i * (lam + term)))
    assert quad.inflow_thrust_gain_per_mps == pytest.approx(aero.inflow_thrust_gain_per_mps(quad), rel=0.02)


def test_ground_effect_factor_against_cheeseman_bennett_by_height(quad):
    packed = pack_plant(quad, PlantOptions(ground=True, ground_effect=True))
    radius = quad.rotor_radius_m
    for height in (0.05, 0.2, 0.5, 1.0, 3.0):
        x = initial_state(position_ned_m=(0.0, 0.0, -height))
        z = height + packed[P_GE_H0]
        expected = min(1.0 / (1.0 - (radius / (4 * z)) ** 2), 1.3)
        assert ground_effect_factor(x, packed) == pytest.approx(expected)
        assert aero.image_rotor_gain(z, radius) == pytest.approx(expected)
    assert aero.image_rotor_gain(0.01, radius) == pytest.approx(1.3)  # capped where the formula diverges
    assert aero.image_rotor_gain(100.0, radius) == pytest.approx(1.0, abs=1e-5)


def test_pipe_clearances_from_the_geometry():
    pipe = PipeGeometry()
    radius = pipe.diameter_m / 2
    c = pipe.clearance(np.array([0.0, math.pi / 4]), np.array([9.0, 9.0]), np.zeros(2), hub_height_m=0.05)
    assert c.ceiling_m[0] == pytest.approx(12.4 - 9.0 - 0.05)
    assert c.ceiling_m[1] == pytest.approx((12.4 - 9.0) / math.cos(math.pi / 4) - 0.05)  # straight up, inclined pipe
    assert c.wall_m[0] == pytest.approx([math.sqrt(radius**2 - 2.8**2)] * 2)
    off = pipe.clearance(np.zeros(1), np.array([6.2]), np.array([2.0]))
    assert off.wall_m[0] == pytest.approx([radius - 2.0, radius + 2.0])


def test_wall_suction_pulls_an_offset_vehicle_to_the_nearer_wall_and_ceiling_gain(quad):
    pipe = PipeGeometry(diameter_m=3.0)
    n = 3
    clearance = pipe.clearance(np.zeros(n), np.full(n, 1.5), np.array([0.0, 0.5, -0.5]))
    out = PipeProximity().sample(np.arange(n) * 0.01, np.random.default_rng(0),
                                 DisturbanceContext(vehicle=quad, clearance=clearance))
    assert out.force_ned_n[0] == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)  # centred: both walls cancel
    assert out.force_ned_n[1, 1] > 0 > out.force_ned_n[2, 1]  # pulled towards +east / -east
    half_span = aero.span_m(quad) / 2
    near, far = 1.5 - 0.5 - half_span, 1.5 + 0.5 - half_span
    r = quad.rotor_radius_m
    expected = 0.05 * quad.weight_n * ((r / max(near, r)) ** 2 - (r / far) ** 2)
    assert out.force_ned_n[1, 1] == pytest.approx(expected)
    # 1.5 m from the rotor plane to the crown: the image-rotor ceiling gain
    assert out.thrust_scale[0] == pytest.approx(1.0 / (1.0 - (r / (4 * (1.5 - 0.0))) ** 2))


def test_recirculation_scales_with_the_pipe_and_the_ground(quad):
    recirc = RotorWashRecirculation(pipe_diameter_m=12.4)
    v_i = aero.hover_induced_velocity_mps(quad)
    d_eq = 2 * quad.rotor_radius_m * 2.0
    high = recirc.intensity_mps(quad, np.array([50.0]))[0]
    assert high == pytest.approx(v_i * d_eq / 12.4, rel=1e-3)
    assert RotorWashRecirculation(pipe_diameter_m=3.0).intensity_mps(quad, [50.0])[0] > 4 * high
    assert recirc.intensity_mps(quad, [0.3])[0] > recirc.intensity_mps(quad, [5.0])[0]
    assert RotorWashRecirculation(pipe_diameter_m=None).intensity_mps(quad, [50.0])[0] == pytest.approx(0.0, abs=1e-6)
    # the collective part: mean over the rotors of rho c + sqrt(1 - rho^2) e_i
    t = np.arange(0, 3000.0, 0.01)
    out = recirc.sample(t, np.random.default_rng(4), DisturbanceContext(height_m=np.full(len(t), 50.0), vehicle=quad))
    rho = recirc.correlation
    expected = quad.inflow_thrust_gain_per_mps * high * math.sqrt(rho**2 + (1 - rho**2) / 4)
    assert out.thrust_scale.std() == pytest.approx(expected, rel=0.1)
    assert out.thrust_scale.mean() == pytest.approx(1.0, abs=0.002)
    assert np.abs(out.torque_nm[:, :2]).mean() > 0  # differential inflow gives roll/pitch torques
    assert RotorWashRecirculation().sample(t[:10], np.random.default_rng(4)).torque_nm.any() == False  # noqa: E712


def test_the_reconstruction_model_of_the_rotor_aerodynamics_is_the_plants(quad):
    """aero.rotor_aero_terms (what the disturbance reconstruction subtracts) gives the plant's own
    rotor drag, moment and inflow factor for equal rotors at any attitude and air velocity."""
    from flightlog.replay.plant import S_PITCH, S_ROLL, pack_plant, rotor_aero

    rng = np.random.default_rng(4)
    p = pack_plant(quad, NO_GROUND)
    euler = rng.uniform([-0.4, -0.4, -math.pi], [0.4, 0.4, math.pi], size=(20, 3))
    air = rng.normal(0.0, 4.0, size=(20, 3))
    omega = quad.hover_rotor_speed_rad_s * rng.uniform(0.7, 1.3, size=20)
    thrust = quad.n_motors * quad.thrust_coeff_n_s2 * omega**2
    force, moment, factor = aero.rotor_aero_terms(quad, euler, air, thrust)
    for k in range(20):
        x = hover(quad)
        x[S_W0:S_W0 + quad.n_motors] = omega[k]
        x[S_ROLL], x[S_PITCH], x[S_YAW] = euler[k]
        x[S_VN:S_VN + 3] = air[k]
        c, s = np.cos(euler[k]), np.sin(euler[k])
        out = rotor_aero(x, neutral_input(), p, c[0], s[0], c[1], s[1], c[2], s[2])
        np.testing.assert_allclose(force[k], out[:3], rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(moment[k, :2], out[3:5], rtol=1e-12, atol=1e-12)
        assert moment[k, 2] == 0.0 and factor[k] == pytest.approx(out[5], rel=1e-12)
    # a climb through the rotors (body-down air velocity negative) lowers the thrust, and the factor is limited
    _, _, f = aero.rotor_aero_terms(quad, np.zeros((2, 3)), np.array([[0.0, 0.0, -2.0], [0.0, 0.0, 100.0]]),
                                    np.full(2, quad.weight_n))
    assert f[0] == pytest.approx(1.0 - 2.0 * quad.inflow_thrust_gain_per_mps) and f[1] == 1.0 + aero.INFLOW_FACTOR_LIMIT
