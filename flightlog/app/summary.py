"""A plain-data summary of a FlightLog: what ``flightlog info`` prints (pure, no I/O)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flightlog.ardupilot import log_heli_evidence, non_finite_params
from flightlog.log import FlightLog


@dataclass(frozen=True)
class MessageStats:
    """Row count and mean rate of one message type.

    ``rate_hz`` is ``(count - 1) / (last time_s - first time_s)``; None with fewer than two
    rows or no time span.
    """

    name: str
    count: int
    rate_hz: float | None
    first_s: float | None
    last_s: float | None


def message_stats(log: FlightLog) -> list[MessageStats]:
    """Per message type, sorted by name."""
    rows = []
    for name in sorted(log.tables):
        table = log.tables[name]
        n = len(table)
        first = last = rate = None
        if n and "time_s" in table:
            t = table.numbers("time_s")
            t = t[np.isfinite(t)]
            if t.size:
                first, last = float(t.min()), float(t.max())
                span = last - first
                if t.size >= 2 and span > 0:
                    rate = (t.size - 1) / span
        rows.append(MessageStats(name, n, rate, first, last))
    return rows


def flights(log: FlightLog) -> list[dict]:
    """Arm-to-disarm intervals as dicts with index (from 1, as in the metrics), start_s, end_s, duration_s.
    None in a log whose records carry no time (every bound NaN: nothing can be placed)."""
    return [
        {"index": i, "start_s": a, "end_s": b, "duration_s": b - a}
        for i, (a, b) in enumerate(log.armed_intervals(), start=1)
        if a == a or b == b
    ]


def log_summary(log: FlightLog) -> dict:
    """Everything ``flightlog info --json`` prints, as plain data (NaN left to the JSON layer)."""
    start, end = log.time_range_s
    return {
        "log": {
            **log.source.to_dict(),
            "vehicle": log.vehicle,
            "heli": log_heli_evidence(log),
            "firmware": log.firmware.to_dict() if log.firmware else None,
            "start_s": start,
            "end_s": end,
            "duration_s": end - start,
            "message_types": len(log.messages),
            "records": int(sum(len(t) for t in log.tables.values())),
            "params": len(log.params),
            "params_not_finite": non_finite_params(log.params),
        },
        "flights": flights(log),
        "messages": {s.name: {"count": s.count, "rate_hz": s.rate_hz} for s in message_stats(log)},
        "modes": [
            {"time_s": m.time_s, "number": m.number, "name": m.name, "reason": m.reason,
             "reason_name": m.reason_name}
            for m in log.modes
        ],
        "events": [{"time_s": e.time_s, "id": e.id, "name": e.name} for e in log.events],
        "arming": [{"time_s": a.time_s, "armed": a.armed, "source": a.source} for a in log.arming],
        "texts": [{"time_s": t.time_s, "text": t.text, "severity": t.severity} for t in log.texts],
        "issues": [i.to_dict() for i in log.issues],
    }
