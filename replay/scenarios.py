"""Scenario missions: the reference, arming, flight modes and disturbances of a whole flight.

``penstock``
    An inspection mission after the paper's experiment in a hydropower penstock (12.4 m
    diameter, 64.3 m elevation): arm, climb to 8 m, system checks, pulled up to 9 m (the
    working height above the pipe invert), then a traverse up through the lower horizontal,
    lower bend, inclined straight, upper bend and upper horizontal sections with inspection
    stops at each section end, and back; LAND with a gradual descent. Chimney airflow along
    the pipe (about 6.5 m/s) with Dryden turbulence, rotor-wash recirculation, ceiling and wall
    effects, ground effect; the penstock sensor model (lidar/visual position, no magnetometer,
    vibration, estimator lag and delay). GPS-denied: no GPS messages are logged.
``outdoor-wind``
    The paper's force-5 position-loop test outdoors: the same climb / hold / landing with
    the horizontal target held still, in 9 m/s wind with Dryden turbulence. Ideal sensors by
    default (the known-truth flight the replay's identification is tested against);
    ``sensors=OUTDOOR`` (``simulate --sensors outdoor-gps``) adds the GPS estimate's errors.

Stage times scale with ``duration_s`` (1500 s by default: takeoff stage about 200 s, flight
about 1050 s, landing about 250 s, as in the paper's Tables I-II split).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from flightlog.ardupilot import mode_number
from flightlog.errors import UsageError
from flightlog.replay.controllers.base import MODE_POSITION, R_AN, R_MODE, R_PN, R_SIZE, R_VN, R_YAW
from flightlog.replay.disturbances import (
    ChimneyUpdraft, Clearance, DisturbanceSet, DrydenWind, GroundEffect, PipeProximity, RotorWashRecirculation,
)
from flightlog.replay.sensors import IDEAL, PENSTOCK, SensorModel
from flightlog.replay.simulate import DEFAULT_DT_S, Reference
from flightlog.replay.vehicle import VehicleParams, preset

#: ArduCopter mode numbers used by the scenarios (from flightlog.ardupilot)
MODE_NUMBERS = {name: mode_number("copter", name) for name in ("STABILIZE", "ALT_HOLD", "AUTO", "GUIDED", "LOITER", "LAND")}

ARM_TIME_S = 10.0
CLIMB_HEIGHT_M = 8.0
WORK_HEIGHT_M = 9.0
CLIMB_DURATION_S = 25.0
PULL_UP_DURATION_S = 6.0
LAND_BELOW_GROUND_M = 0.3
TOUCHDOWN_APPROACH_M = 0.1
MIN_DURATION_S = 180.0
#: the chimney flow the paper measured near the vehicle, m/s, and its turbulence intensity
#: (calibrated: docs/disturbance_calibration.md)
CHIMNEY_SPEED_MPS = 6.5
CHIMNEY_TURBULENCE = ChimneyUpdraft.turbulence_intensity
#: flight-phase roll/pitch mean |error| of real flights (the shared logs' per-log medians), deg:
#: the range the penstock scenario is calibrated into
REAL_FLIGHT_ATTITUDE_ERROR_DEG = (0.66, 3.1)


@dataclass(frozen=True)
class PipeGeometry:
    """A penstock in the vertical north-up plane, described along its invert (floor line).

    Attributes
    ----------
    diameter_m : float
    elevation_m : float
        Rise of the upper horizontal section above the lower one, m.
    lower_horizontal_m, upper_horizontal_m : float
        Lengths of the horizontal sections, m.
    bend_radius_m : float
        Radius of both bends, m.
    incline_deg : float
        Slope of the inclined straight section, deg.
    """

    diameter_m: float = 12.4
    elevation_m: float = 64.3
    lower_horizontal_m: float = 60.0
    upper_horizontal_m: float = 40.0
    bend_radius_m: float = 20.0
    incline_deg: float = 45.0

    @property
    def sections(self) -> tuple[tuple[str, float], ...]:
        """(name, length in m) of the five sections in order."""
        alpha = math.radians(self.incline_deg)
        bend = self.bend_radius_m * alpha
        rise_bends = 2.0 * self.bend_radius_m * (1.0 - math.cos(alpha))
        straight = (self.elevation_m - rise_bends) / math.sin(alpha)
        if straight <= 0:
            raise UsageError("pipe geometry: the bends alone rise more than the elevation")
        return (("lower horizontal", self.lower_horizontal_m), ("lower bend", bend),
                ("inclined straight", straight), ("upper bend", bend),
                ("upper horizontal", self.upper_horizontal_m))

    @property
    def length_m(self) -> float:
        return sum(length for _, length in self.sections)

    def slope_rad(self, s_m: np.ndarray) -> np.ndarray:
        """Slope of the invert at path length ``s_m`` (0 horizontal, rising positive)."""
        alpha = math.radians(self.incline_deg)
        edges = np.cumsum([0.0] + [length for _, length in self.sections])
        s = np.asarray(s_m, dtype=np.float64)
        slope = np.zeros_like(s)
        up = (s >= edges[1]) & (s < edges[2])
        slope[up] = (s[up] - edges[1]) / self.bend_radius_m
        slope[(s >= edges[2]) & (s < edges[3])] = alpha
        down = (s >= edges[3]) & (s < edges[4])
        slope[down] = alpha - (s[down] - edges[3]) / self.bend_radius_m
        return slope

    def clearance(self, slope_rad: np.ndarray, height_m: np.ndarray, east_m: np.ndarray,
                  hub_height_m: float = 0.0) -> Clearance:
        """Room around a vehicle ``height_m`` above the invert (measured perpendicular to the
        axis) and ``east_m`` off the pipe's vertical mid-plane, where the axis slopes at
        ``slope_rad``: straight up to the wall from the rotor plane (``hub_height_m`` above the
        vehicle's centre), and horizontally across to each side wall."""
        radius = self.diameter_m / 2.0
        offset = np.asarray(height_m, dtype=np.float64) - radius  # from the axis, towards the crown
        lateral = np.asarray(east_m, dtype=np.float64)
        inside = np.maximum(radius**2 - lateral**2, 0.0)
        up = (np.sqrt(inside) - offset) / np.maximum(np.cos(slope_rad), 1e-6) - hub_height_m
        across = np.sqrt(np.maximum(radius**2 - offset**2, 0.0))
        n = len(offset)
        walls = np.column_stack([across - lateral, across + lateral])
        return Clearance(np.maximum(up, 0.0), np.maximum(walls, 0.0), np.tile([0.0, 1.0, 0.0], (n, 1)))

    def invert_north_up(self, s_m: np.ndarray) -> np.ndarray:
        """(n, 2) north and up of the invert at path length ``s_m`` (m)."""
        grid = np.linspace(0.0, self.length_m, int(self.length_m / 0.01) + 1)
        step = np.diff(grid)
        mid = self.slope_rad(0.5 * (grid[1:] + grid[:-1]))
        north = np.concatenate([[0.0], np.cumsum(np.cos(mid) * step)])
        up = np.concatenate([[0.0], np.cumsum(np.sin(mid) * step)])
        s = np.clip(np.asarray(s_m, dtype=np.float64), 0.0, self.length_m)
        return np.column_stack([np.interp(s, grid, north), np.interp(s, grid, up)])


@dataclass(frozen=True)
class Stage:
    """A named stretch of the mission plan, seconds since boot."""

    name: str
    start_s: float
    end_s: float

    def to_dict(self) -> dict:
        return {"name": self.name, "start_s": self.start_s, "end_s": self.end_s}


@dataclass(frozen=True)
class ModeSwitch:
    """A flight-mode change written as a MODE record (ArduCopter number, name, reason)."""

    time_s: float
    number: int
    name: str
    reason: int = 1  # ModeReason: 1 = RC command / GCS


@dataclass(frozen=True)
class Scenario:
    """A whole simulated mission.

    Attributes
    ----------
    name : str
    duration_s : float
        Nominal mission length (arming to the end of the landing stage), s.
    vehicle : VehicleParams
    disturbances : DisturbanceSet
    arm_s, disarm_s, log_end_s, land_start_s : float
        Seconds since boot.
    modes : tuple of ModeSwitch
    stages : tuple of Stage
        The mission plan (documentation and truth file).
    plan : tuple of (t0_s, t1_s, s0_m, s1_m, h0_m, h1_m)
        Reference segments: from t0 to t1 the path length along the pipe goes s0 -> s1 and the
        height above the invert h0 -> h1, both on a minimum-jerk (quintic) profile.
    pipe : PipeGeometry or None
    gps : bool
        Whether the vehicle has GPS (the penstock has none).
    sensors : SensorModel
        What the controller measures (``flightlog.replay.sensors``).
    """

    name: str
    duration_s: float
    vehicle: VehicleParams
    disturbances: DisturbanceSet
    arm_s: float
    disarm_s: float
    log_end_s: float
    land_start_s: float
    modes: tuple[ModeSwitch, ...]
    stages: tuple[Stage, ...]
    plan: tuple[tuple[float, float, float, float, float, float], ...] = field(repr=False)
    pipe: PipeGeometry | None = None
    gps: bool = True
    description: str = ""
    sensors: SensorModel = field(default_factory=SensorModel)

    def reference(self, dt_s: float = DEFAULT_DT_S) -> Reference:
        """The reference on a grid of step ``dt_s`` from boot (t = 0) to the end of the log."""
        n = int(round(self.log_end_s / dt_s)) + 1
        time_s = np.arange(n) * dt_s
        s_m, h_m = _evaluate_plan(self.plan, time_s)
        if self.pipe is not None:
            invert = self.pipe.invert_north_up(s_m)
            slope = self.pipe.slope_rad(s_m)
            north = invert[:, 0] - h_m * np.sin(slope)
            up = invert[:, 1] + h_m * np.cos(slope)
            tangent = np.column_stack([np.cos(slope), np.zeros(n), -np.sin(slope)])
            clearance = self.pipe.clearance(slope, h_m, np.zeros(n), self.vehicle.rotor_hub_height_m)
        else:
            north = s_m
            up = h_m
            tangent = None
            clearance = None
        values = np.zeros((n, R_SIZE))
        values[:, R_PN] = north
        values[:, R_PN + 2] = -up
        for axis in (0, 2):
            vel = np.gradient(values[:, R_PN + axis], dt_s)
            values[:, R_VN + axis] = vel
            values[:, R_AN + axis] = np.gradient(vel, dt_s)
        values[:, R_YAW] = 0.0
        values[:, R_MODE] = MODE_POSITION
        armed = (time_s >= self.arm_s) & (time_s < self.disarm_s)
        return Reference(time_s, values, armed, tangent, clearance)

    def describe(self) -> dict:
        return {"name": self.name, "duration_s": self.duration_s, "description": self.description,
                "pipe": None if self.pipe is None else {
                    "diameter_m": self.pipe.diameter_m, "elevation_m": self.pipe.elevation_m,
                    "sections": [{"name": n, "length_m": length} for n, length in self.pipe.sections]},
                "stages": [s.to_dict() for s in self.stages], "gps": self.gps,
                "sensors": self.sensors.describe()}


def _quintic(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10.0 - 15.0 * x + 6.0 * x * x)


def _evaluate_plan(plan, time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Path length s and height h at ``time_s`` from segments (t0, t1, s0, s1, h0, h1)."""
    s = np.zeros_like(time_s)
    h = np.zeros_like(time_s)
    if not plan:
        return s, h
    s[:] = plan[0][2]
    h[:] = plan[0][4]
    for t0, t1, s0, s1, h0, h1 in plan:
        after = time_s >= t0
        x = _quintic((time_s[after] - t0) / max(t1 - t0, 1e-9))
        s[after] = s0 + (s1 - s0) * x
        h[after] = h0 + (h1 - h0) * x
    return s, h


def _timeline(duration_s: float) -> dict[str, float]:
    if not math.isfinite(duration_s) or duration_s < MIN_DURATION_S:
        raise UsageError(f"--duration must be at least {MIN_DURATION_S:.0f} s, got {duration_s}")
    takeoff = max(duration_s * 200.0 / 1500.0, 50.0)
    land = max(duration_s * 250.0 / 1500.0, 40.0)
    flight = duration_s - takeoff - land
    if flight < 60.0:
        raise UsageError(f"--duration {duration_s:.0f} s leaves no time for the flight stage")
    t_flight = ARM_TIME_S + takeoff
    t_land = t_flight + flight
    t_end = t_land + land
    return {"arm": ARM_TIME_S, "climb": ARM_TIME_S + 2.0, "pull": t_flight - PULL_UP_DURATION_S - 4.0,
            "flight": t_flight, "land": t_land, "ground": t_end - 12.0, "disarm": t_end - 5.0,
            "end": t_end + 5.0}


def _takeoff_plan(t: dict[str, float], s0: float = 0.0) -> list[tuple]:
    # until the climb the target sits below the ground, so the motors idle on the ground
    return [
        (0.0, 0.0, s0, s0, -LAND_BELOW_GROUND_M, -LAND_BELOW_GROUND_M),
        (t["climb"], t["climb"] + CLIMB_DURATION_S, s0, s0, -LAND_BELOW_GROUND_M, CLIMB_HEIGHT_M),
        (t["pull"], t["pull"] + PULL_UP_DURATION_S, s0, s0, CLIMB_HEIGHT_M, WORK_HEIGHT_M),
    ]


def _landing_plan(t: dict[str, float], s0: float = 0.0) -> list[tuple]:
    # a gradual descent to just above the ground, then the target sinks below it for touchdown
    return [(t["land"] + 2.0, t["ground"] - 3.0, s0, s0, WORK_HEIGHT_M, TOUCHDOWN_APPROACH_M),
            (t["ground"] - 3.0, t["ground"], s0, s0, TOUCHDOWN_APPROACH_M, -LAND_BELOW_GROUND_M)]


def penstock_disturbances(pipe: PipeGeometry | None = None) -> DisturbanceSet:
    """The penstock's calibrated disturbances (docs/disturbance_calibration.md): the chimney
    flow with Dryden turbulence, rotor-wash recirculation in the pipe, ceiling and wall effects,
    ground effect."""
    pipe = pipe or PipeGeometry()
    return DisturbanceSet((ChimneyUpdraft(CHIMNEY_SPEED_MPS, CHIMNEY_TURBULENCE, pipe.diameter_m / 2.0),
                           RotorWashRecirculation(pipe_diameter_m=pipe.diameter_m), PipeProximity(), GroundEffect()))


def penstock(duration_s: float = 1500.0, *, vehicle: VehicleParams | None = None,
             disturbances: DisturbanceSet | None = None, pipe: PipeGeometry | None = None,
             max_speed_mps: float = 1.5, sensors: SensorModel | None = None) -> Scenario:
    """The penstock inspection mission (see the module docstring)."""
    pipe = pipe or PipeGeometry()
    t = _timeline(duration_s)
    plan = _takeoff_plan(t)
    stages = [Stage("preflight (armed on the ground)", t["arm"], t["climb"]),
              Stage(f"climb to {CLIMB_HEIGHT_M:g} m", t["climb"], t["climb"] + CLIMB_DURATION_S),
              Stage("system checks", t["climb"] + CLIMB_DURATION_S, t["pull"]),
              Stage(f"pulled up to {WORK_HEIGHT_M:g} m", t["pull"], t["pull"] + PULL_UP_DURATION_S)]
    # traverse: out through the sections with a stop at each section end, then back
    hover_end_s = 20.0
    traverse_s = t["land"] - t["flight"] - hover_end_s
    sections = pipe.sections
    stop_s = min(15.0, 0.2 * traverse_s / (2 * len(sections)))
    moving_s = traverse_s - stop_s * 2 * len(sections)
    total_length = pipe.length_m
    # each leg is a quintic move, whose peak speed is 1.875x its mean: keep the peak at max_speed_mps
    reach = min(total_length, max_speed_mps / 1.875 * moving_s / 2.0)
    lengths = [length for _, length in sections]
    scale = reach / total_length
    legs = [length * scale for length in lengths]
    leg_time = [moving_s / 2.0 * leg / reach for leg in legs]
    time_now = t["flight"]
    s_now = 0.0
    for (name, _), leg, dt_leg in zip(sections, legs, leg_time):
        plan.append((time_now, time_now + dt_leg, s_now, s_now + leg, WORK_HEIGHT_M, WORK_HEIGHT_M))
        stages.append(Stage(f"out: {name}", time_now, time_now + dt_leg))
        time_now += dt_leg
        s_now += leg
        stages.append(Stage(f"inspect: end of {name}", time_now, time_now + stop_s))
        time_now += stop_s
    for (name, _), leg, dt_leg in reversed(list(zip(sections, legs, leg_time))):
        plan.append((time_now, time_now + dt_leg, s_now, s_now - leg, WORK_HEIGHT_M, WORK_HEIGHT_M))
        stages.append(Stage(f"back: {name}", time_now, time_now + dt_leg))
        time_now += dt_leg
        s_now -= leg
        stages.append(Stage(f"hold: start of {name}", time_now, time_now + stop_s))
        time_now += stop_s
    stages.append(Stage("hover before landing", time_now, t["land"]))
    plan += _landing_plan(t)
    stages += [Stage("land: gradual descent", t["land"], t["ground"]),
               Stage("landed", t["ground"], t["disarm"])]
    modes = (ModeSwitch(0.5, MODE_NUMBERS["LOITER"], "LOITER"),
             ModeSwitch(t["arm"] - 1.0, MODE_NUMBERS["GUIDED"], "GUIDED"),
             ModeSwitch(t["flight"], MODE_NUMBERS["AUTO"], "AUTO"),
             ModeSwitch(t["land"], MODE_NUMBERS["LAND"], "LAND"))
    if disturbances is None:
        disturbances = penstock_disturbances(pipe)
    return Scenario(
        name="penstock", duration_s=duration_s, vehicle=vehicle or preset("penstock-quad"),
        disturbances=disturbances, arm_s=t["arm"], disarm_s=t["disarm"], log_end_s=t["end"],
        land_start_s=t["land"], modes=modes, stages=tuple(stages), plan=tuple(plan), pipe=pipe, gps=False,
        sensors=PENSTOCK if sensors is None else sensors,
        description=(f"penstock inspection: {pipe.diameter_m:g} m pipe, {pipe.elevation_m:g} m elevation, "
                     f"{reach:.0f} m of {total_length:.0f} m traversed out and back"),
    )


def outdoor_wind(duration_s: float = 1500.0, *, vehicle: VehicleParams | None = None,
                 disturbances: DisturbanceSet | None = None, wind_mps: float = 9.0,
                 sensors: SensorModel | None = None) -> Scenario:
    """The paper's outdoor force-5 test: climb, hold position, land, in Dryden wind."""
    t = _timeline(duration_s)
    plan = _takeoff_plan(t) + _landing_plan(t)
    stages = (Stage("preflight (armed on the ground)", t["arm"], t["climb"]),
              Stage(f"climb to {CLIMB_HEIGHT_M:g} m", t["climb"], t["climb"] + CLIMB_DURATION_S),
              Stage("hold", t["climb"] + CLIMB_DURATION_S, t["pull"]),
              Stage(f"pulled up to {WORK_HEIGHT_M:g} m", t["pull"], t["pull"] + PULL_UP_DURATION_S),
              Stage("position hold in wind", t["flight"], t["land"]),
              Stage("land: gradual descent", t["land"], t["ground"]),
              Stage("landed", t["ground"], t["disarm"]))
    modes = (ModeSwitch(0.5, MODE_NUMBERS["LOITER"], "LOITER"),
             ModeSwitch(t["arm"] - 1.0, MODE_NUMBERS["GUIDED"], "GUIDED"),
             ModeSwitch(t["land"], MODE_NUMBERS["LAND"], "LAND"))
    if disturbances is None:
        disturbances = DisturbanceSet((DrydenWind(mean_speed_mps=wind_mps),
                                       RotorWashRecirculation(pipe_diameter_m=None), GroundEffect()))
    return Scenario(
        name="outdoor-wind", duration_s=duration_s, vehicle=vehicle or preset("penstock-quad"),
        disturbances=disturbances, arm_s=t["arm"], disarm_s=t["disarm"], log_end_s=t["end"],
        land_start_s=t["land"], modes=modes, stages=stages, plan=tuple(plan), pipe=None, gps=True,
        sensors=IDEAL if sensors is None else sensors,
        description=f"outdoor position hold in {wind_mps:g} m/s wind (Beaufort force 5) with Dryden turbulence",
    )


SCENARIOS = {"penstock": penstock, "outdoor-wind": outdoor_wind}


def scenario(name: str, duration_s: float = 1500.0, **kwargs) -> Scenario:
    """A scenario by name (``penstock`` or ``outdoor-wind``)."""
    try:
        factory = SCENARIOS[name]
    except KeyError:
        raise UsageError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
    return factory(duration_s, **kwargs)
