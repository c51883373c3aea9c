"""Terminal tables laid out like the paper's Tables I-III, and CSV, from an :class:`Evaluation`.

Per flight: how it ended and what was flagged, then Table I horizontal position (x north,
y east), Table II height (z, or CTUN altitude when the log has no position-controller height),
Table III attitude (pitch, roll, yaw), then the rates. Rows are the phases takeoff / flight /
land; per axis the columns are the mean tracking error, its standard deviation and the error as
% of the mean actual value (the convention is stated; a ``*`` marks a percentage that depends
on the reference frame). Pure functions: they return strings.
"""

from __future__ import annotations

import math

from flightlog.evaluation.document import Evaluation, FlightEvaluation
from flightlog.evaluation.height import ESTIMATE_FAULT
from flightlog.evaluation.metrics import NEAR_ZERO_REASON

_PERCENT_TEXT = {
    "flight": "mean |error| / mean |actual| over the whole flight (one denominator for all phases, as the paper)",
    "phase": "mean |error| / mean |actual| within each phase",
}

TABLES = (
    ("Table I. Horizontal position tracking", ("x", "y")),
    ("Table II. Height tracking", ("z",)),
    ("Table III. Attitude tracking", ("pitch", "roll", "yaw")),
    ("Rate tracking", ("pitch_rate", "roll_rate", "yaw_rate")),
)


def _num(value: float | None) -> str:
    """Four significant digits like the paper (0.1228, 1.665); "-" when undefined."""
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.4g}"


def _pct(value: float | None, frame_dependent: str = "") -> str:
    if value is None or not math.isfinite(value):
        return "-"
    return f"{value:.2f}%" + ("*" if frame_dependent else "")


#: at most this many flags of one flight are printed (the JSON has them all)
MAX_FLAGS = 12


def flight_story(flight: FlightEvaluation) -> list[str]:
    """How the flight ended, its crash window and its flags, as lines."""
    f = flight.flight
    lines = []
    if f.ending is not None:
        lines.append(f"  ending: {f.ending} ({f.ending_reason})")
    if f.crash_window is not None:
        cw = f.crash_window
        lines.append(f"  crash window {cw.start_s:.1f}-{cw.end_s:.1f} s: in no phase, not scored")
    if f.flags:
        lines.append(f"  flags ({len(f.flags)}):")
        lines += [f"    {g.kind:<20} {g.start_s:9.1f}-{g.end_s:9.1f} s  {g.message}" for g in f.flags[:MAX_FLAGS]]
        if len(f.flags) > MAX_FLAGS:
            lines.append(f"    ... and {len(f.flags) - MAX_FLAGS} more (see --json)")
    return lines


def _height_axis(flight: FlightEvaluation) -> str:
    """``z`` when any phase has z samples, else ``alt``."""
    for pe in flight.phases:
        m = pe.axis("z")
        if m is not None and m.n > 0:
            return "z"
    return "alt" if any(pe.axis("alt") is not None for pe in flight.phases) else "z"


def _render(headers: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    line = "  ".join(h.ljust(w) if i == 0 else h.rjust(w) for i, (h, w) in enumerate(zip(headers, widths)))
    out = [line, "-" * len(line)]
    for r in rows:
        out.append("  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths))))
    return out


def _main_exclusion(m) -> str:
    """The reason that excludes most of an empty window ("nothing logged" without any)."""
    covered: dict[str, float] = {}
    for iv in m.excluded:
        covered[iv.reason] = covered.get(iv.reason, 0.0) + (iv.end_s - iv.start_s)
    return max(covered, key=covered.get) if covered else "nothing logged there"


def _withheld_lines(flight: FlightEvaluation, axes: list[str]) -> list[str]:
    """Why cells show "-": no valid sample (the main exclusion), the pair cannot support a metric,
    or its % would be meaningless (the JSON has each cell's full reason)."""
    lines = []
    for a in axes:
        whys: dict[str, list[str]] = {}
        empty: dict[str, list[str]] = {}
        noise, floor = [], []
        for pe in flight.phases:
            m = pe.axis(a)
            if m is None:
                continue
            if m.n == 0 and m.end_s > m.start_s:
                empty.setdefault(_main_exclusion(m), []).append(pe.phase.name)
            elif m.withheld:
                whys.setdefault(m.withheld, []).append(pe.phase.name)
            elif m.percent_withheld:
                (floor if m.percent_withheld.endswith(NEAR_ZERO_REASON) else noise).append((pe.phase.name, m))
        lines += [f"  {a}: no sample in {', '.join(names)}: {why}" for why, names in empty.items()]
        lines += [f"  {a}: no number in {', '.join(names)}: {why}" for why, names in whys.items()]
        if noise:
            m0 = noise[0][1]
            errs = ", ".join(f"{n} {_num(m.stats.mean_abs_error)}" for n, m in noise)
            lines.append(f"  {a} %: not given (mean |error| {errs} {m0.unit} > mean |actual| "
                         f"{_num(m0.percent_denominator)} {m0.unit}): the axis did not move beyond its own "
                         f"tracking error, the ratio would measure noise")
        if floor:
            lines.append(f"  {a} %: not given in {', '.join(n for n, _ in floor)}: mean |actual| near zero")
    return lines


def flight_tables(flight: FlightEvaluation) -> str:
    """The tables of one flight as text."""
    f = flight.flight
    lines = [f"Flight {f.index}: {f.start_s:.1f}-{f.end_s:.1f} s since boot"]
    lines += flight_story(flight)
    for pe in flight.phases:
        ph = pe.phase
        lines.append(f"  {ph.name:8s} {ph.start_s:9.1f} {ph.end_s:9.1f} s  ({ph.source}) {ph.end_reason}")
    height = _height_axis(flight)
    for title, axes in TABLES:
        axes = tuple(height if a == "z" else a for a in axes)
        present = [a for a in axes if any(pe.axis(a) is not None for pe in flight.phases)]
        lines.append("")
        if not present:
            lines.append(f"{title}: no desired/actual pair in this log")
            continue
        first = next(pe.axis(present[0]) for pe in flight.phases if pe.axis(present[0]) is not None)
        lines.append(f"{title} ({first.unit})")
        headers = ["phase"]
        for a in present:
            headers += [f"{a} mean|e|", f"{a} std", f"{a} %"]
        rows = []
        for pe in flight.phases:
            row = [pe.phase.name]
            for a in present:
                m = pe.axis(a)
                if m is None:
                    row += ["-", "-", "-"]
                else:
                    row += [_num(m.stats.mean_abs_error), _num(m.stats.std_error),
                            _pct(m.stats.percent_of_mean_actual, m.percent_frame_dependent)]
            rows.append(row)
        lines += _render(headers, rows)
        sources = sorted({f"{a}: {m.desired} vs {m.actual}" for pe in flight.phases for a in present
                          if (m := pe.axis(a)) is not None})
        counts = ", ".join(_phase_count(pe, present) for pe in flight.phases)
        lines.append("  " + "; ".join(sources))
        lines.append(f"  samples per phase: {counts}")
        marked = sorted({f"{a}: {m.percent_frame_dependent}" for pe in flight.phases for a in present
                         if (m := pe.axis(a)) is not None and m.percent_frame_dependent})
        if marked:
            lines.append("  * % depends on the frame (" + "; ".join(marked) + ")")
        lines += _withheld_lines(flight, present)
        if height in present and title.startswith("Table II"):
            lines += [f"  {height}: {g.message.split(': heights')[0]}: the error is against that estimate, which "
                      f"the controller tracked, not against a measured height"
                      for g in f.flags if g.kind == "ekf" and ESTIMATE_FAULT in g.message][:1]
    return "\n".join(lines)


#: a phase's samples cover less than this fraction of it: the count says how much
PARTIAL_COVERAGE = 0.5


def _phase_count(pe, present) -> str:
    """``"flight 102 (8 % of the phase; the rest: mode STABILIZE has no xy loop)"``: the most
    samples any of the table's axes has in the phase, and where they cover less than
    :data:`PARTIAL_COVERAGE` of it, how much and the main exclusion of the rest (the statistics
    then describe that part of the phase only)."""
    best = max((m for a in present if (m := pe.axis(a)) is not None), key=lambda m: m.n, default=None)
    if best is None:
        return f"{pe.phase.name} 0"
    text = f"{pe.phase.name} {best.n}"
    if best.n and math.isfinite(best.coverage) and best.coverage < PARTIAL_COVERAGE:
        text += f" ({best.coverage * 100:.0f} % of the phase; the rest: {_main_exclusion(best)})"
    return text


def format_tables(evaluation: Evaluation) -> str:
    """Every flight's tables, then the evaluation issues, as one string."""
    log = evaluation.log
    fw = log.firmware.string if log.firmware is not None else "unknown firmware"
    parts = [f"{log.source.path}: {log.vehicle}, {fw}, {len(evaluation.flights)} flight(s)\n"
             f"% = {_PERCENT_TEXT[evaluation.percent_basis]}"]
    for fe in evaluation.flights:
        parts.append(flight_tables(fe))
    if evaluation.flags:
        more = len(evaluation.flags) - MAX_FLAGS
        parts.append("Outside the flights:\n" + "\n".join(
            f"  {g.kind:<20} {g.start_s:9.1f}-{g.end_s:9.1f} s  {g.message}" for g in evaluation.flags[:MAX_FLAGS])
            + (f"\n  ... and {more} more (see --json)" if more > 0 else ""))
    if evaluation.issues:
        parts.append("Notes:\n" + "\n".join(f"  [{i.kind}] {i.message}" for i in evaluation.issues))
    return "\n\n".join(parts) + "\n"


def to_csv(evaluation: Evaluation) -> str:
    """One CSV row per flight, phase and axis (the columns of :meth:`Evaluation.to_frame`)."""
    return evaluation.to_frame().to_csv(index=False, lineterminator="\n")
