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
  unit Ornstein-Uhlenbeck process, so the bound holds by construction).
* :class:`ChimneyUpdraft` -- the chimney effect in a penstock: a steady flow along the pipe
  axis (the reference path's tangent) plus first-order (Dryden-like) turbulence.
* :class:`DrydenWind` -- outdoor wind (the paper's force-5 test, 8-10 m/s): a slowly wandering
  mean speed plus MIL-F-8785C low-altitude turbulence intensities and scales, each component
  shaped by a first-order filter (the Dryden longitudinal form, used for all three axes).
* :class:`GroundEffect` -- Cheeseman-Bennett thrust gain near the ground (in the plant).
* :class:`RotorWashRecirculation` -- rotor wash recirculating in a confined pipe: a fluctuating
  thrust loss, a downward air velocity and extra random torques (an engineering model).

Specs for the command line (:func:`parse_spec`): comma-separated ``name[:value][@direction]``,
for example ``chimney:6.5,torque:0.05,dryden:9@270,ground,recirc:0.03``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from flightlog.jit import njit

from flightlog.errors import UsageError
from flightlog.replay.plant import E_FORCE, E_SIZE, E_THRUST_SCALE, E_TORQUE, E_WIND


@dataclass(frozen=True)
class DisturbanceContext:
    """What a disturbance may know about the run.

    Attributes
    ----------
    path_tangent_ned : numpy.ndarray or None
        Unit vector along the pipe axis at the reference position, per sample (n, 3); the
        chimney flow follows it. None: straight up.
    height_m : numpy.ndarray or None
        Reference height above the ground per sample, m (turbulence scales).
    """

    path_tangent_ned: np.ndarray | None = None
    height_m: np.ndarray | None = None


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


@dataclass(frozen=True)
class ChimneyUpdraft:
    """Chimney-effect flow along the penstock axis with turbulence.

    Attributes
    ----------
    speed_mps : float
        Mean flow speed along the pipe, m/s (the paper measured about 6.5 m/s).
    turbulence_intensity : float
        Turbulence standard deviation as a fraction of the mean speed, per axis.
    length_scale_m : float
        Turbulence length scale (the correlation time is length / speed), m.
    """

    kind: ClassVar[str] = "chimney"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    speed_mps: float = 6.5
    turbulence_intensity: float = 0.15
    length_scale_m: float = 6.0

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        out = DisturbanceSeries.zeros(n)
        if context.path_tangent_ned is not None:
            axis = np.asarray(context.path_tangent_ned, dtype=np.float64)
        else:
            axis = np.tile([0.0, 0.0, -1.0], (n, 1))
        tau = self.length_scale_m / max(self.speed_mps, 0.1)
        gust = ou_process(n, _dt(time_s), tau, rng, 3) * (self.turbulence_intensity * self.speed_mps)
        out.wind_ned_mps[:] = axis * self.speed_mps + gust
        return out

    def describe(self) -> dict:
        return _describe(self)


@dataclass(frozen=True)
class DrydenWind:
    """Outdoor wind: wandering mean plus Dryden (MIL-F-8785C low altitude) turbulence.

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

    def turbulence_scales(self, height_m: float) -> tuple[np.ndarray, np.ndarray]:
        """(sigma_uvw in m/s, length_uvw in m) from MIL-F-8785C low-altitude formulas."""
        h_ft = max(height_m, 1.0) / 0.3048
        w20 = self.mean_speed_mps / 0.3048
        sigma_w = 0.1 * w20
        sigma_u = sigma_w / (0.177 + 0.000823 * h_ft) ** 0.4
        length_u = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
        sigma = np.array([sigma_u, sigma_u, sigma_w]) * 0.3048
        length = np.array([length_u, length_u, h_ft]) * 0.3048
        return sigma, length

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        dt = _dt(time_s)
        out = DisturbanceSeries.zeros(n)
        height = float(np.median(context.height_m)) if context.height_m is not None else self.height_m
        sigma, length = self.turbulence_scales(height)
        speed = self.mean_speed_mps + self.speed_wander_mps * ou_process(n, dt, self.wander_time_s, rng, 1)[:, 0]
        to_rad = math.radians(self.direction_from_deg + 180.0)  # the direction it blows towards
        along = np.array([math.cos(to_rad), math.sin(to_rad)])
        across = np.array([-along[1], along[0]])
        gust = np.empty((n, 3))
        for k in range(3):
            tau = length[k] / max(self.mean_speed_mps, 0.5)
            gust[:, k] = ou_process(n, dt, tau, rng, 1)[:, 0] * sigma[k]
        out.wind_ned_mps[:, 0] = (speed + gust[:, 0]) * along[0] + gust[:, 1] * across[0]
        out.wind_ned_mps[:, 1] = (speed + gust[:, 0]) * along[1] + gust[:, 1] * across[1]
        out.wind_ned_mps[:, 2] = gust[:, 2]
        return out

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
    """Rotor wash recirculating in a confined pipe.

    Attributes
    ----------
    thrust_loss_fraction : float
        Mean fraction of rotor thrust lost to re-ingested wash.
    fluctuation : float
        Standard deviation of the loss relative to its mean.
    downwash_mps : float
        Mean downward air velocity of the recirculating flow at the vehicle, m/s.
    torque_nm : float
        Standard deviation of the extra random torque on roll and pitch, N m (yaw: a third).
    correlation_time_s : float
        Correlation time of the fluctuations, s.
    """

    kind: ClassVar[str] = "recirc"
    plant_flags: ClassVar[frozenset[str]] = frozenset()
    thrust_loss_fraction: float = 0.03
    fluctuation: float = 0.3
    downwash_mps: float = 0.5
    torque_nm: float = 0.02
    correlation_time_s: float = 0.3

    def sample(self, time_s, rng, context=DisturbanceContext()):
        n = len(time_s)
        dt = _dt(time_s)
        out = DisturbanceSeries.zeros(n)
        noise = ou_process(n, dt, self.correlation_time_s, rng, 5)
        loss = self.thrust_loss_fraction * (1.0 + self.fluctuation * noise[:, 0])
        out.thrust_scale[:] = 1.0 - np.clip(loss, 0.0, 0.5)
        out.wind_ned_mps[:, 2] = self.downwash_mps * (1.0 + self.fluctuation * noise[:, 1])
        out.torque_nm[:] = noise[:, 2:5] * (self.torque_nm * np.array([1.0, 1.0, 1.0 / 3.0]))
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
            members.append(RotorWashRecirculation(thrust_loss_fraction=value if value is not None else 0.03))
        elif name == "none":
            continue
        else:
            raise UsageError(f"--disturbance: unknown disturbance {name!r} in {spec!r}; "
                             "known: chimney, torque, dryden, ground, recirc, none")
    return DisturbanceSet(tuple(members))


def _number(text: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"--disturbance: {text!r} in {item.strip()!r} is not a number") from None
    if not math.isfinite(value) or value < 0 and "@" not in item:
        raise UsageError(f"--disturbance: {item.strip()!r} needs a finite, non-negative value")
    return value
