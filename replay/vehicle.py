"""Vehicle parameters: mass, inertia, rotors and frame, as data.

A :class:`VehicleParams` is a frozen dataclass; presets live as TOML files in
``replay/presets/`` (:func:`preset`, :func:`available_presets`), any other TOML file loads
with :func:`load_vehicle`, and :func:`vehicle_from_params` makes a best-effort vehicle from
a log's PARM values (frame, hover throttle, spin limits).

Frames and motor order follow ArduPilot's ``AP_MotorsMatrix`` (motor 1 first). Body axes
are FRD (x forward, y right, z down); a motor at angle ``a`` (degrees clockwise from the
nose, seen from above) sits at ``(L cos a, L sin a)``. Spin +1 = counter-clockwise seen from
above (its reaction torque yaws the body clockwise, i.e. positive FRD yaw).
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Mapping

import numpy as np

from flightlog.errors import UsageError

GRAVITY_MPS2 = 9.80665

#: frame name -> ((angle_deg, spin), ...) in ArduPilot motor order (AP_MotorsMatrix's
#: setup_*_matrix for that class and type); spin +1 = CCW from above. Coaxial pairs (octaquad)
#: share an angle.
FRAME_LAYOUTS: dict[str, tuple[tuple[float, int], ...]] = {
    "quad-x": ((45.0, 1), (-135.0, 1), (-45.0, -1), (135.0, -1)),
    "quad-plus": ((90.0, 1), (-90.0, 1), (0.0, -1), (180.0, -1)),
    "quad-h": ((45.0, -1), (-135.0, -1), (-45.0, 1), (135.0, 1)),
    "hexa-x": ((90.0, -1), (-90.0, 1), (-30.0, -1), (150.0, 1), (30.0, 1), (-150.0, -1)),
    "hexa-plus": ((0.0, -1), (180.0, 1), (-120.0, -1), (60.0, 1), (-60.0, 1), (120.0, -1)),
    "octa-x": ((22.5, -1), (-157.5, -1), (67.5, 1), (157.5, 1), (-22.5, 1), (-112.5, 1), (-67.5, -1), (112.5, -1)),
    "octa-plus": ((0.0, -1), (180.0, -1), (45.0, 1), (135.0, 1), (-45.0, 1), (-135.0, 1), (-90.0, -1), (90.0, -1)),
    "octaquad-x": ((45.0, 1), (-45.0, -1), (-135.0, 1), (135.0, -1), (-45.0, 1), (45.0, -1), (135.0, 1), (-135.0, -1)),
    "octaquad-plus": ((0.0, 1), (-90.0, -1), (180.0, 1), (90.0, -1), (-90.0, 1), (0.0, -1), (90.0, 1), (180.0, -1)),
}

#: ArduPilot FRAME_CLASS / FRAME_TYPE -> our frame name (only the frames we model; 3.x's FRAME
#: numbers its orientations as FRAME_TYPE does: 0 plus, 1 X, 3 H)
_AP_FRAMES = {(1, 0): "quad-plus", (1, 1): "quad-x", (1, 3): "quad-h", (2, 0): "hexa-plus", (2, 1): "hexa-x",
              (3, 0): "octa-plus", (3, 1): "octa-x", (4, 0): "octaquad-plus", (4, 1): "octaquad-x"}
#: our frame name -> (FRAME_CLASS, FRAME_TYPE)
AP_FRAME_IDS = {name: ids for ids, name in _AP_FRAMES.items()}

MAX_MOTORS = 8


def ardupilot_frame(frame_class: int, frame_type: int) -> str | None:
    """Our frame name for ArduPilot's FRAME_CLASS and FRAME_TYPE (or 3.x FRAME), None when not modelled."""
    return _AP_FRAMES.get((int(frame_class), int(frame_type)))


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body multirotor parameters (SI units).

    Attributes
    ----------
    name : str
        Label used in logs and reports.
    frame : str
        A :data:`FRAME_LAYOUTS` name: ``"quad-x"``, ``"quad-plus"``, ``"quad-h"``, ``"hexa-x"``,
        ``"hexa-plus"``, ``"octa-x"``, ``"octa-plus"``, ``"octaquad-x"``, ``"octaquad-plus"``
        (ArduPilot motor order).
    mass_kg : float
        Take-off mass including payload, kg.
    inertia_kg_m2 : tuple of 3 floats
        Principal moments of inertia (I_x, I_y, I_z) about the FRD body axes, kg m^2.
    arm_length_m : float
        Distance from the centre of mass to each rotor axis, m.
    thrust_coeff_n_s2 : float
        k_T: thrust per rotor = k_T w^2, N / (rad/s)^2.
    torque_coeff_nm_s2 : float
        k_Q: reaction torque per rotor = k_Q w^2, N m / (rad/s)^2.
    motor_time_constant_s : float
        First-order lag from commanded to actual rotor speed, s.
    rotor_speed_min_rad_s, rotor_speed_max_rad_s : float
        Rotor speed limits while armed, rad/s.
    rotor_inertia_kg_m2 : float
        J_r, rotor + propeller inertia about its axis (gyroscopic term), kg m^2.
    drag_coeff_n_s_m : float
        K_f, linear translational drag on the air-relative velocity, N s/m.
    rotor_radius_m : float
        Propeller radius, used by the ground-effect model, m.
    rate_damping_per_s : tuple of 3 floats
        Aerodynamic damping of the body rates (roll, pitch, yaw): an angular acceleration of
        ``-a * rate`` (rotor drag resisting rotation), 1/s; 0 = none.
    payload : tuple of str
        Description of what the vehicle carries (documentation only).
    rotor_drag_n_per_rad_s_mps : float
        k_h, rotor drag ("H-force", induced drag plus blade-flapping drag) of one rotor:
        ``-k_h w_i v_inplane`` with ``v_inplane`` the air-relative velocity in the rotor plane,
        N / ((rad/s) (m/s)) (Mahony, Kumar & Corke 2012, IEEE RAM 19(3), eq. 9); 0 = none.
    rotor_hub_height_m : float
        h, height of the rotor plane above the centre of mass: the H-force acting there gives
        a moment that tilts the vehicle away from the relative wind, m.
    flapping_moment_nm_per_rad_s_mps : float
        k_b, the hub-stiffness part of the blade-flapping moment of one rotor, ``k_b w_i``
        times the in-plane air-relative velocity (flapping angle proportional to the advance
        ratio, hub moment proportional to the flapping angle: Hoffmann et al. 2007, AIAA GNC
        2007-6461), N m / ((rad/s) (m/s)); 0 = none.
    inflow_thrust_gain_per_mps : float
        k_in, change of rotor thrust with axial inflow: thrust times ``1 + k_in v_z`` with
        ``v_z`` the body-down component of the air-relative velocity (descending into the wash,
        or an updraft through the rotors, raises the thrust), 1/(m/s); the linearisation of
        blade-element momentum theory about hover (``-dT/dV / T = (sigma a / 16) /
        (v_i (lambda_i + sigma a / 16))``, Leishman, *Principles of Helicopter
        Aerodynamics*, ch. 3); limited to +-30 %; 0 = none.
    """

    name: str = "penstock-quad"
    frame: str = "quad-x"
    mass_kg: float = 5.5
    inertia_kg_m2: tuple[float, float, float] = (0.20, 0.20, 0.35)
    arm_length_m: float = 0.40
    thrust_coeff_n_s2: float = 6.1e-5
    torque_coeff_nm_s2: float = 1.0e-6
    motor_time_constant_s: float = 0.04
    rotor_speed_min_rad_s: float = 100.0
    rotor_speed_max_rad_s: float = 900.0
    rotor_inertia_kg_m2: float = 1.0e-4
    drag_coeff_n_s_m: float = 0.3
    rotor_radius_m: float = 0.19
    payload: tuple[str, ...] = field(default_factory=tuple)
    rate_damping_per_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotor_drag_n_per_rad_s_mps: float = 0.0
    rotor_hub_height_m: float = 0.0
    flapping_moment_nm_per_rad_s_mps: float = 0.0
    inflow_thrust_gain_per_mps: float = 0.0

    def __post_init__(self) -> None:
        if self.frame not in FRAME_LAYOUTS:
            raise UsageError(f"vehicle {self.name!r}: unknown frame {self.frame!r}; "
                             f"known: {', '.join(FRAME_LAYOUTS)}")
        object.__setattr__(self, "inertia_kg_m2", tuple(float(v) for v in self.inertia_kg_m2))
        object.__setattr__(self, "payload", tuple(str(p) for p in self.payload))
        object.__setattr__(self, "rate_damping_per_s", tuple(float(v) for v in self.rate_damping_per_s))
        if len(self.rate_damping_per_s) != 3 or not all(v >= 0 and math.isfinite(v) for v in self.rate_damping_per_s):
            raise UsageError(f"vehicle {self.name!r}: rate_damping_per_s needs 3 values >= 0")
        positive = {
            "mass_kg": self.mass_kg, "arm_length_m": self.arm_length_m,
            "thrust_coeff_n_s2": self.thrust_coeff_n_s2, "torque_coeff_nm_s2": self.torque_coeff_nm_s2,
            "motor_time_constant_s": self.motor_time_constant_s,
            "rotor_speed_max_rad_s": self.rotor_speed_max_rad_s,
            "I_x": self.inertia_kg_m2[0], "I_y": self.inertia_kg_m2[1], "I_z": self.inertia_kg_m2[2],
        }
        for key, value in positive.items():
            if not (value > 0 and math.isfinite(value)):
                raise UsageError(f"vehicle {self.name!r}: {key} must be positive and finite, got {value!r}")
        aero = {"rotor_drag_n_per_rad_s_mps": self.rotor_drag_n_per_rad_s_mps,
                "rotor_hub_height_m": self.rotor_hub_height_m,
                "flapping_moment_nm_per_rad_s_mps": self.flapping_moment_nm_per_rad_s_mps,
                "inflow_thrust_gain_per_mps": self.inflow_thrust_gain_per_mps}
        for key, value in aero.items():
            if not (value >= 0 and math.isfinite(value)):
                raise UsageError(f"vehicle {self.name!r}: {key} must be >= 0 and finite, got {value!r}")
        if not 0 <= self.rotor_speed_min_rad_s < self.rotor_speed_max_rad_s:
            raise UsageError(f"vehicle {self.name!r}: need 0 <= rotor_speed_min_rad_s < rotor_speed_max_rad_s")
        if self.hover_throttle >= 1.0:
            raise UsageError(f"vehicle {self.name!r}: cannot hover (weight {self.weight_n:.1f} N exceeds "
                             f"maximum thrust {self.max_thrust_n:.1f} N)")

    # ------------------------------------------------------------- derived
    @property
    def n_motors(self) -> int:
        return len(FRAME_LAYOUTS[self.frame])

    @property
    def weight_n(self) -> float:
        """m g, N."""
        return self.mass_kg * GRAVITY_MPS2

    @property
    def max_thrust_n(self) -> float:
        """Total thrust with every rotor at its maximum speed, N."""
        return self.n_motors * self.thrust_coeff_n_s2 * self.rotor_speed_max_rad_s**2

    @property
    def hover_throttle(self) -> float:
        """Thrust fraction that hovers (ArduPilot MOT_THST_HOVER with a linearised thrust curve)."""
        return self.weight_n / self.max_thrust_n

    @property
    def hover_rotor_speed_rad_s(self) -> float:
        """Rotor speed at which the rotors together carry the weight, rad/s."""
        return math.sqrt(self.weight_n / (self.n_motors * self.thrust_coeff_n_s2))

    def motor_geometry(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x_m, y_m, spin) per motor in ArduPilot order; FRD body frame, spin +1 = CCW."""
        layout = FRAME_LAYOUTS[self.frame]
        angles = np.radians([a for a, _ in layout])
        x_m = self.arm_length_m * np.cos(angles)
        y_m = self.arm_length_m * np.sin(angles)
        spin = np.array([s for _, s in layout], dtype=np.float64)
        return x_m, y_m, spin

    def with_changes(self, **changes) -> "VehicleParams":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        out = dataclasses.asdict(self)
        out["inertia_kg_m2"] = list(self.inertia_kg_m2)
        out["payload"] = list(self.payload)
        out["rate_damping_per_s"] = list(self.rate_damping_per_s)
        out["hover_throttle"] = self.hover_throttle
        out["hover_rotor_speed_rad_s"] = self.hover_rotor_speed_rad_s
        return out


# --------------------------------------------------------------------- loading
_FIELDS = {f.name for f in dataclasses.fields(VehicleParams)}


def vehicle_from_mapping(data: Mapping, *, origin: str = "mapping") -> VehicleParams:
    """Build a :class:`VehicleParams` from a dict (TOML table); unknown keys are an error."""
    unknown = sorted(set(data) - _FIELDS)
    if unknown:
        raise UsageError(f"{origin}: unknown vehicle keys {', '.join(unknown)}; known: {', '.join(sorted(_FIELDS))}")
    values = dict(data)
    if "inertia_kg_m2" in values:
        inertia = tuple(values["inertia_kg_m2"])
        if len(inertia) != 3:
            raise UsageError(f"{origin}: inertia_kg_m2 needs 3 values, got {len(inertia)}")
        values["inertia_kg_m2"] = inertia
    if "payload" in values:
        values["payload"] = tuple(values["payload"])
    if "rate_damping_per_s" in values:
        values["rate_damping_per_s"] = tuple(values["rate_damping_per_s"])
    return VehicleParams(**values)


def vehicle_to_toml(vehicle: VehicleParams, comments: Mapping[str, str] | None = None, header: str = "") -> str:
    """``vehicle`` as TOML that :func:`load_vehicle` reads back (``comments``: field -> a comment
    written above it, e.g. where the value came from; ``header``: comment lines on top)."""
    comments = comments or {}
    lines = [f"# {line}" for line in header.splitlines()] if header else []
    for f in dataclasses.fields(VehicleParams):
        value = getattr(vehicle, f.name)
        if f.name in comments:
            lines += [f"# {line}" for line in str(comments[f.name]).splitlines()]
        if isinstance(value, str):
            text = '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
        elif isinstance(value, (tuple, list)):
            items = ('"' + str(v).replace('"', '\\"') + '"' if isinstance(v, str) else repr(float(v)) for v in value)
            text = "[" + ", ".join(items) + "]"
        else:
            text = repr(float(value))
        lines.append(f"{f.name} = {text}")
    return "\n".join(lines) + "\n"


def load_vehicle(path: str | Path) -> VehicleParams:
    """Read a vehicle TOML file (keys = :class:`VehicleParams` field names)."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"{p}: cannot read vehicle file ({exc.strerror or exc})") from exc
    except tomllib.TOMLDecodeError as exc:
        raise UsageError(f"{p}: not valid TOML ({exc})") from exc
    table = data["vehicle"] if isinstance(data.get("vehicle"), dict) else data  # [vehicle] table optional
    return vehicle_from_mapping(table, origin=str(p))


def available_presets() -> list[str]:
    """Names of the shipped presets (``penstock-quad``, ``generic-quad-x``, ``hexa-x``)."""
    folder = resources.files("flightlog.replay") / "presets"
    return sorted(p.name[:-5].replace("_", "-") for p in folder.iterdir() if p.name.endswith(".toml"))


def preset(name: str = "penstock-quad") -> VehicleParams:
    """A shipped preset by name (``available_presets()`` lists them)."""
    file_name = name.replace("-", "_") + ".toml"
    resource = resources.files("flightlog.replay") / "presets" / file_name
    if not resource.is_file():
        raise UsageError(f"unknown vehicle preset {name!r}; known: {', '.join(available_presets())}")
    return vehicle_from_mapping(tomllib.loads(resource.read_text(encoding="utf-8")), origin=f"preset {name}")


#: PARM names under which ``flightlog simulate`` records its vehicle (not ArduPilot parameters)
SIM_PARAMS: dict[str, str] = {
    "FLOG_MASS": "mass_kg", "FLOG_IXX": "I_x", "FLOG_IYY": "I_y", "FLOG_IZZ": "I_z",
    "FLOG_ARM": "arm_length_m", "FLOG_KT": "thrust_coeff_n_s2", "FLOG_KQ": "torque_coeff_nm_s2",
    "FLOG_MOT_TC": "motor_time_constant_s", "FLOG_WMIN": "rotor_speed_min_rad_s",
    "FLOG_WMAX": "rotor_speed_max_rad_s", "FLOG_JR": "rotor_inertia_kg_m2", "FLOG_KF": "drag_coeff_n_s_m",
    "FLOG_PROP_R": "rotor_radius_m",
}
#: optional FLOG_* entries (rotor aerodynamics; logs written before them lack them: 0 = none)
SIM_AERO_PARAMS: dict[str, str] = {
    "FLOG_RDRAG": "rotor_drag_n_per_rad_s_mps", "FLOG_HUB_H": "rotor_hub_height_m",
    "FLOG_FLAP": "flapping_moment_nm_per_rad_s_mps", "FLOG_INFLOW": "inflow_thrust_gain_per_mps",
}


def vehicle_as_params(vehicle: VehicleParams) -> dict[str, float]:
    """The ``FLOG_*`` parameters that record ``vehicle`` in a simulated log's PARM."""
    values = vehicle.to_dict()
    out = {}
    for name, key in SIM_PARAMS.items():
        if key.startswith("I_"):
            out[name] = float(vehicle.inertia_kg_m2["xyz".index(key[2])])
        else:
            out[name] = float(values[key])
    for name, key in SIM_AERO_PARAMS.items():
        if values[key]:
            out[name] = float(values[key])
    return out


def _vehicle_from_sim_params(params: Mapping[str, float], frame: str, name: str) -> VehicleParams:
    values: dict = {"name": name, "frame": frame}
    inertia = [0.0, 0.0, 0.0]
    for pname, key in SIM_PARAMS.items():
        value = float(params[pname])
        if key.startswith("I_"):
            inertia["xyz".index(key[2])] = value
        else:
            values[key] = value
    values["inertia_kg_m2"] = tuple(inertia)
    for pname, key in SIM_AERO_PARAMS.items():
        if pname in params:
            values[key] = float(params[pname])
    return VehicleParams(**values)


def vehicle_from_params(params: Mapping[str, float], base: VehicleParams | None = None) -> tuple[VehicleParams, list[str]]:
    """Best-effort vehicle from a log's PARM values.

    A log written by ``flightlog simulate`` records its vehicle in ``FLOG_*`` parameters, which
    give it back exactly. Otherwise mass, inertia and rotor constants cannot be known from
    parameters; they come from ``base`` (the ``generic-quad-x`` preset by default, a typical
    ArduPilot quad for which default-like gains are a sensible tune). From the log: the frame
    (FRAME_CLASS / FRAME_TYPE), the hover throttle MOT_THST_HOVER (sets k_T so the base mass
    hovers at that thrust fraction) and MOT_SPIN_MIN (the minimum rotor speed as that fraction
    of the maximum).

    Returns
    -------
    (VehicleParams, list of str)
        The vehicle and one note per assumption made.
    """
    notes: list[str] = []
    fclass0, ftype0 = params.get("FRAME_CLASS"), params.get("FRAME_TYPE")
    if all(name in params for name in SIM_PARAMS):
        frame = _AP_FRAMES.get((int(fclass0 or 1), int(ftype0 if ftype0 is not None else 1)), "quad-x")
        return _vehicle_from_sim_params(params, frame, "simulated vehicle (from log FLOG_* PARM)"), notes
    vehicle = base or preset("generic-quad-x")
    changes: dict = {"name": f"{vehicle.name} (from log PARM)"}
    fclass, ftype = params.get("FRAME_CLASS"), params.get("FRAME_TYPE")
    if fclass is not None:
        key = (int(fclass), int(ftype if ftype is not None else 1))
        frame = _AP_FRAMES.get(key)
        if frame is None:
            notes.append(f"FRAME_CLASS={key[0]} FRAME_TYPE={key[1]} is not modelled; using {vehicle.frame}")
        else:
            changes["frame"] = frame
    else:
        notes.append(f"no FRAME_CLASS in the log; using {vehicle.frame}")
    n_motors = len(FRAME_LAYOUTS[changes.get("frame", vehicle.frame)])
    hover = params.get("MOT_THST_HOVER")
    if hover is not None and 0.05 <= float(hover) <= 0.9:
        max_thrust = vehicle.weight_n / float(hover)
        changes["thrust_coeff_n_s2"] = max_thrust / (n_motors * vehicle.rotor_speed_max_rad_s**2)
    else:
        k_t = vehicle.thrust_coeff_n_s2 * vehicle.n_motors / n_motors
        changes["thrust_coeff_n_s2"] = k_t
        notes.append("no usable MOT_THST_HOVER; rotor thrust coefficient kept from the base vehicle")
    spin_min = params.get("MOT_SPIN_MIN")
    if spin_min is not None and 0.0 <= float(spin_min) < 0.5:
        changes["rotor_speed_min_rad_s"] = float(spin_min) * vehicle.rotor_speed_max_rad_s
    notes.append(f"mass, inertia and rotor constants from the {vehicle.name} preset (not in the log)")
    return dataclasses.replace(vehicle, **changes), notes
