"""Robustness re-runs: a controller comparison repeated with the plant off by stated amounts.

A :class:`PlantVariant` changes the simulated vehicle (mass, inertia, motor lag) and the
measurement delay while the controllers keep the nominal vehicle they were tuned for and know
(the hybrid's model, the cascade's hover throttle). :data:`STANDARD_VARIANTS` are the ones the
design asks for: mass -20 % / +20 %, inertia -40 % / +40 % (all three axes), motor lag x2 and
20 ms more delay. :func:`rerun` flies a scenario with every controller under every variant on the
same seeds (so each variant's controllers are paired by seed) and :func:`rank` says, per phase
and axis, which controller has the lower median error and whether that ranking holds under
every variant.

Each variant's vehicle differs from the nominal by exactly the stated factors (tested); the mass
change keeps the rotors, so the heavier vehicle hovers at a higher throttle.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Callable, Iterable, Sequence

import numpy as np

from flightlog.replay.variants import (  # noqa: F401 - re-exported
    NOMINAL, STANDARD_VARIANTS, PlantVariant, parse_variant, parse_variants,
)


# ---------------------------------------------------------------------------- re-runs and ranking

@dataclass(frozen=True)
class Cell:
    """One (variant, controller, phase, axis): the per-seed mean absolute errors."""

    variant: str
    controller: str
    phase: str
    axis: str
    unit: str
    values: tuple[float, ...]

    @property
    def median(self) -> float:
        finite = [v for v in self.values if np.isfinite(v)]
        return float(np.median(finite)) if finite else float("nan")


@dataclass(frozen=True)
class Ranking:
    """Per (phase, axis): the controllers from lowest median error, under each variant."""

    phase: str
    axis: str
    unit: str
    order: dict  # variant -> tuple of controllers
    medians: dict  # variant -> {controller: median}
    wins: dict  # variant -> {controller: seeds on which it had the lowest error}

    @property
    def holds(self) -> bool:
        """True when the nominal winner wins under every variant."""
        winners = {order[0] for order in self.order.values() if order}
        return len(winners) == 1

    def to_dict(self) -> dict:
        return {"phase": self.phase, "axis": self.axis, "unit": self.unit, "holds": self.holds,
                "order": {k: list(v) for k, v in self.order.items()}, "medians": self.medians, "wins": self.wins}


@dataclass(frozen=True)
class RobustnessResult:
    """Every cell of a re-run comparison and its rankings."""

    scenario: str
    tuning: str
    seeds: tuple[int, ...]
    controllers: tuple[str, ...]
    variants: tuple[PlantVariant, ...]
    cells: tuple[Cell, ...]
    rankings: tuple[Ranking, ...]
    tunings: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return {"schema": "flightlog.robustness/1", "scenario": self.scenario, "tuning": self.tuning,
                "seeds": list(self.seeds), "controllers": list(self.controllers),
                "variants": [v.describe() for v in self.variants],
                "method": ("each controller flies the scenario on the same seeds under every plant variant; the "
                           "controllers keep the nominal vehicle (tuned for it); per phase and axis the "
                           "controllers are ranked by the median over seeds of the mean absolute tracking error; "
                           "a ranking holds when the nominal winner wins under every variant"),
                "rankings": [r.to_dict() for r in self.rankings],
                "cells": [dataclasses.asdict(c) for c in self.cells], "tunings": self.tunings}


def rank(cells: Iterable[Cell], variants: Sequence[PlantVariant], controllers: Sequence[str]) -> tuple[Ranking, ...]:
    """:class:`Ranking` per (phase, axis) present for every controller under every variant."""
    by_key: dict[tuple[str, str], dict[tuple[str, str], Cell]] = {}
    for c in cells:
        by_key.setdefault((c.phase, c.axis), {})[(c.variant, c.controller)] = c
    out = []
    for (phase, axis), group in by_key.items():
        if any((v.name, name) not in group for v in variants for name in controllers):
            continue
        order, medians, wins = {}, {}, {}
        for v in variants:
            meds = {name: group[(v.name, name)].median for name in controllers}
            order[v.name] = tuple(sorted(controllers, key=lambda name: (not np.isfinite(meds[name]), meds[name])))
            medians[v.name] = meds
            stacked = np.array([group[(v.name, name)].values for name in controllers], dtype=np.float64)
            best = np.argmin(np.where(np.isfinite(stacked), stacked, np.inf), axis=0)
            wins[v.name] = {name: int(np.sum(best == i)) for i, name in enumerate(controllers)}
        unit = next(iter(group.values())).unit
        out.append(Ranking(phase, axis, unit, order, medians, wins))
    return tuple(out)


Flyer = Callable[[str, PlantVariant, int], dict]


def rerun(fly_one: Flyer, *, scenario: str, tuning: str, controllers: Sequence[str],
          variants: Sequence[PlantVariant], seeds: Sequence[int], tunings: dict | None = None) -> RobustnessResult:
    """Fly every (variant, controller, seed) with ``fly_one(controller, variant, seed)``, which
    returns ``{(phase, axis): (mean_abs_error, unit)}``, and rank the results."""
    collected: dict[tuple[str, str, str, str], list[float]] = {}
    units: dict[tuple[str, str], str] = {}
    for v in variants:
        for name in controllers:
            for seed in seeds:
                for (phase, axis), (value, unit) in fly_one(name, v, seed).items():
                    collected.setdefault((v.name, name, phase, axis), []).append(float(value))
                    units[(phase, axis)] = unit
    cells = tuple(Cell(vn, name, phase, axis, units[(phase, axis)], tuple(vals))
                  for (vn, name, phase, axis), vals in collected.items())
    return RobustnessResult(scenario, tuning, tuple(seeds), tuple(controllers), tuple(variants), cells,
                            rank(cells, variants, controllers), tunings or {})


def rerun_scenario(scenario, *, controllers: Sequence[str], variants: Sequence[PlantVariant] = STANDARD_VARIANTS,
                   seeds: Sequence[int] = (1, 2, 3), tuning: str = "matched", use_cache: bool = True,
                   on_run: Callable[[str, PlantVariant, int], None] | None = None) -> RobustnessResult:
    """:func:`rerun` on a scenario (``flightlog.replay.scenarios.Scenario``): every controller
    tuned (``tuning``) for the nominal vehicle in the nominal environment, then flown on every
    variant's plant and sensors, scored over the truth phases."""
    from flightlog.replay.mission import fly, mission_metrics
    from flightlog.replay.registry import canonical_name
    from flightlog.replay.tuning import environment_of

    env = environment_of(scenario)
    names = tuple(dict.fromkeys(canonical_name(c) for c in controllers))
    tunings: dict = {}

    def fly_one(name: str, variant: PlantVariant, seed: int) -> dict:
        if on_run is not None:
            on_run(name, variant, seed)
        varied = dataclasses.replace(scenario, sensors=variant.sensors(scenario.sensors))
        mission = fly(varied, name, seed=seed, tuning=tuning, tuning_env=env, use_cache=use_cache,
                      plant=None if variant.nominal else variant.plant(scenario.vehicle))
        tunings[name] = mission.truth["tuning"]
        return mission_metrics(mission)

    return rerun(fly_one, scenario=scenario.name, tuning=tuning, controllers=names, variants=variants, seeds=seeds,
                 tunings=tunings)


def format_result(result: RobustnessResult) -> str:
    """The re-run as text: per phase and axis the medians under each variant, the order, and
    whether the nominal ranking holds."""
    lines = [f"robustness re-run: {result.scenario}, tuning {result.tuning}, seeds "
             f"{', '.join(map(str, result.seeds))}; controllers keep the nominal vehicle",
             "variants: " + ", ".join(v.name for v in result.variants), ""]
    names = result.controllers
    width = max(12, *(len(v.name) for v in result.variants))
    for r in sorted(result.rankings, key=lambda r: (_PHASE_ORDER.get(r.phase, 9), _AXIS_ORDER.get(r.axis, 99))):
        lines.append(f"{r.phase} / {r.axis} [{r.unit}]: median mean |error| over seeds; "
                     + ("ranking holds" if r.holds else "RANKING CHANGES"))
        lines.append("  " + "variant".ljust(width) + "".join(f"{n:>14s}" for n in names) + "   best (seeds won)")
        for v in result.variants:
            meds = r.medians[v.name]
            best = r.order[v.name][0]
            lines.append("  " + v.name.ljust(width) + "".join(f"{meds[n]:14.4g}" for n in names)
                         + f"   {best} ({r.wins[v.name][best]}/{len(result.seeds)})")
        lines.append("")
    held = sum(r.holds for r in result.rankings)
    lines.append(f"{held} of {len(result.rankings)} rankings hold under every variant")
    return "\n".join(lines) + "\n"


_PHASE_ORDER = {"takeoff": 0, "flight": 1, "land": 2}
_AXIS_ORDER = {a: i for i, a in enumerate(("x", "y", "z", "alt", "roll", "pitch", "yaw"))}
