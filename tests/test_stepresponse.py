"""Rate-loop step response by Wiener deconvolution: known second-order loops (with and without
gyro noise), the coherence gate, the rate gate, the split at an in-flight gain change, the
PID-message source, and the comparison of two responses."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import signal as sps

import flightlog
from analysis_logs import flight_frames, slow_rate, write
from flightlog.evaluation import evaluate
from flightlog.evaluation.stepresponse import (ParameterSet, StepResponseParameters, analyse_windows,
                                               compare_step_responses, step_metrics, step_responses, summarise)

FS = 400.0
P = StepResponseParameters()
#: how close the deconvolution gets to the true response (method bias, not noise: see
#: docs/report_analysis.md); stated here and in the docs
RISE_REL, OVERSHOOT_PTS, LATENCY_REL, FINAL_REL = 0.25, 5.0, 0.12, 0.06


def loop(wn_hz: float, zeta: float, delay_s: float):
    wn = 2 * np.pi * wn_hz
    return sps.TransferFunction([wn ** 2], [1, 2 * zeta * wn, wn ** 2]), delay_s


def true_step(wn_hz, zeta, delay_s):
    sys, _ = loop(wn_hz, zeta, delay_s)
    t = np.arange(int(P.response_s * FS)) / FS
    _, y0 = sps.step(sys, T=t)
    return t, np.interp(t - delay_s, t, y0, left=0.0)


def pilot_target(n: int, rng) -> np.ndarray:
    """Stick-like rate targets: random levels held 0.15-0.8 s, through a 20 ms first-order
    shaping filter (deg/s)."""
    x = np.zeros(n)
    k = 0
    while k < n:
        d = int(rng.uniform(0.15, 0.8) * FS)
        x[k:k + d] = rng.uniform(-150, 150)
        k += d
    b, a = sps.butter(1, 1 / (2 * np.pi * 0.02) / (FS / 2))
    return sps.lfilter(b, a, x)


def respond(x: np.ndarray, wn_hz, zeta, delay_s, noise, rng) -> np.ndarray:
    sys, _ = loop(wn_hz, zeta, delay_s)
    k = int(round(delay_s * FS))
    t = np.arange(x.size) / FS
    _, y, _ = sps.lsim(sys, np.concatenate([np.zeros(k), x[:x.size - k]]), t)
    return y + rng.normal(0, noise, x.size)


@pytest.mark.parametrize("noise", [0.0, 20.0])
@pytest.mark.parametrize("wn_hz, zeta, delay_s", [(8, 0.5, 0.01), (5, 0.8, 0.02), (12, 0.3, 0.005)])
def test_known_second_order_loop(wn_hz, zeta, delay_s, noise):
    """60 s of pilot-like targets through wn^2 / (s^2 + 2 zeta wn s + wn^2) with a delay, gyro
    noise 0 or 20 deg/s: rise time within 25 %, overshoot within 5 points, latency within 12 %,
    steady state within 6 % of the true step response."""
    rng = np.random.default_rng(1)
    n = int(60 * FS)
    t = np.arange(n) / FS
    x = pilot_target(n, rng)
    y = respond(x, wn_hz, zeta, delay_s, noise, rng)
    group = summarise("roll_rate", None, "all", ParameterSet(1, 0.0, 60.0), analyse_windows(t, x, y, FS, P), FS, P)
    assert group.available and group.n_windows >= 50
    tt, truth = true_step(wn_hz, zeta, delay_s)
    m = step_metrics(tt, truth, P)
    got = {k: v.value for k, v in group.metrics.items()}
    assert got["rise_time_s"] == pytest.approx(m["rise_time_s"], rel=RISE_REL)
    assert got["overshoot_pct"] == pytest.approx(m["overshoot_pct"], abs=OVERSHOOT_PTS)
    assert got["latency_s"] == pytest.approx(m["latency_s"], rel=LATENCY_REL)
    assert got["final"] == pytest.approx(1.0, rel=FINAL_REL)
    for name in ("rise_time_s", "overshoot_pct", "latency_s"):
        est = group.metrics[name]
        assert est.low <= est.value <= est.high  # the interval brackets the estimate
    assert np.all(group.step_low <= group.step + 1e-9) and np.all(group.step <= group.step_high + 1e-9)


def test_step_metrics_of_an_analytic_response():
    """1 - exp(-t / tau): rise 10-90 % = tau ln 9, latency = tau ln 2, no overshoot, settling at
    5 % = tau ln 20."""
    tau = 0.03
    t = np.arange(0, 0.5, 1 / 4000)
    m = step_metrics(t, 1 - np.exp(-t / tau), P)
    assert m["rise_time_s"] == pytest.approx(tau * np.log(9), rel=1e-3)
    assert m["latency_s"] == pytest.approx(tau * np.log(2), rel=1e-3)
    assert m["settling_time_s"] == pytest.approx(tau * np.log(20), rel=2e-3)
    assert m["overshoot_pct"] < 0.01 and m["final"] == pytest.approx(1.0, abs=1e-5)
    assert np.isnan(step_metrics(t, np.zeros(t.size), P)["rise_time_s"])  # no response: no timing


def test_unrelated_output_is_not_enough_coherence():
    """White-noise targets and a gyro that ignores them: every window fails the coherence gate."""
    rng = np.random.default_rng(3)
    n = int(40 * FS)
    t = np.arange(n) / FS
    x = rng.normal(0, 100, n)
    y = rng.normal(0, 100, n)
    windows = analyse_windows(t, x, y, FS, P)
    group = summarise("roll_rate", None, "all", ParameterSet(1, 0.0, 40.0), windows, FS, P)
    assert not group.available and group.n_low_coherence == len(windows) > 30
    assert group.note.startswith("not enough coherence")
    assert group.mean_coherence < 0.2


def test_too_few_moving_windows_says_how_many():
    rng = np.random.default_rng(4)
    n = int(20 * FS)
    t = np.arange(n) / FS
    x = rng.normal(0, 1.0, n)  # the target hardly moves
    x[int(5 * FS):int(7 * FS)] += 60 * np.sin(np.arange(int(2 * FS)) / FS * 2 * np.pi * 2)
    y = respond(x, 8, 0.5, 0.01, 1.0, rng)
    group = summarise("roll_rate", None, "all", ParameterSet(1, 0.0, 20.0), analyse_windows(t, x, y, FS, P), FS, P)
    assert not group.available
    assert group.note.startswith("only ") and "20 deg/s" in group.note


# ----------------------------------------------------------------------------- through a log


def rate_frames(duration_s, change_s, before, after, rng, pid=False):
    """RATE (or PIDR) at 400 Hz from arming: the loop ``before`` the change, ``after`` it."""
    t = np.round(np.arange(10.0, duration_s - 6.0, 1 / FS), 6)
    x = pilot_target(t.size, rng)
    first = t < change_s
    y = np.empty(t.size)
    for part, system in ((first, before), (~first, after)):
        if part.any():
            y[part] = respond(x[part], *system, 2.0, rng)
    us = np.round(t * 1e6).astype(np.uint64)
    f32 = lambda v: np.asarray(v, dtype=np.float32)  # noqa: E731
    if pid:
        zeros = f32(np.zeros(t.size))
        return "PIDR", pd.DataFrame({"TimeUS": us, "Tar": f32(np.radians(x)), "Act": f32(np.radians(y)),
                                     "Err": zeros, "P": zeros, "I": zeros, "D": zeros, "FF": zeros})
    zeros = f32(np.zeros(t.size))
    return "RATE", pd.DataFrame({"TimeUS": us, "RDes": f32(x), "R": f32(y), "ROut": zeros, "PDes": zeros,
                                 "P": zeros, "POut": zeros, "YDes": zeros, "Y": zeros, "YOut": zeros,
                                 "ADes": zeros, "A": zeros, "AOut": zeros, "AOutSlew": zeros})


def test_split_at_an_in_flight_gain_change_and_compare(tmp_path):
    """ATC_RAT_RLL_P raised at 75 s and the loop got faster: two parameter sets, each with its own
    response, and the comparison says the rise time differs."""
    rng = np.random.default_rng(5)
    frames = flight_frames(duration_s=150.0, land_s=130.0, params={"ATC_RAT_RLL_P": 0.1},
                           param_changes=[(75.0, "ATC_RAT_RLL_P", 0.15)])
    name, rate = rate_frames(150.0, 75.0, (6, 0.7, 0.01), (12, 0.4, 0.01), rng)
    frames[name] = rate
    log = flightlog.read(write(tmp_path / "split.bin", frames))
    ev = evaluate(log)
    result = step_responses(log, [f.flight for f in ev.flights], pairs=ev.pairs)
    roll = result.axis("roll_rate")
    assert roll.available and roll.source == "RATE.RDes/RATE.R" and roll.rate_hz == pytest.approx(FS, rel=1e-3)
    assert [s.index for s in roll.parameter_sets] == [1, 2]
    assert roll.parameter_sets[1].start_s == pytest.approx(75.0, abs=0.01)
    assert "ATC_RAT_RLL_P 0.1 -> 0.15" in roll.parameter_sets[1].label
    slow, fast = roll.group("all", parameter_set=1), roll.group("all", parameter_set=2)
    for g, truth in ((slow, (6, 0.7, 0.01)), (fast, (12, 0.4, 0.01))):
        tt, ts = true_step(*truth)
        m = step_metrics(tt, ts, P)
        assert g.metrics["rise_time_s"].value == pytest.approx(m["rise_time_s"], rel=RISE_REL)
        assert g.metrics["overshoot_pct"].value == pytest.approx(m["overshoot_pct"], abs=OVERSHOOT_PTS)
    # no window straddles the change
    assert all(g.parameter_set in (1, 2) for g in roll.groups)
    cmp = compare_step_responses(slow, fast, label_a="P 0.10", label_b="P 0.15")
    rise = next(m for m in cmp.metrics if m.name == "rise_time_s")
    assert cmp.available and rise.differs and rise.difference < 0
    over = next(m for m in cmp.metrics if m.name == "overshoot_pct")
    assert over.differs and over.difference > 0
    same = compare_step_responses(fast, fast)
    assert not any(m.differs for m in same.metrics)
    # per phase groups exist inside each set; the pitch and yaw targets never move
    assert {g.phase for g in roll.groups} >= {"flight", "all"}
    assert not result.axis("pitch_rate").available
    assert "window" in result.axis("pitch_rate").reason
    doc = result.to_dict()
    assert doc["axes"][0]["groups"][-1]["metrics"]["rise_time_s"]["value"] > 0


def test_pid_messages_serve_when_rate_is_slow(tmp_path):
    """RATE at 10 Hz (too slow) but PIDR at 400 Hz (rad/s): the response comes from PIDR."""
    rng = np.random.default_rng(6)
    frames = flight_frames(duration_s=100.0, land_s=80.0)
    name, pid = rate_frames(100.0, 1e9, (8, 0.5, 0.01), (8, 0.5, 0.01), rng, pid=True)
    frames[name] = pid
    frames["RATE"] = slow_rate(frames)
    log = flightlog.read(write(tmp_path / "pid.bin", frames))
    ev = evaluate(log)
    roll = step_responses(log, [f.flight for f in ev.flights], pairs=ev.pairs).axis("roll_rate")
    assert roll.source == "PIDR.Tar/PIDR.Act" and roll.available
    tt, ts = true_step(8, 0.5, 0.01)
    m = step_metrics(tt, ts, P)
    assert roll.group("all").metrics["rise_time_s"].value == pytest.approx(m["rise_time_s"], rel=RISE_REL)


def test_a_slow_rate_log_is_refused_with_the_reason(tmp_path):
    frames = flight_frames()
    frames["RATE"] = slow_rate(frames)
    log = flightlog.read(write(tmp_path / "slow.bin", frames))
    ev = evaluate(log)
    roll = step_responses(log, [f.flight for f in ev.flights], pairs=ev.pairs).axis("roll_rate")
    assert not roll.available
    assert roll.reason == ("RATE logged at 10 Hz; a rate loop needs >= 50 Hz (enable the ATTITUDE_FAST / PID "
                           "log bits)")


def test_missing_records_are_noted(tmp_path):
    """Every 4th RATE record lost: the logged rate stays 400 Hz (median step), the average in
    flight is 300 Hz, and the axis says a quarter of the records were interpolated over."""
    rng = np.random.default_rng(7)
    frames = flight_frames(duration_s=100.0, land_s=80.0)
    name, rate = rate_frames(100.0, 1e9, (8, 0.5, 0.01), (8, 0.5, 0.01), rng)
    frames[name] = rate.iloc[np.arange(len(rate)) % 4 != 3].reset_index(drop=True)
    log = flightlog.read(write(tmp_path / "lossy.bin", frames))
    ev = evaluate(log)
    roll = step_responses(log, [f.flight for f in ev.flights], pairs=ev.pairs).axis("roll_rate")
    assert roll.rate_hz == pytest.approx(FS, rel=1e-3) and roll.available
    assert "25 % of the records are missing" in roll.note


def test_report_compares_two_logs_step_responses_on_one_plot(tmp_path):
    """``report --steps-against OTHER``: the other log's response is drawn dashed on the same plot
    and compared with this log's; the faster loop of this log rises sooner (b - a < 0, differs)."""
    import json

    from flightlog.app.cli import main

    paths = {}
    for label, system, seed in (("before", (6, 0.7, 0.01), 11), ("after", (12, 0.4, 0.01), 12)):
        frames = flight_frames(duration_s=150.0, land_s=130.0, params={"ATC_RAT_RLL_P": 0.1})
        name, rate = rate_frames(150.0, 1e9, system, system, np.random.default_rng(seed))
        frames[name] = rate
        paths[label] = write(tmp_path / f"<b>{label}.bin", frames)
    out = tmp_path / "after.html"
    assert main(["report", str(paths["after"]), "--steps-against", str(paths["before"]), "-o", str(out),
                 "--quiet"]) == 0
    html = out.read_text(encoding="utf-8")
    steps = html[html.index('id="steps"'):]
    assert "<b>before.bin" not in html and "&lt;b&gt;before.bin" in steps
    assert "Logs compared: b = this log" in steps
    assert "stroke-dasharray" in steps[:steps.index("</section>")]
    doc = json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))
    baseline = doc["step_response_baseline"]
    assert baseline["log"] == "<b>before.bin"
    roll_other = next(a for a in baseline["axes"] if a["axis"] == "roll_rate")
    roll_this = next(a for a in doc["analysis"]["step_response"]["axes"] if a["axis"] == "roll_rate")
    rise = [next(g for g in a["groups"] if g["phase"] == "all")["metrics"]["rise_time_s"]["value"]
            for a in (roll_other, roll_this)]
    for value, truth in zip(rise, ((6, 0.7, 0.01), (12, 0.4, 0.01))):
        assert value == pytest.approx(step_metrics(*true_step(*truth), P)["rise_time_s"], rel=RISE_REL)
    # the table row says the rise time differs, with this log faster
    table = steps[steps.index("Logs compared: b = this log"):]
    row = table[table.index("rise time"):table.index("</tr>", table.index("rise time"))]
    assert row.rstrip().endswith("<td>yes</td>")


def test_steps_against_an_unreadable_log_is_a_one_line_error(tmp_path, capsys):
    from flightlog.app.cli import main

    frames = flight_frames(duration_s=60.0, land_s=50.0)
    log = write(tmp_path / "a.bin", frames)
    bad = tmp_path / "other.bin"
    bad.write_bytes(b"not a log" * 100)
    assert main(["report", str(log), "--steps-against", str(bad), "-o", str(tmp_path / "r.html"), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(bad) in err[0]
