"""Disturbances: seeded, composable time series fed to the plant.

Each model implements :class:`Disturbance`: ``sample(time_s, rng, context)`` returns a
:class:`DisturbanceSeries` (air velocity NED, disturbance torque, extra force, thrust scale)
on the simulation's time grid, drawing every random number from the ``numpy.random.Generator``
it is given. :func:`combine` adds winds, torques and forces and multiplies thrust scales.
Ground effect depends on the state, so :class:`GroundEffect` only switches on the plant's
ground-effect term (``plant_flags``).

Models
------
* :class:`BoundedRandomTorque` -- the paper's assumption 2: ``|d_i| <= r_i`` (``r tanh`` of a
  unit Ornstein-Uhlenbeck process, so the bound holds by construction). A mathematical bound,
  not physics; the penstock scenario's physical set does not use it.
* :class:`ChimneyUpdraft` -- the chimney effect in a penstock: a steady flow along the pipe
  axis (the reference path's tangent) with Dryden turbulence (:mod:`flightlog.replay.turbulence`)
  whose gradients across the rotors give torques.
* :class:`DrydenWind` -- outdoor wind (the paper's force-5 test, 8-10 m/s): a slowly wandering
  mean speed plus Dryden turbulence with the MIL-F-8785C low-altitude intensities and scales.
* :class:`GroundEffect` -- Cheeseman-Bennett thrust gain near the ground (in the plant).
* :class:`RotorWashRecirculation` -- rotor wash re-ingested by the rotors (pipe confinement and
  ground vortex): fluctuating axial inflow per rotor, so thrust and torque fluctuations (an
  engineering model).
* :class:`PipeProximity` -- ceiling gain and wall suction from the clearances in the pipe.

The uniform part of the wind acts in the plant on the air-relative velocity: drag on the
centre of mass and, for vehicles that have them, rotor drag, blade flapping and axial inflow
(``flightlog.replay.plant``). Sensor noise, estimator lag and delays are not disturbances of the
plant: ``flightlog.replay.sensors``.

Specs for the command line (:func:`parse_spec`): comma-separated ``name[:value][@direction]``,
for example ``chimney:6.5,dryden:9@270,ground,recirc,walls``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from flightlog.jit import njit

from flightlog.errors import UsageError
from flightlog.replay.aero import (
    WALL_SUCTION_COEFF, gradient_torque_gains, hover_induced_velocity_mps, hover_rotor_thrust_n, image_rotor_gain,
    span_m, wall_suction_fraction,
)
from flightlog.replay.plant import (
    E_FORCE, E_SIZE, E_THRUST_SCALE, E_TORQUE, E_WIND, ROTOR_HEIGHT_ON_GROUND_M,
)
from flightlog.replay.turbulence import DrydenParameters, dryden_series, low_altitude_parameters
from flightlog.replay.vehicle import VehicleParams


@dataclass(frozen=True)
class DisturbanceContext:
    """What a disturbance may know about the run.

    Attributes
    ----------
    path_tangent_ned : numpy.ndarray or None
        Unit vector along the pipe axis at the reference position, per sample (n, 3); the
        chimney flow follows it. None: straight up.
    height_m : numpy.ndarray or None
        Reference height above the ground per sample, m (turbulence scales, ground recirculation).
    vehicle : VehicleParams or None
        The simulated vehicle (rotor geometry and aerodynamics for gust torques, recirculation
        and proximity effects); None: those models contribute nothing.
    yaw_rad : numpy.ndarray or None
        Reference yaw per sample, rad (turns gust gradients into body axes); None: 0.
    clearance : Clearance or None
        Distances to the pipe's ceiling and walls per sample; None: open air.
    """

    path_tangent_ned: np.ndarray | None = None
    height_m: np.ndarray | None = None
    vehicle: VehicleParams | None = None
    yaw_rad: np.ndarray | None = None
    clearance: "Clearance | None" = None


@dataclass(frozen=True)
class Clearance:
    """Room around the vehicle in a pipe, per sample (from the reference position).

    Attributes
    ----------
    ceiling_m : (n,) array
        From the rotor plane straight up to the pipe wall (the crown), m.
    wall_m : (n, 2) array
        Horizontal distances from the vehicle's centre to the side walls, towards
        ``+lateral_ned`` and towards ``-lateral_ned``, m.
    lateral_ned : (n, 3) array
        Horizontal unit vector across the pipe.
    """

    ceiling_m: np.ndarray
    wall_m: np.ndarray
    lateral_ned: np.ndarray


@dataclass(frozen=True)
class DisturbanceSeries:
    """Disturbance inputs on the time grid (n samples).

    Attributes
    ----------
    wind_ned_mps : (n, 3) array
        Air velocity, NED, m/s (drag acts on the air-relative velocity).
    torque_nm : (n, 3) array
        Disturbance torque d about the body axes, N m (subtracted, as in the paper's eq. 5).
    force_ned_n : (n, 3) array
        Extra force, NED, N.
    thrust_scale : (n,) array
        Multiplies the rotors' thrust and torque (1 = no loss).
    """

    wind_ned_mps: np.ndarray
    torque_nm: np.ndarray
    force_ned_n: np.ndarray
    thrust_scale: np.ndarray

    @classmethod
    def zeros(cls, n: int) -> "DisturbanceSeries":
        return cls(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)), np.ones(n))

    def packed(self) -> np.ndarray:
        """(n, E_SIZE) float64 array in the plant's ``E_*`` layout."""
        n = len(self.thrust_scale)
        ext = np.zeros((n, E_SIZE))
        ext[:, E_WIND:E_WIND + 3] = self.wind_ned_mps
        ext[:, E_TORQUE:E_TORQUE + 3] = self.torque_nm
        ext[:, E_FORCE:E_FORCE + 3] = self.force_ned_n
        ext[:, E_THRUST_SCALE] = self.thrust_scale
        return ext


@runtime_checkable
class Disturbance(Protocol):
    """A seeded disturbance model."""

    kind: ClassVar[str]
    plant_flags: ClassVar[frozenset[str]]

    def sample(self, time_s: np.ndarray, rng: np.random.Generator,
               context: DisturbanceContext = DisturbanceContext()) -> DisturbanceSeries: ...

    def describe(self) -> dict: ...


@njit(cache=True)
def _ar1_inplace(values, a):
    """values[k] += a * values[k - 1] along axis 0 (a first-order recursive filter)."""
    for k in range(1, values.shape[0]):
        for j in range(values.shape[1]):
            values[k, j] += a * values[k - 1, j]


def ou_process(n: int, dt_s: float, correlation_time_s: float, rng: np.random.Generator,
               size: int = 1) -> np.ndarray:
    """Unit-variance Ornstein-Uhlenbeck samples (n, size), stationary from the first sample."""
    a = math.exp(-dt_s / max(correlation_time_s, 1e-9))
    noise = rng.standard_normal((n, size))
    noise[1:] *= math.sqrt(1.0 - a * a)
    _ar1_inplace(noise, a)
    return noise


def _dt(time_s: np.ndarray) -> float:
    return float(time_s[1] - time_s[0]) if len(time_s) > 1 else 1.0


def _describe(obj) -> dict:
    return {"kind": obj.kind, **asdict(obj)}


#: span used for the turbulence rotation rates when the context has no vehicle, m
DEFAULT_SPAN_M = 1.0


def _span(context: DisturbanceContext) -> float:
    return span_m(context.vehicle) if context.vehicle is not None else DEFAULT_SPAN_M


@dataclass(frozen=True)
class BoundedRandomTorque:
    """Random torques with ``|d_i| <= r_i`` (paper assumption 2).

    Attributes
    ----------
    bound_nm : tuple of 3 floats
        r per axis (roll, pitch, yaw), N m.
    correlation_time_s : float
        Correlation time of the underlying process, s.
    """

    kind: ClassVar[str] = "torque"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    bound_nm: tuple[float, float, float] = (0.05, 0.05, 0.02)
    correlation_time_s: float = 0.5

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        out = DisturbanceSeries.zeros(n)
        unit = ou_process(n, _dt(time_s), self.correlation_time_s, rng, 3)
        out.torque_nm[:] = np.asarray(self.bound_nm) * np.tanh(unit)
        return out

    def describe(self) -> dict:
        return _describe(self)


def _flow_axes(n: int, tangent: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit vectors (n, 3) NED of the flow frame: u along the flow, v horizontal across it, w
    perpendicular to both (pointing down). ``tangent`` None: the flow goes straight up."""
    if tangent is None:
        along = np.tile([0.0, 0.0, -1.0], (n, 1))
    else:
        along = np.asarray(tangent, dtype=np.float64)
        along = along / np.maximum(np.linalg.norm(along, axis=1, keepdims=True), 1e-12)
    horizontal = np.hypot(along[:, 0], along[:, 1])
    heading = np.where(horizontal > 1e-6, np.arctan2(along[:, 1], along[:, 0]), 0.0)
    across = np.column_stack([-np.sin(heading), np.cos(heading), np.zeros(n)])
    down = np.cross(along, across)
    down *= np.where(down[:, 2:3] < 0.0, -1.0, 1.0)
    return along, across, down


def _turbulence_series(n: int, gust: np.ndarray, rates: np.ndarray, mean_ned: np.ndarray,
                       axes: tuple[np.ndarray, np.ndarray, np.ndarray], context: DisturbanceContext
                       ) -> DisturbanceSeries:
    """Wind = mean + gusts in the flow frame; gust-gradient torques on the vehicle (when the
    context has one: :func:`flightlog.replay.aero.gradient_torque_gains`). The gradients are
    rotated from the flow's horizontal heading into the vehicle's (its reference yaw)."""
    along, across, down = axes
    out = DisturbanceSeries.zeros(n)
    out.wind_ned_mps[:] = mean_ned + gust[:, 0:1] * along + gust[:, 1:2] * across + gust[:, 2:3] * down
    if context.vehicle is not None:
        gains = gradient_torque_gains(context.vehicle)
        heading = np.where(np.hypot(along[:, 0], along[:, 1]) > 1e-6, np.arctan2(along[:, 1], along[:, 0]), 0.0)
        yaw = context.yaw_rad if context.yaw_rad is not None else 0.0
        delta = heading - yaw
        dw_dx = np.cos(delta) * rates[:, 1] - np.sin(delta) * rates[:, 0]
        dw_dy = np.sin(delta) * rates[:, 1] + np.cos(delta) * rates[:, 0]
        torque = np.column_stack([gains[0] * dw_dy, -gains[1] * dw_dx, -gains[2] * rates[:, 2]])
        out.torque_nm[:] = -torque  # the plant subtracts d
    return out


@dataclass(frozen=True)
class ChimneyUpdraft:
    """Chimney-effect flow along the penstock axis with Dryden turbulence.

    The mean flow follows the pipe axis (the reference path's tangent); the turbulence has the
    Dryden spectra (:mod:`flightlog.replay.turbulence`) carried at the mean speed, with
    intensity ``turbulence_intensity * speed`` on every component and scale ``length_scale_m``,
    and its gradients across the vehicle's rotors give torques (differential inflow and rotor
    drag, :func:`flightlog.replay.aero.gradient_torque_gains`). The uniform part acts in the
    plant (drag, rotor drag, blade flapping, axial inflow).

    Attributes
    ----------
    speed_mps : float
        Mean flow speed along the pipe, m/s (the paper measured about 6.5 m/s).
    turbulence_intensity : float
        Turbulence standard deviation as a fraction of the mean speed, per component.
    length_scale_m : float
        Dryden scale length of every component, m (of the order of the pipe radius).
    """

    kind: ClassVar[str] = "chimney"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    speed_mps: float = 6.5
    turbulence_intensity: float = 0.30  # calibrated against real flights: docs/disturbance_calibration.md
    length_scale_m: float = 6.0

    def parameters(self, span_m: float) -> DrydenParameters:
        sigma = self.turbulence_intensity * self.speed_mps
        return DrydenParameters(max(self.speed_mps, 0.5), (sigma, sigma, sigma), (self.length_scale_m,) * 3, span_m)

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        axes = _flow_axes(n, context.path_tangent_ned)
        gust, rates = dryden_series(n, _dt(time_s), self.parameters(_span(context)), rng)
        return _turbulence_series(n, gust, rates, axes[0] * self.speed_mps, axes, context)

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class DrydenWind:
    """Outdoor wind: wandering mean plus Dryden (MIL-F-8785C low altitude) turbulence.

    Intensities and scales from the low-altitude formulas
    (:func:`flightlog.replay.turbulence.low_altitude_parameters`) at the reference height (its
    median when the context has one); the turbulence's gradients across the rotors give torques
    as for :class:`ChimneyUpdraft`.

    Attributes
    ----------
    mean_speed_mps : float
        Mean wind speed at 6 m (20 ft), m/s (force 5 is 8-10 m/s).
    direction_from_deg : float
        Direction the wind blows from, degrees clockwise from north.
    speed_wander_mps : float
        Standard deviation of the slow wander of the mean speed, m/s.
    wander_time_s : float
        Correlation time of that wander, s.
    height_m : float
        Height used for the turbulence scales when the context has none, m.
    """

    kind: ClassVar[str] = "dryden"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    mean_speed_mps: float = 9.0
    direction_from_deg: float = 270.0
    speed_wander_mps: float = 0.6
    wander_time_s: float = 60.0
    height_m: float = 9.0

    def parameters(self, height_m: float, span_m: float) -> DrydenParameters:
        return low_altitude_parameters(self.mean_speed_mps, height_m, span_m)

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        dt = _dt(time_s)
        height = float(np.median(context.height_m)) if context.height_m is not None else self.height_m
        speed = self.mean_speed_mps + self.speed_wander_mps * ou_process(n, dt, self.wander_time_s, rng, 1)[:, 0]
        to_rad = math.radians(self.direction_from_deg + 180.0)  # the direction it blows towards
        along = np.tile([math.cos(to_rad), math.sin(to_rad), 0.0], (n, 1))
        across = np.tile([-math.sin(to_rad), math.cos(to_rad), 0.0], (n, 1))
        down = np.tile([0.0, 0.0, 1.0], (n, 1))
        gust, rates = dryden_series(n, dt, self.parameters(height, _span(context)), rng)
        return _turbulence_series(n, gust, rates, along * speed[:, None], (along, across, down), context)

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class GroundEffect:
    """Thrust gain near the ground, ``1 / (1 - (R / 4h)^2)`` capped at 1.3 (evaluated in the plant)."""

    kind: ClassVar[str] = "ground"
    plant_flags: ClassVar[frozenset[str]] = frozenset({"ground_effect"})

    def sample(self, time_s, rng, context=DisturbanceContext()):
        return DisturbanceSeries.zeros(len(time_s))

    def describe(self) -> dict:
        return {"kind": self.kind}


@dataclass(frozen=True)
class RotorWashRecirculation:
    """Rotor wash re-ingested by the rotors: fluctuating axial inflow, per rotor.

    An engineering model. The wash (induced velocity ``v_i`` at hover) recirculates: in a
    pipe the return flow fills the cross-section, so its unsteadiness at the rotors scales with
    the ratio of the rotors' equivalent diameter ``D_eq = 2 R sqrt(n)`` to the pipe's; near the
    ground the wash rolls up into a ground vortex that the rotors re-ingest, decaying with the
    rotors' height over the vehicle's span. Each rotor sees the inflow fluctuation
    ``w_i = rho c(t) + sqrt(1 - rho^2) e_i(t)`` (first-order processes of standard deviation
    ``sigma = v_i (pipe_coeff D_eq / D + ground_coeff exp(-h / span))``, correlation time
    ``correlation_time_s``); thrust changes by ``-k_in T_h w_i`` per rotor
    (:func:`flightlog.replay.aero.inflow_thrust_gain_per_mps`): the mean over the rotors scales the
    thrust, the differences give roll, pitch and (through the reaction torques) yaw torques.

    Attributes
    ----------
    pipe_diameter_m : float or None
        The pipe's diameter, m; None outdoors (no pipe term).
    pipe_coeff, ground_coeff : float
        Intensity of the pipe and ground terms, in units of ``v_i`` (as above).
    correlation : float
        rho, how much the rotors' fluctuations share (0..1).
    correlation_time_s : float
        Correlation time of the fluctuations, s.
    """

    kind: ClassVar[str] = "recirc"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    pipe_diameter_m: float | None = 12.4
    pipe_coeff: float = 1.0
    ground_coeff: float = 0.15
    correlation: float = 0.5
    correlation_time_s: float = 0.5

    def intensity_mps(self, vehicle: VehicleParams, height_m) -> np.ndarray:
        """sigma (m/s) at rotor heights ``height_m`` above the ground."""
        v_i = hover_induced_velocity_mps(vehicle)
        d_eq = 2.0 * vehicle.rotor_radius_m * math.sqrt(vehicle.n_motors)
        pipe = self.pipe_coeff * d_eq / self.pipe_diameter_m if self.pipe_diameter_m else 0.0
        height = np.maximum(np.asarray(height_m, dtype=np.float64), 0.0)
        return v_i * (pipe + self.ground_coeff * np.exp(-height / span_m(vehicle)))

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        out = DisturbanceSeries.zeros(n)
        vehicle = context.vehicle
        if vehicle is None:
            return out  # needs the rotors (induced velocity, geometry); nothing to apply without them
        height = context.height_m if context.height_m is not None else np.full(n, 10.0)
        sigma = self.intensity_mps(vehicle, np.asarray(height, dtype=np.float64) + ROTOR_HEIGHT_ON_GROUND_M)
        noise = ou_process(n, _dt(time_s), self.correlation_time_s, rng, vehicle.n_motors + 1)
        rho = min(max(self.correlation, 0.0), 1.0)
        inflow = (rho * noise[:, :1] + math.sqrt(1.0 - rho * rho) * noise[:, 1:]) * sigma[:, None]
        k_thrust = vehicle.inflow_thrust_gain_per_mps * hover_rotor_thrust_n(vehicle)
        delta_t = -k_thrust * inflow  # (n, motors), N
        x_m, y_m, spin = vehicle.motor_geometry()
        out.thrust_scale[:] = 1.0 + delta_t.mean(axis=1) / hover_rotor_thrust_n(vehicle)
        torque = np.column_stack([-(delta_t * y_m).sum(axis=1), (delta_t * x_m).sum(axis=1),
                                  (delta_t * spin).sum(axis=1) * vehicle.torque_coeff_nm_s2 / vehicle.thrust_coeff_n_s2])
        # the thrust scale already carries the mean; the torques carry the differences
        out.torque_nm[:] = -torque
        return out

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class PipeProximity:
    """Ceiling and wall effects inside a pipe (:mod:`flightlog.replay.aero`).

    Uses the context's clearances (from the reference position: the vehicle stays within
    centimetres of it, the clearances are metres): the distance from the rotor plane up to the
    pipe's crown gives the ceiling gain ``1 / (1 - (R / 4 d)^2)`` on the thrust, each side wall a
    suction ``c_w T (R / d)^2`` towards it (d from the rotor tips), so a path on the pipe's
    mid-plane feels none and an offset path is pulled to the nearer wall. Nothing without
    clearances (open air) or without the vehicle in the context.

    Attributes
    ----------
    wall_suction_coeff : float
        c_w.
    """

    kind: ClassVar[str] = "walls"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    wall_suction_coeff: float = WALL_SUCTION_COEFF

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        out = DisturbanceSeries.zeros(n)
        if context.clearance is None or context.vehicle is None:
            return out
        vehicle = context.vehicle
        radius = vehicle.rotor_radius_m
        out.thrust_scale[:] = image_rotor_gain(np.asarray(context.clearance.ceiling_m, dtype=np.float64), radius)
        gaps = np.maximum(np.asarray(context.clearance.wall_m, dtype=np.float64) - span_m(vehicle) / 2.0, radius)
        pull = wall_suction_fraction(gaps, radius, self.wall_suction_coeff) * vehicle.weight_n
        net = pull[:, 0] - pull[:, 1]  # towards +lateral
        out.force_ned_n[:] = net[:, None] * np.asarray(context.clearance.lateral_ned, dtype=np.float64)
        return out

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class ConstantTorque:
    """A constant disturbance torque d (N m) per axis; for tests of the adaptive law."""

    kind: ClassVar[str] = "constant_torque"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    torque_nm: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def sample(self, time_s, rng, context=DisturbanceContext()):
        out = DisturbanceSeries.zeros(len(time_s))
        out.torque_nm[:] = np.asarray(self.torque_nm)
        return out

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class DisturbanceSet:
    """Several disturbances applied together."""

    members: tuple = field(default_factory=tuple)

    @property
    def plant_flags(self) -> frozenset[str]:
        flags: set[str] = set()
        for member in self.members:
            flags |= set(member.plant_flags)
        return frozenset(flags)

    def sample(self, time_s: np.ndarray, rng: np.random.Generator,
               context: DisturbanceContext = DisturbanceContext()) -> DisturbanceSeries:
        return combine([m.sample(time_s, rng, context) for m in self.members], len(time_s))

    def describe(self) -> dict:
        return {"members": [m.describe() for m in self.members]}


def combine(series: list[DisturbanceSeries], n: int) -> DisturbanceSeries:
    """Sum winds, torques and forces; multiply thrust scales."""
    total = DisturbanceSeries.zeros(n)
    for s in series:
        total.wind_ned_mps[:] += s.wind_ned_mps
        total.torque_nm[:] += s.torque_nm
        total.force_ned_n[:] += s.force_ned_n
        total.thrust_scale[:] *= s.thrust_scale
    return total




def parse_spec(spec: str | None) -> DisturbanceSet:
    """Parse a disturbance spec such as ``chimney:6.5,torque:0.05,dryden:9@270,ground``."""
    if spec is None or not spec.strip() or spec.strip().lower() == "none":
        return DisturbanceSet(())
    members = []
    for raw in spec.split(","):
        item = raw.strip().lower()
        if not item:
            continue
        direction = None
        if "@" in item:
            item, _, dir_text = item.partition("@")
            direction = _number(dir_text, raw)
        name, _, value_text = item.partition(":")
        value = _number(value_text, raw) if value_text else None
        if name == "chimney":
            members.append(ChimneyUpdraft(speed_mps=value if value is not None else 6.5))
        elif name == "torque":
            r = value if value is not None else 0.05
            members.append(BoundedRandomTorque(bound_nm=(r, r, r * 0.4)))
        elif name == "dryden":
            members.append(DrydenWind(mean_speed_mps=value if value is not None else 9.0,
                                      direction_from_deg=direction if direction is not None else 270.0))
        elif name == "ground":
            members.append(GroundEffect())
        elif name == "recirc":
            members.append(RotorWashRecirculation(pipe_coeff=value if value is not None else 1.0))
        elif name == "walls":
            members.append(PipeProximity())
        elif name == "none":
            continue
        else:
            raise UsageError(f"--disturbance: unknown disturbance {name!r} in {spec!r}; "
                             "known: chimney, torque, dryden, ground, recirc, walls, none")
    return DisturbanceSet(tuple(members))


def _number(text: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--disturbance: {text!r} in {item.strip()!r} is not a number") from None
    if not math.isfinite(value) or value < 0 and "@" not in item:
        raise UsageError(f"--disturbance: {item.strip()!r} needs a finite, non-negative value")
    return value
