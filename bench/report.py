"""``flightlog report`` as a whole process against a bare pymavlink read of the same log, and the
report's size and stage timings on a long simulated log.

    python bench/report.py                        # typical 1-4 MB real logs, 7 paired rounds each
    python bench/report.py --logs A.bin B.tlog --rounds 11
    python bench/report.py --size                 # a simulated 42-minute log with three flights
    python bench/report.py --size --flight-minutes 20   # one 20-minute flight (goal: HTML < 5 MB)
    python bench/report.py --size --log FILE.bin --keep /tmp/bench

Whole process: the rounds, the pairing (pymavlink and flightlog alternately, fresh processes,
one warm-up pair) and the statistics are ``bench/startup.py``'s (``measure``); the ratio printed
is pymavlink / flightlog, so 0.4 means the report takes 2.5x the pymavlink read (goal: >= 0.4).
The package's modules are byte-compiled first (``compileall``): an installed wheel ships them
compiled, while an editable checkout under ``PYTHONDONTWRITEBYTECODE`` would compile ~80 modules
on every run.

``--size``: the simulated log has what a Copter 4.x log holds at default rates: ATT and RATE at
25 Hz, PSCN/PSCE/PSCD, CTUN, RCOU, VIBE and BAT at 10 Hz, IMU at 50 Hz, BARO 10 Hz, GPS 5 Hz,
plus MODE, EV, ARM, MSG and PARM. Prints the seconds per stage (read, analysis, context with
figures, render, write), the CPU time, and the HTML and JSON sizes.
"""

from __future__ import annotations

import argparse
import compileall
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from flightlog.formats.dataflash_writer import write_dataflash  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "real_logs"
#: typical logs of 1-4 MB: three DataFlash generations, a MAVLink tlog
TYPICAL = ("andy8901__log_11_2026-6-3-09-17-42.bin", "beastayyg__sample.bin", "fdeedat__00000010.BIN",
           "erlerobot__pxf_copter_2014-12-05_218.BIN", "phoenix__mission1_2018-09-17_16-44-06.tlog")


def _us(t) -> np.ndarray:
    return (np.asarray(t, dtype=np.float64) * 1e6).astype(np.uint64)


def _f32(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)


def _flight_profile(t: np.ndarray, flights: list[tuple[float, float]]) -> np.ndarray:
    """Desired height: 0 on the ground, 15 m plateau in each flight with 30 s climb / descent."""
    z = np.zeros_like(t)
    for arm, disarm in flights:
        up, down = arm + 5, disarm - 5
        z = np.maximum(z, np.interp(t, [up, up + 30, down - 30, down], [0, 15, 15, 0], left=0, right=0))
    return z


def simulated_frames(minutes: float = 60.0, seed: int = 1, flight_minutes: float | None = None) -> dict[str, pd.DataFrame]:
    """A simulated log of ``minutes`` with three flights, or with one flight of ``flight_minutes``."""
    rng = np.random.default_rng(seed)
    if flight_minutes is not None:
        minutes = flight_minutes + 2.0
    duration = minutes * 60.0
    if flight_minutes is not None:
        flights = [(60.0, 60.0 + flight_minutes * 60.0)]
    else:
        flights = [(duration * a, duration * b) for a, b in ((0.03, 0.33), (0.36, 0.64), (0.67, 0.97))]
    frames: dict[str, pd.DataFrame] = {}

    def clock(rate: float) -> np.ndarray:
        return np.arange(0.0, duration, 1.0 / rate) + 0.01

    t = clock(25.0)
    z = _flight_profile(t, flights)
    airborne = z > 0.5
    roll_d = np.where(airborne, 8 * np.sign(np.sin(t / 7)), 0.0)
    pitch_d = np.where(airborne, 6 * np.sin(t / 11), 0.0)
    yaw_d = np.mod(45 + 60 * np.sin(t / 90), 360)
    roll = np.interp(t - 0.12, t, roll_d) + rng.normal(0, 0.4, t.size)
    pitch = np.interp(t - 0.1, t, pitch_d) + rng.normal(0, 0.4, t.size)
    yaw = np.mod(yaw_d + rng.normal(0, 1.0, t.size), 360)
    frames["ATT"] = pd.DataFrame({"TimeUS": _us(t), "DesRoll": _f32(roll_d), "Roll": _f32(roll),
                                  "DesPitch": _f32(pitch_d), "Pitch": _f32(pitch), "DesYaw": _f32(yaw_d),
                                  "Yaw": _f32(yaw), "AEKF": np.zeros(t.size, np.uint8)})
    rate_cols = {c: _f32(rng.normal(0, 3, t.size)) for c in
                 ("RDes", "R", "ROut", "PDes", "P", "POut", "YDes", "Y", "YOut", "ADes", "A", "AOut", "AOutSlew")}
    frames["RATE"] = pd.DataFrame({"TimeUS": _us(t), **rate_cols})

    t10 = clock(10.0)
    z10 = _flight_profile(t10, flights)
    z_act = np.interp(t10 - 1.0, t10, z10) + rng.normal(0, 0.08, t10.size)
    air10 = z10 > 0.5
    n_d = np.where(air10, 20 * np.sin(t10 / 60), 0.0)
    e_d = np.where(air10, 10 * np.cos(t10 / 45), 0.0)
    zeros = _f32(np.zeros(t10.size))
    for axis, des, act in (("N", n_d, n_d + rng.normal(0, 0.15, t10.size)),
                           ("E", e_d, e_d + rng.normal(0, 0.15, t10.size)), ("D", -z10, -z_act)):
        frames[f"PSC{axis}"] = pd.DataFrame({"TimeUS": _us(t10), f"DP{axis}": zeros, f"TP{axis}": _f32(des),
                                             f"P{axis}": _f32(act), f"DV{axis}": zeros, f"TV{axis}": zeros,
                                             f"V{axis}": zeros, f"DA{axis}": zeros, f"TA{axis}": zeros,
                                             f"A{axis}": zeros})
    frames["CTUN"] = pd.DataFrame({"TimeUS": _us(t10), "ThI": zeros, "ABst": zeros, "ThO": _f32(np.full(t10.size, 0.4)),
                                   "ThH": zeros, "DAlt": _f32(z10), "Alt": _f32(z_act), "BAlt": np.round(z_act, 2),
                                   "DSAlt": zeros, "SAlt": zeros, "TAlt": zeros,
                                   "DCRt": np.zeros(t10.size, np.int16), "CRt": np.zeros(t10.size, np.int16)})
    frames["BARO"] = pd.DataFrame({"TimeUS": _us(t10), "I": np.zeros(t10.size, np.uint8), "Alt": _f32(z_act),
                                   "AltAMSL": _f32(z_act + 100), "Press": _f32(np.full(t10.size, 101000.0)),
                                   "Temp": np.full(t10.size, 25.0), "CRt": zeros, "SMS": np.zeros(t10.size, np.uint32),
                                   "Offset": zeros, "GndTemp": zeros, "Health": np.ones(t10.size, np.uint8)})
    pwm = {f"C{i}": np.where(air10, 1500 + rng.normal(0, 20, t10.size), 1000).astype(np.uint16) if i <= 4
           else np.zeros(t10.size, np.uint16) for i in range(1, 15)}
    frames["RCOU"] = pd.DataFrame({"TimeUS": _us(t10), **pwm})
    frames["VIBE"] = pd.DataFrame({"TimeUS": _us(t10), "IMU": np.zeros(t10.size, np.uint8),
                                   **{f"Vibe{a}": _f32(np.abs(rng.normal(4, 1, t10.size))) for a in "XYZ"},
                                   "Clip": np.zeros(t10.size, np.uint32)})
    volts = 16.8 - 2.5 * np.cumsum(air10) / max(air10.sum(), 1) - 0.5 * air10
    frames["BAT"] = pd.DataFrame({"TimeUS": _us(t10), "Inst": np.zeros(t10.size, np.uint8), "Volt": _f32(volts),
                                  "VoltR": _f32(volts + 0.5 * air10), "Curr": _f32(np.where(air10, 15.0, 0.4)),
                                  "CurrTot": _f32(np.cumsum(np.where(air10, 15.0, 0.4)) / 36.0),
                                  "EnrgTot": _f32(np.cumsum(np.where(air10, 230.0, 6.0)) / 36000.0), "Temp": zeros,
                                  "Res": _f32(np.full(t10.size, 0.03)), "RemPct": np.full(t10.size, 60, np.uint8),
                                  "H": np.ones(t10.size, np.uint8), "SH": np.full(t10.size, 100, np.uint8)})

    t50 = clock(50.0)
    g = {c: _f32(rng.normal(0, 0.02, t50.size)) for c in ("GyrX", "GyrY", "GyrZ", "AccX", "AccY")}
    frames["IMU"] = pd.DataFrame({"TimeUS": _us(t50), "I": np.zeros(t50.size, np.uint8), **g,
                                  "AccZ": _f32(rng.normal(-9.81, 0.1, t50.size)), "EG": np.zeros(t50.size, np.uint32),
                                  "EA": np.zeros(t50.size, np.uint32), "T": _f32(np.full(t50.size, 40.0)),
                                  "GH": np.ones(t50.size, np.uint8), "AH": np.ones(t50.size, np.uint8),
                                  "GHz": np.full(t50.size, 400, np.uint16), "AHz": np.full(t50.size, 400, np.uint16)})
    t5 = clock(5.0)
    frames["GPS"] = pd.DataFrame({"TimeUS": _us(t5), "I": np.zeros(t5.size, np.uint8), "Status": np.full(t5.size, 3, np.uint8),
                                  "GMS": np.zeros(t5.size, np.uint32), "GWk": np.zeros(t5.size, np.uint16),
                                  "NSats": np.full(t5.size, 14, np.uint8), "HDop": np.full(t5.size, 0.8),
                                  "Lat": np.full(t5.size, -35.36), "Lng": np.full(t5.size, 149.16),
                                  "Alt": np.full(t5.size, 584.0), "Spd": _f32(np.zeros(t5.size)),
                                  "GCrs": _f32(np.zeros(t5.size)), "VZ": _f32(np.zeros(t5.size)),
                                  "Yaw": _f32(np.zeros(t5.size)), "U": np.ones(t5.size, np.uint8)})
    mode_t, mode_n, ev_t, ev_id, arm_t, arm_s = [1.0], [0], [], [], [], []
    for arm, disarm in flights:
        mode_t += [arm - 2, arm + 40, disarm - 40]
        mode_n += [5, 3, 9]
        ev_t += [arm, arm + 5.5, disarm - 4, disarm]
        ev_id += [10, 28, 18, 11]
        arm_t += [arm, disarm]
        arm_s += [1, 0]
    frames["MODE"] = pd.DataFrame({"TimeUS": _us(mode_t), "Mode": np.array(mode_n, np.int8),
                                   "ModeNum": np.array(mode_n, np.uint8), "Rsn": np.ones(len(mode_t), np.uint8)})
    frames["EV"] = pd.DataFrame({"TimeUS": _us(ev_t), "Id": np.array(ev_id, np.uint8)})
    frames["ARM"] = pd.DataFrame({"TimeUS": _us(arm_t), "ArmState": np.array(arm_s, np.uint8),
                                  "ArmChecks": np.zeros(len(arm_t), np.uint32), "Forced": np.zeros(len(arm_t), np.uint8),
                                  "Method": np.zeros(len(arm_t), np.uint8)})
    texts = ["ArduCopter V4.6.0 (bench0000)", "Frame: QUAD/X"] + [f"waypoint {i} reached" for i in range(40)]
    frames["MSG"] = pd.DataFrame({"TimeUS": _us(np.linspace(0.5, duration - 1, len(texts))), "Message": texts})
    names = [f"ATC_RAT_{a}_{k}" for a in ("RLL", "PIT", "YAW") for k in ("P", "I", "D", "FLTT", "FLTD")]
    names += ["PSC_POSXY_P", "PSC_VELXY_P", "PSC_POSZ_P", "PSC_VELZ_P", "PSC_ACCZ_P", "MOT_SPIN_MIN",
              "MOT_THST_EXPO", "INS_GYRO_FILTER", "INS_ACCEL_FILTER"]
    values = _f32(rng.uniform(0.01, 1.0, len(names)))
    frames["PARM"] = pd.DataFrame({"TimeUS": _us(np.full(len(names), 0.1)), "Name": names, "Value": values,
                                   "Default": values})
    return frames


def _cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def byte_compile() -> None:
    """Byte-compile the package (what an installed wheel ships) so no run compiles sources."""
    for folder in ("flightlog", "evaluation", "replay", "templates"):
        compileall.compile_dir(str(REPO / folder), quiet=1, force=False)


def whole_process(logs: list[Path], rounds: int) -> int:
    """Paired whole-process rounds of ``flightlog report`` and the pymavlink read, per log."""
    import startup

    byte_compile()
    print(f"{rounds} paired rounds per log (bench/startup.py's measure); ratio = pymavlink / flightlog report "
          f"(0.4 = the report takes 2.5x the read; goal >= 0.4)")
    print(f"{'log':<44}{'MB':>6}{'report wall':>13}{'CPU':>7}{'pymavlink':>11}{'CPU':>7}   "
          f"{'ratio (wall) median [IQR] min..max':<36}{'CPU':>6}")
    with tempfile.TemporaryDirectory(prefix="flightlog-bench-") as tmp:
        for log in logs:
            kind = startup.log_kind(log)
            ours = startup.flightlog_command() + ["report", str(log), "-o", str(Path(tmp) / "r.html"), "--quiet"]
            r = startup.measure("report", ours, startup.pymavlink_command(log, kind), rounds, Path(tmp))
            lo, hi = r["ratio_iqr"]
            spread = f"{r['ratio']:.2f} [{lo:.2f}..{hi:.2f}] {r['ratio_range'][0]:.2f}..{r['ratio_range'][1]:.2f}"
            print(f"{log.name[:43]:<44}{log.stat().st_size / 1e6:>6.2f}{r['ours_wall']:>11.2f} s{r['ours_cpu']:>7.2f}"
                  f"{r['base_wall']:>9.2f} s{r['base_cpu']:>7.2f}   {spread:<36}{r['cpu_ratio']:>6.2f}", flush=True)
    return 0


def size_run(args) -> int:
    import flightlog
    from flightlog.jsonout import dumps
    from flightlog.app.report import analyse, build_context, render

    with tempfile.TemporaryDirectory(prefix="flightlog-bench-") as tmp:
        out_dir = Path(args.keep or tmp)
        out_dir.mkdir(parents=True, exist_ok=True)
        if args.log:
            log_path = Path(args.log)
        else:
            name = f"flight_{args.flight_minutes:g}min" if args.flight_minutes else f"simulated_{args.minutes:g}min"
            log_path = out_dir / f"{name}.bin"
            start = time.perf_counter()
            write_dataflash(log_path, simulated_frames(args.minutes, flight_minutes=args.flight_minutes))
            print(f"built {log_path.name}: {os.path.getsize(log_path) / 1e6:.1f} MB in {time.perf_counter() - start:.1f} s")
        stages: dict[str, float] = {}
        cpu0 = _cpu_s()
        t0 = time.perf_counter()
        log = flightlog.read(log_path)
        stages["read"] = time.perf_counter() - t0
        t = time.perf_counter()
        inputs = analyse(log)
        stages["analyse"] = time.perf_counter() - t
        t = time.perf_counter()
        context = build_context(log, inputs, figures=not args.no_figures)
        stages["context+figures"] = time.perf_counter() - t
        t = time.perf_counter()
        html = render(context)
        stages["render"] = time.perf_counter() - t
        t = time.perf_counter()
        html_path = out_dir / (log_path.stem + ".html")
        html_path.write_text(html, encoding="utf-8")
        json_text = dumps(inputs.document())
        html_path.with_suffix(".json").write_text(json_text, encoding="utf-8")
        stages["write"] = time.perf_counter() - t
        total = time.perf_counter() - t0
        cpu = _cpu_s() - cpu0
        n_fig = html.count('<svg class="fig')
        longest = max((f.flight.end_s - f.flight.start_s for f in inputs.evaluation.flights), default=0.0)
        print(f"log {log_path.name}: {log_path.stat().st_size / 1e6:.1f} MB, {log.duration_s / 60:.1f} min, "
              f"{len(inputs.evaluation.flights)} flights (longest {longest / 60:.1f} min)")
        print("  " + "  ".join(f"{k} {v:.2f} s" for k, v in stages.items()))
        print(f"report: {total:.2f} s wall, {cpu:.2f} s CPU; HTML {len(html) / 1e6:.2f} MB with {n_fig} figures "
              f"(goal for a 20-minute flight: < 5 MB), JSON {len(json_text) / 1e6:.2f} MB")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--logs", nargs="+", type=Path, help="logs for the whole-process ratio (default: typical real logs)")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--size", action="store_true", help="size and stage timings on a simulated (or --log) log")
    ap.add_argument("--log", help="with --size: this log instead of a simulated one")
    ap.add_argument("--minutes", type=float, default=42.0, help="simulated log length (default 42 min: ~20.7 MB)")
    ap.add_argument("--flight-minutes", type=float, help="simulate one flight of this length instead")
    ap.add_argument("--keep", metavar="DIR", help="keep the log and the report in DIR")
    ap.add_argument("--no-figures", action="store_true")
    args = ap.parse_args(argv)
    if args.size:
        return size_run(args)
    logs = args.logs or [REAL / name for name in TYPICAL]
    missing = [p for p in logs if not p.exists()]
    if missing:
        print(f"not found: {', '.join(map(str, missing))} (the default logs need ../shared/real_logs)", file=sys.stderr)
        return 1
    return whole_process([p.resolve() for p in logs], args.rounds)


if __name__ == "__main__":
    sys.exit(main())
