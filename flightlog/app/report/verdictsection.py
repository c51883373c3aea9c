"""The verdict at the top of the report: per flight how it ended, PASS / WARN / FAIL with the reason
and the number behind every check, the ERR records and the flags.

Everything here is read from the typed :class:`~flightlog.evaluation.verdict.LogVerdict` (the
same object whose ``to_dict()`` is the JSON sidecar's ``analysis.verdict``), so the page and the
JSON say the same. The checks come worst first, so a crash is always the first line read.
"""

from __future__ import annotations

from typing import Sequence

from flightlog.app import numfmt
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.verdict import LogVerdict, VerdictThresholds

#: check name -> what the page calls it
CHECK_LABELS = {
    "ending": "How it ended", "errors": "ERR records", "failsafe": "Failsafes", "ekf": "EKF health",
    "vibration": "Vibration", "clipping": "Accelerometer clipping", "saturation": "Motor saturation",
    "thrust_limit": "Thrust limit", "battery": "Battery", "logging_gap": "Logging gaps",
}
#: flight ending -> words on the page
ENDINGS = {"landed": "landed", "crash": "CRASH", "disarmed_in_air": "disarmed in the air",
           "log_end": "log ends in the air", None: "not judged (phases given)"}
#: threshold -> what it means, and what None stands for
THRESHOLD_TEXT = {
    "vibration_warn_mps2": ("vibration level that warns (m/s/s)", ""),
    "vibration_fail_mps2": ("vibration level that fails (m/s/s)", ""),
    "vibration_percentile": ("percentile of the levels judged", ""),
    "clip_warn_count": ("clip-count increase that warns", ""),
    "clip_fail_count": ("clip-count increase that fails", ""),
    "ekf_variance": ("EKF test ratio that counts", "the log's FS_EKF_THRESH (default 0.8)"),
    "ekf_hold_s": ("time above it that counts (s)", ""),
    "saturation_warn_s": ("time with a motor at maximum that warns (s)", ""),
    "saturation_fail_fraction": ("fraction of the airborne time at maximum that fails", ""),
    "battery_low_v": ("battery voltage under load that warns (V)", "the log's BATT_LOW_VOLT / FS_BATT_VOLTAGE"),
    "battery_critical_v": ("battery voltage under load that fails (V)", "the log's BATT_CRT_VOLT"),
    "battery_sag_warn_pct": ("sag that warns where no low voltage is set (% of resting)", ""),
    "battery_hold_s": ("rolling median that makes the minimum voltage sustained (s)", ""),
}


def _thresholds(t: VerdictThresholds) -> list[dict]:
    rows = []
    for name, value in t.to_dict().items():
        meaning, none_text = THRESHOLD_TEXT.get(name, (name, ""))
        rows.append({"name": name, "meaning": meaning,
                     "value": none_text if value is None else numfmt.number(value, 4)})
    return rows


def section(verdict: LogVerdict | None, flights: Sequence[FlightEvaluation]) -> dict:
    """Template data of the verdict (``available`` False when no analysis was run)."""
    if verdict is None:
        return {"available": False, "status": "N/A", "note": "the verdict was not computed.", "flights": [],
                "crash_line": "", "thresholds": []}
    by_index = {f.index: f for f in flights}
    out = []
    for fv in verdict.flights:
        f = by_index.get(fv.flight)
        start_s, end_s = (f.flight.start_s, f.flight.end_s) if f is not None else (None, None)
        checks = [{"name": c.name, "label": CHECK_LABELS.get(c.name, c.name), "status": c.status,
                   "message": c.message, "value": c.value, "threshold": c.threshold, "unit": c.unit,
                   "time_s": c.time_s} for c in fv.checks]
        flags = [] if f is None else [{"kind": g.kind, "start_s": g.start_s, "end_s": g.end_s, "message": g.message}
                                      for g in f.flags]
        out.append({
            "index": fv.flight, "status": fv.status, "headline": fv.headline, "ending": fv.ending,
            "ending_text": ENDINGS.get(fv.ending, str(fv.ending)), "ending_reason": fv.ending_reason,
            "crash": fv.ending == "crash", "start_s": start_s, "end_s": end_s,
            "duration": numfmt.duration(end_s - start_s) if start_s is not None else "",
            "problems": [c for c in checks if c["status"] in ("FAIL", "WARN")],
            "passed": [c for c in checks if c["status"] == "PASS"],
            "unknown": [c for c in checks if c["status"] == "N/A"],
            "errors": [{"name": e.name, "subsystem": e.subsystem, "codes": ", ".join(e.codes), "count": e.count,
                        "first_s": e.first_s, "resolved": e.resolved} for e in fv.errors],
            "flag_counts": [{"kind": k, "count": n} for k, n in fv.flag_counts],
            "flags": flags,
        })
    return {"available": True, "status": verdict.status, "note": verdict.note, "flights": out,
            "crash_line": _crash_line(verdict), "thresholds": _thresholds(verdict.thresholds)}


def _crash_line(verdict: LogVerdict) -> str:
    """``"2 of 5 flights crashed: flight 2 at 301.9 s, flight 4 at 414.4 s."`` ("" without a crash)."""
    crashed = [(fv.flight, next((c.time_s for c in fv.checks if c.name == "ending"), None))
               for fv in verdict.flights if fv.ending == "crash"]
    if not crashed:
        return ""
    def at(t: float | None) -> str:
        return f" at {t:.1f} s" if t is not None else ""

    n = len(verdict.flights)
    if n == 1:
        return f"The flight crashed{at(crashed[0][1])}."
    return f"{len(crashed)} of {n} flights crashed: " + ", ".join(f"flight {i}{at(t)}" for i, t in crashed) + "."
