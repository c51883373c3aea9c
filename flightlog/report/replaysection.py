"""The replay section: recorded vs simulated overlays, metrics side by side, fidelity."""

from __future__ import annotations


def section(inputs, doc_flights: list[dict], figures: bool) -> dict:
    requested = bool(inputs.replay_requested)
    out = {"requested": requested, "lead": "", "notes": list(inputs.notes) if requested else [],
           "fidelity": [], "fidelity_axes": [], "comparisons": [], "figures": []}
    return out
