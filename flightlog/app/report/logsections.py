"""Report sections built from the FlightLog alone: summary, parameters and controller gains, texts, issues.

Pure functions: each takes a :class:`~flightlog.log.FlightLog` and returns plain dicts and lists
for the template. Nothing here is escaped by hand; the template's autoescaping does that.
"""

from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path
from typing import Sequence

from flightlog.app import numfmt
from flightlog.log import FlightLog

#: MAVLink severity number -> name (MAV_SEVERITY)
SEVERITIES = {0: "EMERGENCY", 1: "ALERT", 2: "CRITICAL", 3: "ERROR", 4: "WARNING",
              5: "NOTICE", 6: "INFO", 7: "DEBUG"}

#: controller-gain groups: (title, parameter-name prefixes). First match wins, so the more
#: specific prefixes come first. Copter 4.x, Copter 3.x, Plane and Rover names.
GAIN_GROUPS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("Attitude controller (ATC_)", ("ATC_",)),
    ("Position controller (PSC_)", ("PSC_",)),
    ("Motors (MOT_)", ("MOT_",)),
    ("Sensor filters (INS_ / notch)", ("INS_GYRO_FILT", "INS_ACCEL_FILT", "INS_HNTCH", "INS_HNTC2",
                                       "INS_NOTCH", "INS_GYR_FILT", "INS_ACC_FILT")),
    ("Copter 3.x rate / stabilise (RATE_, STB_)", ("RATE_RLL_", "RATE_PIT_", "RATE_YAW_", "STB_")),
    ("Copter 3.x position / altitude", ("POS_XY_", "VEL_XY_", "POS_Z_", "VEL_Z_", "ACCEL_Z_",
                                        "THR_ALT_", "THR_RATE_", "THR_ACCEL_", "HLD_LAT_", "LOITER_LAT",
                                        "LOITER_LON")),
    ("Plane attitude (RLL2SRV_, PTCH2SRV_, YAW2SRV_)", ("RLL2SRV_", "PTCH2SRV_", "YAW2SRV_",
                                                      "RLL_RATE_", "PTCH_RATE_", "YAW_RATE_")),
    ("Plane navigation / energy (NAVL1_, TECS_)", ("NAVL1_", "TECS_")),
    ("Rover steering / speed", ("STEER2SRV_", "SPEED2THR_", "CRUISE_SPEED", "CRUISE_THROTTLE")),
    ("Limits", ("ANGLE_MAX", "ATC_ANGLE_MAX", "PILOT_SPEED_", "PILOT_ACCEL_Z", "WPNAV_SPEED",
                "WPNAV_ACCEL", "LIM_ROLL_CD", "LIM_PITCH_")),
)


def summary_section(log: FlightLog, flights: Sequence[tuple[float, float]], sha256: str | None) -> dict:
    """Key facts about the log: vehicle, firmware, file, hash, duration, flights.

    ``flights`` holds each flight's ``(start_s, end_s)``; ``sha256`` was taken by the analysis
    (reading the file for it here would be I/O).
    """
    fw = log.firmware
    lo, hi = log.time_range_s
    rows = [
        ("Vehicle", log.vehicle),
        ("Firmware", fw.string if fw is not None else "unknown (no VER record or version text)"),
        ("Log file", Path(log.source.path).name),
        ("Format", log.source.format),
        ("Size", numfmt.size(log.source.size_bytes)),
        ("Time span", f"{lo:.1f} s to {hi:.1f} s since boot" if math.isfinite(lo) else "no timed records"),
        ("Duration", numfmt.duration(log.duration_s)),
        ("Flights", str(len(flights))),
        ("Time in flights", numfmt.duration(sum(end - start for start, end in flights)) if flights else "none"),
        ("Message types", str(sum(1 for f in log.messages.values() if len(f)))),
        ("Records", f"{sum(len(f) for f in log.messages.values()):,}"),
        ("Parse issues", str(len(log.issues))),
        ("SHA-256", sha256 or "unknown"),
    ]
    return {"rows": [{"label": k, "value": v} for k, v in rows],
            "vehicle": log.vehicle, "firmware": fw.string if fw else None,
            "file_name": Path(log.source.path).name, "sha256": sha256}


@lru_cache(maxsize=None)
def _group_of(name: str) -> str | None:
    for title, prefixes in GAIN_GROUPS:
        if any(name.startswith(p) for p in prefixes):
            return title
    return None


def gains_section(log: FlightLog) -> dict:
    """Controller gains and filters from PARM, grouped, plus their in-flight changes."""
    groups: dict[str, list[dict]] = {title: [] for title, _ in GAIN_GROUPS}
    for name in sorted(log.params):
        title = _group_of(name)
        if title is not None:
            groups[title].append({"name": name, "value": numfmt.param(log.params[name])})
    changes = [
        {"time_s": c.time_s, "name": c.name, "old": "" if c.old is None else numfmt.param(c.old),
         "new": numfmt.param(c.new)}
        for c in log.param_changes
        if c.old is not None and _group_of(c.name) is not None
    ]
    present = [{"title": t, "params": p} for t, p in groups.items() if p]
    note = None
    if not log.params:
        note = "the log holds no parameters (no PARM / PARAM_VALUE records)."
    elif not present:
        note = (f"none of the log's {len(log.params)} parameters is a known controller gain or filter "
                "for this vehicle.")
    return {"groups": present, "changes": changes, "note": note, "total_params": len(log.params)}


def parameters_section(log: FlightLog, table=None) -> dict:
    """Every parameter (value, default where the log carries it, first value, changes), the
    changes with the flight they happened in, and the controller gains grouped.

    ``table`` is the analysis' :class:`~flightlog.evaluation.parameters.ParameterTable` (None: only
    the grouped gains, from the log). Rows are marked ``non_default`` and ``in_flight`` (a change
    made while armed by a person or a script, not the firmware's own housekeeping or learning).
    """
    gains = gains_section(log)
    if table is None:
        return {"available": False, "gains": gains, "rows": [], "changes": [], "note": gains["note"],
                "has_defaults": False, "counts": {}}
    set_in_flight = {c.name for c in table.changes if c.flight is not None and c.kind == "set"}
    rows = [{"name": r.name, "value": numfmt.param(r.value), "default": "" if r.default is None else numfmt.param(r.default),
             "first": "" if r.first_value == r.value else numfmt.param(r.first_value), "changes": r.changes,
             "non_default": bool(r.non_default), "in_flight": r.name in set_in_flight,
             "group": (_group_of(r.name) or "").split(" (")[0]} for r in table.rows]
    changes = [{"time_s": c.time_s, "name": c.name, "old": numfmt.param(c.old), "new": numfmt.param(c.new),
                "flight": c.flight, "kind": c.kind, "in_flight": c.flight is not None and c.kind == "set"}
               for c in table.changes]
    note = table.note or None
    if not table.has_defaults and rows:
        note = (note + " " if note else "") + ("this log carries no parameter defaults (PARM.Default is logged from "
                                               "ArduPilot 4.3), so non-default values cannot be marked.")
    marks = {r["name"]: r for r in rows}
    for group in gains["groups"]:
        for p in group["params"]:
            row = marks.get(p["name"], {})
            p["non_default"], p["in_flight"] = row.get("non_default", False), row.get("in_flight", False)
    counts = {"total": len(rows), "non_default": sum(r["non_default"] for r in rows),
              "in_flight": len(set_in_flight), "changes": len(changes)}
    return {"available": True, "gains": gains, "rows": rows, "changes": changes, "note": note,
            "has_defaults": table.has_defaults, "source": table.source, "counts": counts}


def texts_section(log: FlightLog, limit: int = 2000) -> dict:
    """The log's text messages (MSG / STATUSTEXT) in time order, at most ``limit`` of them."""
    rows = [
        {"time_s": m.time_s, "severity": SEVERITIES.get(m.severity, "") if m.severity is not None else "",
         "severity_level": m.severity if m.severity is not None else 6, "text": m.text}
        for m in log.texts[:limit]
    ]
    note = None if log.texts else "the log has no text messages (MSG / STATUSTEXT)."
    truncated = None
    if len(log.texts) > limit:
        truncated = f"Showing the first {limit} of {len(log.texts)} text messages."
    return {"rows": rows, "note": note, "truncated": truncated, "count": len(log.texts)}


def issues_section(log: FlightLog, analysis_issues: list | None = None, limit: int = 500) -> dict:
    """Every ParseIssue of the reader plus the issues the analysis reported."""
    parse = [i.to_dict() for i in log.issues[:limit]]
    analysis = []
    seen = {(i.kind, i.message) for i in log.issues}
    for item in analysis_issues or []:
        if isinstance(item, dict) and (item.get("kind"), item.get("message")) in seen:
            continue  # the metrics document repeats the reader's issues
        if isinstance(item, dict):
            analysis.append({"kind": str(item.get("kind", "")), "message": str(item.get("message", item))})
        else:
            analysis.append({"kind": "", "message": str(item)})
    note = None
    if len(log.issues) > limit:
        note = f"Showing the first {limit} of {len(log.issues)} parse issues (all are in the JSON)."
    return {"parse": parse, "analysis": analysis, "note": note, "parse_count": len(log.issues)}


def mode_spans(log: FlightLog) -> list[dict]:
    """Flight modes as ``{name, start_s, end_s}`` spans up to the end of the log."""
    lo, hi = log.time_range_s
    spans = []
    modes = sorted(log.modes, key=lambda m: m.time_s)
    for i, mode in enumerate(modes):
        end = modes[i + 1].time_s if i + 1 < len(modes) else hi
        spans.append({"name": mode.name, "start_s": mode.time_s, "end_s": end,
                      "reason": mode.reason_name or ("" if mode.reason is None else str(mode.reason))})
    return spans
