"""Motors and power: RCOU per motor with saturation, hover throttle and thrust margin, MOTB thrust
limit; battery voltage, current, consumed charge and energy, sag under load, internal resistance.

Numbers come from the typed analysis (:mod:`flightlog.evaluation.motors`, ``.power``); the
charts are time charts in the flight's group (they zoom with its tracking figures), with the
time a motor spent at its maximum shaded from the flight's ``saturation`` flags.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from flightlog.app.report import flightfigures as ff
from flightlog.app.report import svg
from flightlog.app.report import timechart as tc
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.verdict import battery_limits

SATURATION_COLOUR = "#b9a3e0"


def _flat(name: str, lo: float, hi: float, value: float, colour: str) -> tc.Series:
    return tc.Series(name, np.array([lo, hi]), np.full(2, value), colour, dash=True, width=1.0)


def motor_rows(m) -> list[dict]:
    return [{"motor": s.motor, "output": s.output, "column": s.column, "mean": s.mean_pwm_us, "min": s.min_pwm_us,
             "max": s.max_pwm_us, "at_max_s": s.at_max_s, "at_min_s": s.at_min_s, "relative_pct": s.relative_pct}
            for s in m.motors]


def battery_rows(p) -> list[dict]:
    out = []
    for b in p.batteries:
        r = b.resistance
        out.append({"instance": b.instance, "source": b.source, "resting_v": b.resting_v,
                    "loaded_median_v": b.loaded_median_v, "sustained_min_v": b.sustained_min_v,
                    "sustained_min_time_s": b.sustained_min_time_s, "voltage_min_v": b.voltage_min_v,
                    "sag_v": b.sag_v, "sag_pct": b.sag_pct, "current_mean_a": b.current_mean_a,
                    "current_max_a": b.current_max_a, "consumed_mah": b.consumed_mah,
                    "consumed_source": b.consumed_source, "energy_wh": b.energy_wh, "energy_source": b.energy_source,
                    "resistance_ohm": r.ohm if r is not None else None,
                    "resistance_stderr_ohm": r.stderr_ohm if r is not None else None,
                    "firmware_ohm": r.firmware_ohm if r is not None else None,
                    "resistance_note": r.note if r is not None else "", "note": b.note})
    return out


def motor_chart(flight: FlightEvaluation, m) -> tc.Figure | None:
    if not m.available or not m.pwm_us.size:
        return None
    lo, hi = flight.flight.start_s, flight.flight.end_s
    series = [tc.Series(f"motor {s.motor}", m.time_s, m.pwm_us[k], svg.colour_of(k), width=1.0)
              for k, s in enumerate(m.motors)]
    series.append(_flat(f"max output {m.top_pwm_us:.0f} us", lo, hi, m.top_pwm_us, "#c0392b"))
    series.append(_flat(f"minimum {m.bottom_pwm_us:.0f} us", lo, hi, m.bottom_pwm_us, "#777777"))
    spans = ff.phase_spans(flight) + tuple(tc.Span(f_.start_s, max(f_.end_s, f_.start_s + 0.05), SATURATION_COLOUR,
                                                   "a motor at maximum")
                                           for f_ in flight.flags if f_.kind == "saturation"
                                           and "motor" in f_.message)
    title = f"Flight {flight.index}: motor outputs"
    chart = tc.TimeChart(f"f{flight.index}-motors", ff.group_of(flight.index), (lo, hi),
                         (tc.Panel(f"motor outputs ({m.source}, us)", tuple(series), height=150),), spans, alt=title)
    return tc.draw(chart, caption=f"Output per motor ({m.mapping}); dashed: the top of the output range "
                                  f"({m.pwm_range_source}) and the in-flight minimum ({m.bottom_source}); violet "
                                  "shading: a motor at its maximum.")


def battery_chart(flight: FlightEvaluation, p, log, thresholds) -> tc.Figure | None:
    b = p.primary
    if b is None or not b.time_s.size:
        return None
    lo, hi = flight.flight.start_s, flight.flight.end_s
    volts = [tc.Series("voltage", b.time_s, b.voltage_v, svg.ACTUAL_COLOUR, width=1.2)]
    low, low_src, crit, crit_src = battery_limits(log, thresholds)
    if low is not None:
        volts.append(_flat(f"low {low:.2f} V ({low_src})", lo, hi, low, "#e0a526"))
    if crit is not None:
        volts.append(_flat(f"critical {crit:.2f} V ({crit_src})", lo, hi, crit, "#c0392b"))
    panels = [tc.Panel(f"battery {b.instance} voltage ({b.source}, V)", tuple(volts), height=120)]
    if b.has_current and b.current_a.size:
        panels.append(tc.Panel("current (A)", (tc.Series("current", b.time_s, b.current_a, "#b35c00", width=1.0),),
                               height=100, zero_line=True))
    title = f"Flight {flight.index}: battery"
    chart = tc.TimeChart(f"f{flight.index}-battery", ff.group_of(flight.index), (lo, hi), tuple(panels),
                         ff.phase_spans(flight), alt=title)
    return tc.draw(chart, caption="Battery voltage with the low and critical thresholds the verdict uses (dashed), "
                                  "and the current, over the armed interval.")


def section(analysis, flights: Sequence[FlightEvaluation], draw: set[int], log) -> dict:
    """Template data of the motors and power section (``draw``: flights that get figures)."""
    if analysis is None:
        return {"available": False, "flights": []}
    out = []
    for f in flights:
        fa = analysis.flight(f.index)
        if fa is None:
            continue
        m, p = fa.motors, fa.power
        hover = m.hover
        entry = {"index": f.index, "motors_available": m.available, "motors_note": m.note, "source": m.source,
                 "mapping": m.mapping, "motors": motor_rows(m), "top_pwm_us": m.top_pwm_us,
                 "bottom_pwm_us": m.bottom_pwm_us, "any_at_max_s": m.any_at_max_s, "any_at_min_s": m.any_at_min_s,
                 "duration_s": m.duration_s, "thrust_limit_s": m.thrust_limit_s, "imbalance_pct": m.imbalance_pct,
                 "hover": None if hover is None else {
                     "median_throttle": hover.median_throttle, "learned_hover": hover.learned_hover,
                     "param_hover": hover.param_hover, "param_name": hover.param_name,
                     "thrust_to_weight": hover.thrust_to_weight, "source": hover.source, "note": hover.note},
                 "power_available": p.available, "power_note": p.note, "batteries": battery_rows(p),
                 "board_vcc_min_v": p.board_vcc_min_v, "board_vcc_max_v": p.board_vcc_max_v, "figures": []}
        if f.index in draw:
            entry["figures"] = [x for x in (motor_chart(f, m), battery_chart(f, p, log, analysis.verdict.thresholds))
                                if x is not None]
        out.append(entry)
    return {"available": True, "flights": out}
