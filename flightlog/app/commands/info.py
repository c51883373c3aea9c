"""``flightlog info LOG [--json]``: what is in a log, and whether it can be evaluated."""

from __future__ import annotations

import argparse

from flightlog.app import numfmt
from flightlog.app.commands._common import check_output_file, write_text
from flightlog.ardupilot import non_finite_params_note

STORY_FLAGS = ("crash", "aborted_land", "ground_test", "placeholder_setpoint", "low_rate")
MAX_LISTED = 40  # events / issues / texts shown in the terminal before "... and N more"


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("info", help="vehicle, firmware, flights, messages, modes, events, parse issues",
                       description="Summarise a log: vehicle, firmware, duration, armed intervals and the flights in them, "
                                   "message types with count and rate, mode timeline, events, parse issues "
                                   "and which desired/actual pairs can be evaluated.")
    p.add_argument("log", help="a .bin, .log or .tlog file")
    p.add_argument("--json", action="store_true", help="print JSON instead of tables")
    p.add_argument("-o", "--output", help="write to this file instead of stdout")
    p.set_defaults(run=run)


def _sufficiency(log) -> list[dict]:
    from flightlog.evaluation.signals import data_sufficiency

    rows = []
    for row in data_sufficiency(log):
        d = row.to_dict() if hasattr(row, "to_dict") else dict(vars(row))
        rows.append(d)
    return rows


def _segmentation(log) -> dict:
    """Flights as the segmentation sees them (liftoff, touchdown, ending, flags) and the flags
    outside every flight; a log that cannot be segmented says why."""
    from flightlog.evaluation.phases import segment_log

    seg = segment_log(log)
    flights = []
    for f in seg.flights:
        d = f.to_dict()
        d.pop("phases")
        flights.append(d)
    return {"flights": flights, "flags": [g.to_dict() for g in seg.flags], "notes": list(seg.notes)}


def _story_lines(seg: dict) -> list[str]:
    lines = ["", f"flights ({len(seg['flights'])}: liftoff to touchdown, ending, flags)"]
    for f in seg["flights"]:
        kinds: dict[str, int] = {}
        for g in f["flags"]:
            kinds[g["kind"]] = kinds.get(g["kind"], 0) + 1
        flags = ", ".join(f"{k} x{n}" if n > 1 else k for k, n in kinds.items()) or "no flags"
        lines.append(f"  #{f['index']}  liftoff {_time(f['liftoff_s'])}  touchdown {_time(f['touchdown_s'])}  "
                     f"{f['ending']}  ({flags})")
        lines.append(f"       {f['ending_reason']}")
        for g in f["flags"]:
            if g["kind"] in STORY_FLAGS and g["message"] != f["ending_reason"]:
                lines.append(f"       {g['kind']}: {g['message']}")
    if not seg["flights"]:
        untimed = [n for n in seg.get("notes", ()) if n.startswith("no time base")]
        lines.append("  none (no time base: flights cannot be found)" if untimed else "  none")
    outside = seg["flags"]
    if outside:
        lines.append(f"  outside the flights ({len(outside)} flags):")
        for g in outside[:MAX_LISTED]:
            lines.append(f"    {g['kind']:<12} {_time(g['start_s'])} .. {_time(g['end_s'])} s  {g['message']}")
        _more(lines, len(outside))
    return lines


def _armed_outcome(interval: dict, segmentation: dict | None) -> str:
    """What the segmentation made of one armed interval: the flight numbers inside it, or why
    none was flown (one numbering, the flights'; armed intervals are not numbered)."""
    if segmentation is None:
        return ""

    def overlaps(item: dict) -> bool:
        # A shared instant is no overlap: a disarm and the next arm at one time stamp (no record
        # between them, as across a logging gap) would name each flight under both intervals.
        lo, hi = max(item["start_s"], interval["start_s"]), min(item["end_s"], interval["end_s"])
        if hi > lo:
            return True
        point = item["start_s"] == item["end_s"] or interval["start_s"] == interval["end_s"]
        return point and lo == hi

    inside = [f["index"] for f in segmentation["flights"] if overlaps(f)]
    if inside:
        return "  -> flight " + ", ".join(f"#{i}" for i in inside)
    tests = [g for g in segmentation["flags"] if g["kind"] == "ground_test" and overlaps(g)]
    return f"  -> no flight: {tests[0]['message']}" if tests else "  -> no flight (armed on the ground)"


def _time(value) -> str:
    return numfmt.fixed(value, 2, missing="-", width=9)


def _more(lines: list[str], total: int) -> None:
    if total > MAX_LISTED:
        lines.append(f"  ... and {total - MAX_LISTED} more (see --json)")


def render_text(summary: dict, stats, sufficiency: list[dict], segmentation: dict | None = None) -> str:
    log = summary["log"]
    fw = log["firmware"]
    lines = [
        f"log        {log['path']}",
        f"format     {log['format']}, {log['size_bytes']:,} bytes, sha256 {log['sha256'][:16]}",
        f"vehicle    {log['vehicle']}" + (f", a traditional helicopter ({log['heli']}): the multirotor results "
                                          "(lift and saturation from the throttle, motors, replay) do not apply"
                                          if log.get("heli") else ""),
        f"firmware   {fw['string'] if fw else 'unknown'}",
        f"time       {_time(log['start_s'])} .. {_time(log['end_s'])} s since boot "
        f"({log['duration_s']:.1f} s)" if log["duration_s"] == log["duration_s"] else "time       no timed records",
        f"records    {log['records']:,} in {log['message_types']} message types; {log['params']} parameters"
        + (f", {non_finite_params_note(log['params_not_finite'])}" if log.get("params_not_finite") else ""),
        "",
        f"armed ({len(summary['flights'])} intervals, arm to disarm)",
    ]
    for f in summary["flights"]:
        lines.append(f"  {f['start_s']:9.2f} .. {f['end_s']:9.2f} s  ({f['duration_s']:.1f} s)"
                     f"{_armed_outcome(f, segmentation)}")
    if not summary["flights"]:
        armed = sum(1 for a in summary["arming"] if a["armed"])
        if armed and summary["log"]["duration_s"] != summary["log"]["duration_s"]:
            lines.append(f"  none placed: {armed} arm record(s), but no record carries a time "
                         "(no TimeUS/TimeMS, no GPS time): arming and flights cannot be placed")
        elif summary["arming"]:
            lines.append("  none (no arm-to-disarm interval in the arming records)")
        else:
            lines.append("  none (no arming records: the whole log was searched for airborne time)")
    if segmentation is not None:
        lines += _story_lines(segmentation)
    lines += ["", "modes"]
    for m in summary["modes"][:MAX_LISTED]:
        reason = f"  ({m['reason_name']})" if m.get("reason_name") else ""
        lines.append(f"  {m['time_s']:9.2f} s  {m['name']}{reason}")
    _more(lines, len(summary["modes"]))
    if not summary["modes"]:
        lines.append("  none")
    lines += ["", "events"]
    for e in summary["events"][:MAX_LISTED]:
        lines.append(f"  {e['time_s']:9.2f} s  {e['id']:3d} {e['name']}")
    _more(lines, len(summary["events"]))
    if not summary["events"]:
        lines.append("  none")
    lines += ["", "messages", f"  {'name':<24}{'count':>10}{'rate Hz':>10}"]
    for s in stats:
        rate = f"{s.rate_hz:10.1f}" if s.rate_hz is not None else f"{'-':>10}"
        lines.append(f"  {s.name:<24}{s.count:>10,}{rate}")
    if sufficiency:
        # columns as wide as their longest name (+2), so a long MAVLink name never runs into the next
        wd = max([26] + [len(str(r.get("desired") or "-")) + 2 for r in sufficiency])
        wa = max([26] + [len(str(r.get("actual") or "-")) + 2 for r in sufficiency])
        lines += ["", "data sufficiency (desired / actual pairs)",
                  f"  {'axis':<12}{'desired':<{wd}}{'actual':<{wa}}{'rate Hz':>9}  note"]
        for r in sufficiency:
            rate = r.get("rate_hz")
            rate_s = f"{rate:9.1f}" if isinstance(rate, (int, float)) and rate == rate else f"{'-':>9}"
            mark = "" if r.get("present") else "missing: "
            lines.append(f"  {str(r.get('axis', '')):<12}{str(r.get('desired') or '-'):<{wd}}"
                         f"{str(r.get('actual') or '-'):<{wa}}{rate_s}  {mark}{r.get('note') or ''}")
    lines += ["", f"parse issues ({len(summary['issues'])})"]
    for i in summary["issues"][:MAX_LISTED]:
        where = f"@{i['offset']}" if i["offset"] is not None else ""
        lines.append(f"  {i['kind']:<15}{where:<12} {i['message']}")
    _more(lines, len(summary["issues"]))
    if not summary["issues"]:
        lines.append("  none")
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    import flightlog
    from flightlog.app.summary import log_summary, message_stats
    from flightlog.jsonout import dumps

    check_output_file(args.output)
    log = flightlog.read(args.log)
    summary = log_summary(log)
    sufficiency = _sufficiency(log)
    summary["sufficiency"] = sufficiency
    segmentation = _segmentation(log)
    summary["segmentation"] = segmentation
    if args.json:
        write_text(dumps(summary), args.output, "info")
    else:
        write_text(render_text(summary, message_stats(log), sufficiency, segmentation), args.output, "info")
    return 0
