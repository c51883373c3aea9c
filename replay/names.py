"""The replay controllers' names and the spellings users may type, in a module that imports nothing
(the command line builds its help from it without loading numpy or numba).

``CONTROLLER_SPELLINGS``: run name (results, JSON, batch store) -> accepted spellings, the first
one the way help texts write it. :mod:`flightlog.replay.registry` pairs each name with its
factory; ``flightlog.app.choices.REPLAY_RUNS`` is derived from this table.
"""

from __future__ import annotations

CONTROLLER_SPELLINGS: dict[str, tuple[str, ...]] = {
    "hybrid": ("hybrid", "hybrid-abs"),
    "cascade_pid": ("cascade-pid", "cascade"),
    "as_flown": ("as-flown", "ardupilot"),
}


def spelling_table() -> dict[str, str]:
    """Every accepted spelling (and the run name itself), lower case -> run name."""
    return {alias.lower(): name for name, aliases in CONTROLLER_SPELLINGS.items() for alias in (name, *aliases)}
