"""The parameter table of a log: every parameter with its value, default where the log carries it,
and every change, marking those made in flight.

* values: the log's final value of each parameter (``FlightLog.params``) and the first one
  logged;
* defaults: ``PARM.Default`` (ArduPilot 4.3+; NaN there means the firmware did not say). A value
  is non-default when it differs from its default by more than float32 rounding
  (``1e-6`` relative); logs without defaults say so and mark nothing;
* changes: ``FlightLog.param_changes`` with the old value (the first value of each parameter is
  no change), each with the flight it happened in (armed interval) or ``None`` on the ground;
* what made a change: ``housekeeping`` (values the firmware itself rewrites: ``STAT_*`` counters,
  barometer ground pressure / temperature), ``learned`` (``MOT_THST_HOVER`` with
  ``MOT_HOVER_LEARN`` = 2, ``COMPASS_OFS*`` with ``COMPASS_LEARN`` set, ``INS_GYROFFS_*`` at a
  gyro calibration), else ``set`` (by a person or a script: the changes worth a highlight).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
import pandas as pd

from flightlog.ardupilot import int_setting, non_finite_params, non_finite_params_note
from flightlog.evaluation.logseries import clean_dict, frame_of
from flightlog.log import FlightLog

#: relative difference beyond which a value differs from its default (float32 rounding)
DEFAULT_TOLERANCE = 1e-6
_HOUSEKEEPING = re.compile(r"^(STAT_|BARO\d?_GND_|GND_ABS_PRESS|GND_TEMP|GND_ALT_OFFSET|BARO_GND_|SYSID_SW_MREV$)")
_GYRO_OFFSETS = re.compile(r"^INS_GYR\d?OFFS_[XYZ]$|^INS_GYROFFS_[XYZ]$")
_COMPASS_OFFSETS = re.compile(r"^COMPASS_OFS\d?_[XYZ]$")


def change_kind(name: str, params) -> str:
    """``housekeeping``, ``learned`` or ``set`` for a change of parameter ``name`` (see the
    module docstring)."""
    if _HOUSEKEEPING.match(name):
        return "housekeeping"
    if name == "MOT_THST_HOVER" and int_setting(params, "MOT_HOVER_LEARN") == 2:
        return "learned"
    if _COMPASS_OFFSETS.match(name) and int_setting(params, "COMPASS_LEARN") > 0:
        return "learned"
    if _GYRO_OFFSETS.match(name):
        return "learned"
    return "set"


@dataclass(frozen=True)
class ParameterChange:
    """One change of a parameter: time (s since boot), old -> new, the flight it happened in
    (None: on the ground), and what made it."""

    time_s: float
    name: str
    old: float
    new: float
    flight: int | None
    kind: str

    @property
    def in_flight(self) -> bool:
        return self.flight is not None

    def to_dict(self) -> dict:
        return clean_dict({"time_s": self.time_s, "name": self.name, "old": self.old, "new": self.new,
                           "flight": self.flight, "in_flight": self.in_flight, "kind": self.kind})


@dataclass(frozen=True)
class ParameterRow:
    """One parameter: final and first value, default (None unknown), and its changes."""

    name: str
    value: float
    first_value: float
    default: float | None
    non_default: bool | None
    changes: int
    changed_in_flight: bool

    def to_dict(self) -> dict:
        return clean_dict(dict(self.__dict__))


@dataclass(frozen=True, eq=False)
class ParameterTable:
    """Every parameter of a log (sorted by name), every change, and whether the log carries
    defaults (``has_defaults``; non-default marks exist only then)."""

    rows: tuple[ParameterRow, ...]
    changes: tuple[ParameterChange, ...]
    has_defaults: bool
    source: str
    note: str = ""

    @property
    def non_default(self) -> tuple[ParameterRow, ...]:
        return tuple(r for r in self.rows if r.non_default)

    @property
    def changed_in_flight(self) -> tuple[ParameterChange, ...]:
        return tuple(c for c in self.changes if c.in_flight and c.kind != "housekeeping")

    def row(self, name: str) -> ParameterRow | None:
        return next((r for r in self.rows if r.name == name), None)

    def to_dict(self) -> dict:
        return {"source": self.source, "has_defaults": self.has_defaults, "note": self.note,
                "count": len(self.rows), "non_default_count": len(self.non_default),
                "changed_in_flight_count": len(self.changed_in_flight),
                "rows": [r.to_dict() for r in self.rows], "changes": [c.to_dict() for c in self.changes]}

    def to_frame(self) -> pd.DataFrame:
        columns = ["name", "value", "first_value", "default", "non_default", "changes", "changed_in_flight"]
        return pd.DataFrame([{c: getattr(r, c) for c in columns} for r in self.rows], columns=columns)

    def changes_frame(self) -> pd.DataFrame:
        columns = ["time_s", "name", "old", "new", "flight", "kind"]
        return pd.DataFrame([{c: getattr(ch, c) for c in columns} for ch in self.changes], columns=columns)


def log_defaults(log: FlightLog) -> dict[str, float]:
    """Parameter -> default from ``PARM.Default`` (4.3+; unknown defaults left out)."""
    parm = frame_of(log, "PARM")
    if parm is None or "Default" not in parm.columns or "Name" not in parm.columns:
        return {}
    names = parm["Name"].astype(str).to_numpy()
    defaults = parm["Default"].to_numpy(dtype=np.float64)
    out: dict[str, float] = {}
    for n, d in zip(names, defaults):
        if math.isfinite(d):
            out[n] = float(d)
    return out


def differs(value: float, default: float, tolerance: float = DEFAULT_TOLERANCE) -> bool:
    """True when ``value`` differs from ``default`` by more than ``tolerance`` relative."""
    return abs(value - default) > tolerance * max(1.0, abs(default))


def _flight_at(time_s: float, intervals: Sequence[tuple[int, float, float]]) -> int | None:
    return next((i for i, a, b in intervals if a <= time_s <= b), None)


def parameter_table(log: FlightLog, flights: Iterable = ()) -> ParameterTable:
    """The parameter table of ``log``; ``flights`` (``Flight`` objects) place changes in flights."""
    intervals = [(f.index, f.start_s, f.end_s) for f in flights]
    defaults = log_defaults(log)
    first: dict[str, float] = {}
    counts: dict[str, int] = {}
    in_flight: set[str] = set()
    changes = []
    for c in log.param_changes:
        if c.old is None:
            first.setdefault(c.name, c.new)
            continue
        first.setdefault(c.name, c.old)
        kind = change_kind(c.name, log.params)
        flight = _flight_at(c.time_s, intervals)
        changes.append(ParameterChange(c.time_s, c.name, float(c.old), float(c.new), flight, kind))
        counts[c.name] = counts.get(c.name, 0) + 1
        if flight is not None and kind != "housekeeping":
            in_flight.add(c.name)
    rows = []
    for name in sorted(log.params):
        value = float(log.params[name])
        default = defaults.get(name)
        rows.append(ParameterRow(name, value, float(first.get(name, value)), default,
                                 None if default is None else differs(value, default), counts.get(name, 0),
                                 name in in_flight))
    source = "PARAM_VALUE" if log.source.format == "tlog" else "PARM"
    note = "" if defaults else ("the log carries no parameter defaults (PARM.Default: ArduPilot 4.3+): "
                                "non-default values cannot be marked")
    if not rows:
        note = "no parameters in the log"
    bad = non_finite_params_note(non_finite_params(log.params))
    if bad:
        note = f"{note}; parameters {bad}" if note else f"parameters {bad}"
    return ParameterTable(tuple(rows), tuple(changes), bool(defaults), source, note)
