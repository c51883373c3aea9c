"""Which flights and axes a replay's counterfactual numbers are supported on.

A counterfactual ("how would the hybrid have flown this flight") is evidence only where the
self-replay -- ArduPilot's controllers with the log's gains (``as_flown``) on the identified plant,
through the reconstructed disturbance -- reproduces the recorded flight: its fidelity ratio
(rmse simulated vs recorded / rmse setpoint vs recorded) is at most :data:`RATIO_GOAL`. Shared by
the terminal replay report and the HTML report; light (no plotting imports).
"""

from __future__ import annotations

from dataclasses import dataclass

from flightlog.app.choices import RATIO_GOAL
from flightlog.app.numfmt import finite, number

#: the run that explains the flight: ArduPilot's controllers with the log's gains
SELF_REPLAY = "as_flown"

#: a baseline (setpoint vs recorded) or recorded spread below this, in the axis unit, is numerical
#: noise (a simulated flight that follows its setpoint exactly): its ratio is noise over noise, not shown
NUMERICAL_FLOOR = 1e-9


@dataclass(frozen=True)
class Support:
    """Whether the self-replay explains each flight and axis (:data:`RATIO_GOAL`).

    ``ratios[(flight index, axis)]`` is the self-replay ratio (None: not measurable there);
    ``reason`` says why nothing is supported when there is no usable self-replay.
    """

    ratios: dict
    reason: str = ""

    def supported(self, flight: int, axis: str) -> bool:
        ratio = self.ratios.get((flight, axis))
        return ratio is not None and ratio <= RATIO_GOAL

    def why_not(self, flight: int, axis: str) -> str:
        if self.reason:
            return self.reason
        ratio = self.ratios.get((flight, axis))
        if ratio is None:
            return "no self-replay ratio on this axis"
        return f"self-replay ratio {number(ratio, 2)} > {RATIO_GOAL:g}"


def usable_ratio(values: dict, denominator: str = "baseline_rmse") -> float | None:
    """The ratio of one fidelity entry, None where it means nothing: no samples, or a
    ``denominator`` at numerical noise (:data:`NUMERICAL_FLOOR`)."""
    base = finite(values.get(denominator))
    if not values.get("n") or base is None or base < NUMERICAL_FLOOR:
        return None
    return finite(values.get("ratio"))


def self_replay_run(result):
    """The replay's self-replay run, or None."""
    return next((run for run in result.runs if run.name == SELF_REPLAY and run.role == "self_replay"), None)


def support_of(result) -> Support:
    """Which flights and axes the self-replay explains (no self-replay: none, with the reason)."""
    run = self_replay_run(result)
    if run is None:
        still = any(r.role == "still_air" for r in result.runs)
        reason = ("no disturbance could be reconstructed, so there is no self-replay: the simulated runs flew in "
                  "still air and say nothing about the controllers" if still else
                  "the self-replay (as_flown) did not run, so nothing shows that the model explains the flight")
        return Support({}, reason)
    ratios = {}
    for fe, fid in zip(run.evaluation.flights, run.flight_fidelity):
        for axis, values in fid.items():
            ratios[(fe.index, axis)] = usable_ratio(values)
    return Support(ratios)
