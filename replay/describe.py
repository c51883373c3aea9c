"""Words for a replay's windows and disturbances, shared by the terminal output, the report and
the markdown table (light: no simulation code is imported)."""

from __future__ import annotations


def format_windows(windows_s) -> str:
    """``window 12.0-80.5`` or ``windows 12.0-80.5, 200.0-260.1`` (seconds since boot, no unit)."""
    spans = ", ".join(f"{lo:.1f}-{hi:.1f}" for lo, hi in windows_s)
    return ("window " if len(windows_s) == 1 else "windows ") + spans


def format_disturbances(disturbances: dict | None, seed) -> str | None:
    """``chimney, torque (seed 1)`` from a replay document's ``disturbances`` and ``seed``;
    None for a disturbance-free replay (callers say so in their own words)."""
    if not disturbances:
        return None
    kinds = ", ".join(str(m.get("kind", "?")) for m in disturbances.get("members", []))
    return f"{kinds} (seed {seed})"
