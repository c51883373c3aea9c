"""flightlog: ArduPilot flight logs into controller-tracking evidence.

``import flightlog`` is light (the errors only): :func:`read`, :class:`FlightLog` and
:class:`ParseIssue` load their modules (numpy, pandas) on first use, so the command line can
answer ``--help`` and report usage errors without them.
"""

from flightlog.errors import (
    CorruptLogError,
    FlightLogError,
    MissingMessageError,
    StoreError,
    UnknownFormatError,
    UnreadableLogError,
    UsageError,
    WriteError,
)

__version__ = "0.1.0"

#: public name -> defining module, imported on first access (PEP 562)
_LAZY = {"read": "flightlog.reader", "FlightLog": "flightlog.log", "ParseIssue": "flightlog.log"}

__all__ = [
    "read",
    "FlightLog",
    "ParseIssue",
    "FlightLogError",
    "UnreadableLogError",
    "UnknownFormatError",
    "CorruptLogError",
    "MissingMessageError",
    "UsageError",
    "WriteError",
    "StoreError",
    "__version__",
]


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'flightlog' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
