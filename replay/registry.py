"""The one table of replay controllers: names, the spellings users may type, factories, gains.

Every place that turns a name into a controller -- ``flightlog simulate --controller``,
``flightlog replay --controller``, ``report --replay``, ``batch --replay``, the mission and the
log replay -- goes through :func:`canonical_name` / :func:`parse_controller_list` and
:func:`make_controller`; every place that records a run's gains uses :func:`controller_gains`.

A controller's *name* is its run label in results and JSON (``hybrid``, ``cascade_pid``);
aliases are the other accepted spellings (``hybrid-abs``, ``cascade-pid``, ``cascade``),
matched case-insensitively.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Mapping

from flightlog.errors import UsageError
from flightlog.replay.controllers.as_flown import AsFlown
from flightlog.replay.controllers.base import Controller, flat_gains
from flightlog.replay.controllers.cascade_pid import CascadeGains, CascadePID
from flightlog.replay.controllers.hybrid_abs import HybridABS
from flightlog.replay.names import CONTROLLER_SPELLINGS, spelling_table
from flightlog.replay.vehicle import VehicleParams

@dataclass(frozen=True)
class ControllerSpec:
    """One replay controller.

    Attributes
    ----------
    name : str
        Run label (results, JSON, batch store).
    aliases : tuple of str
        Other accepted spellings (the command line shows the first one).
    description : str
        One line for help texts.
    factory : callable
        ``factory(vehicle, params)`` -> Controller; ``params`` are the log's PARM values or None.
    """

    name: str
    aliases: tuple[str, ...]
    description: str
    factory: Callable[[VehicleParams, Mapping[str, float] | None], Controller]

    @property
    def spelling(self) -> str:
        """How help texts and messages write the name (the first alias, else the name)."""
        return self.aliases[0] if self.aliases else self.name


def _as_flown(vehicle: VehicleParams, params: Mapping[str, float] | None) -> Controller:
    return AsFlown.from_log_params(vehicle, params) if params else AsFlown(vehicle)


def _cascade(vehicle: VehicleParams, params: Mapping[str, float] | None) -> Controller:
    if params:
        gains, _ = CascadeGains.from_params(params)
        return CascadePID(vehicle, gains)
    return CascadePID(vehicle)


CONTROLLERS: dict[str, ControllerSpec] = {spec.name: spec for spec in (
    ControllerSpec("hybrid", CONTROLLER_SPELLINGS["hybrid"],
                   "adaptive backstepping attitude + PID position (the paper's)", lambda vehicle, params: HybridABS(vehicle)),
    ControllerSpec("cascade_pid", CONTROLLER_SPELLINGS["cascade_pid"],
                   "ArduPilot-structured cascade PID with the log's ATC_*/PSC_* gains (4.5 defaults otherwise)",
                   _cascade),
    ControllerSpec("as_flown", CONTROLLER_SPELLINGS["as_flown"],
                   "ArduPilot's controllers as the log flew them (its PARM per firmware generation)", _as_flown),
)}

_BY_SPELLING = spelling_table()


def known_spellings() -> str:
    """``"hybrid, cascade-pid"``: the names as help texts and error messages write them."""
    return ", ".join(spec.spelling for spec in CONTROLLERS.values())


def canonical_name(text: str) -> str:
    """The run name for a spelling (``"Cascade-PID"`` -> ``"cascade_pid"``).

    Raises
    ------
    flightlog.errors.UsageError
        Unknown name; the message lists the known ones.
    """
    name = _BY_SPELLING.get(str(text).strip().lower())
    if name is None:
        raise UsageError(f"unknown controller {text!r}; known: {known_spellings()}")
    return name


def parse_controller_list(text: str | None) -> tuple[str, ...]:
    """``"hybrid,cascade-pid"`` -> ``("hybrid", "cascade_pid")``: comma-separated, repeats and
    empty items dropped, first-seen order; ``None`` or empty text -> ``()``."""
    if not text:
        return ()
    names = (canonical_name(item) for item in str(text).split(",") if item.strip())
    return tuple(dict.fromkeys(names))


def make_controller(name: str, vehicle: VehicleParams, params: Mapping[str, float] | None = None) -> Controller:
    """The controller ``name`` (any accepted spelling) for ``vehicle``; ``params`` (a log's PARM)
    set the gains of controllers that take them from a log."""
    return CONTROLLERS[canonical_name(name)].factory(vehicle, params)


def controller_gains(controller: Controller) -> dict[str, float]:
    """The gains ``controller`` flies with, flat (:func:`flat_gains`); ``{}`` when it has none."""
    gains = getattr(controller, "gains", None)
    return flat_gains(gains) if dataclasses.is_dataclass(gains) else {}
