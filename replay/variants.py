"""Plant variants: the simulated vehicle off by stated amounts (mass, inertia, motor lag, delay).

A :class:`PlantVariant` changes the simulated vehicle (mass, inertia, motor lag) and the
measurement delay while the controller keeps the nominal vehicle. :data:`STANDARD_VARIANTS` are
the design's: mass -20 % / +20 %, inertia -40 % / +40 % (all three axes), motor lag x2 and 20 ms
more delay. The robustness re-runs (:mod:`flightlog.replay.robustness`) fly them, and the
tuning-parity procedure (:mod:`flightlog.replay.tuning`) accepts only gains that fly them.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

from flightlog.errors import UsageError
from flightlog.replay.sensors import SensorModel
from flightlog.replay.vehicle import VehicleParams


@dataclass(frozen=True)
class PlantVariant:
    """The plant off by stated amounts (factors of the nominal values; delay added).

    Attributes
    ----------
    name : str
        ``"nominal"``, ``"mass+20%"``, ``"inertia-40%"``, ``"motor-lag x2"``, ``"delay+20ms"``, ...
    mass_factor, inertia_factor, motor_lag_factor : float
    extra_delay_s : float
    """

    name: str
    mass_factor: float = 1.0
    inertia_factor: float = 1.0
    motor_lag_factor: float = 1.0
    extra_delay_s: float = 0.0

    def __post_init__(self) -> None:
        for key in ("mass_factor", "inertia_factor", "motor_lag_factor"):
            if not getattr(self, key) > 0:
                raise UsageError(f"plant variant {self.name!r}: {key} must be positive")
        if self.extra_delay_s < 0:
            raise UsageError(f"plant variant {self.name!r}: the extra delay must be >= 0")

    @property
    def nominal(self) -> bool:
        return (self.mass_factor, self.inertia_factor, self.motor_lag_factor, self.extra_delay_s) == (1.0, 1.0, 1.0, 0.0)

    def plant(self, vehicle: VehicleParams) -> VehicleParams:
        """The varied vehicle (name says so)."""
        if self.nominal:
            return vehicle
        return dataclasses.replace(
            vehicle, name=f"{vehicle.name} ({self.name})", mass_kg=vehicle.mass_kg * self.mass_factor,
            inertia_kg_m2=tuple(i * self.inertia_factor for i in vehicle.inertia_kg_m2),
            motor_time_constant_s=vehicle.motor_time_constant_s * self.motor_lag_factor)

    def sensors(self, model: SensorModel) -> SensorModel:
        return model.with_delay(self.extra_delay_s) if self.extra_delay_s else model

    def describe(self) -> dict:
        return dataclasses.asdict(self)


NOMINAL = PlantVariant("nominal")
STANDARD_VARIANTS = (
    NOMINAL,
    PlantVariant("mass-20%", mass_factor=0.8), PlantVariant("mass+20%", mass_factor=1.2),
    PlantVariant("inertia-40%", inertia_factor=0.6), PlantVariant("inertia+40%", inertia_factor=1.4),
    PlantVariant("motor-lag x2", motor_lag_factor=2.0), PlantVariant("delay+20ms", extra_delay_s=0.02),
)

_VARIANT_RE = re.compile(r"^(mass|inertia)([+-])(\d+(?:\.\d+)?)%$|^motor-lag[ x]*x?(\d+(?:\.\d+)?)$|^delay\+(\d+(?:\.\d+)?)ms$")


def parse_variant(text: str) -> PlantVariant:
    """``"mass+20%"``, ``"inertia-40%"``, ``"motor-lag x2"`` (or ``motor-lagx2``), ``"delay+20ms"``,
    ``"nominal"`` -> a :class:`PlantVariant`."""
    item = text.strip().lower()
    if item == "nominal":
        return NOMINAL
    m = _VARIANT_RE.match(item)
    if not m:
        raise UsageError(f"unknown plant variant {text!r}; e.g. mass+20%, inertia-40%, motor-lag x2, delay+20ms")
    if m.group(1):
        amount = float(m.group(3)) / 100.0
        factor = 1.0 + amount if m.group(2) == "+" else 1.0 - amount
        if factor <= 0:
            raise UsageError(f"plant variant {text!r}: leaves nothing of the {m.group(1)}")
        name = f"{m.group(1)}{m.group(2)}{m.group(3)}%"
        return PlantVariant(name, **{f"{m.group(1)}_factor": factor})
    if m.group(4):
        return PlantVariant(f"motor-lag x{m.group(4)}", motor_lag_factor=float(m.group(4)))
    return PlantVariant(f"delay+{m.group(5)}ms", extra_delay_s=float(m.group(5)) / 1000.0)


def parse_variants(text: str | None) -> tuple[PlantVariant, ...]:
    """``"standard"`` (or None) -> :data:`STANDARD_VARIANTS`; else a comma-separated list (the
    nominal plant is always first)."""
    if text is None or text.strip().lower() == "standard":
        return STANDARD_VARIANTS
    variants = [parse_variant(part) for part in text.split(",") if part.strip()]
    names = [v.name for v in variants]
    out = [NOMINAL] + [v for i, v in enumerate(variants) if not v.nominal and v.name not in names[:i]]
    return tuple(out)
