"""The self-replay of every real log with RATE: per flight and axis the fidelity ratio, as markdown.

    cd /work/main && python scripts/replay_table.py > docs/replay_real_logs.md
    python scripts/replay_table.py --mode full ../shared/real_logs/beastayyg__sample.bin

For each copter log with RATE in ``../shared/real_logs`` (or the given logs): the ``as_flown``
self-replay (ArduPilot's controllers with the log's gains, the identified plant, the reconstructed
disturbance); ``ratio`` = rmse(simulated - recorded) / rmse(setpoint - recorded) per flight and
axis, then the identified effectiveness with its provenance, and the medians over all flights.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import flightlog  # noqa: E402
from flightlog.replay.estimator import DESCRIPTION as ESTIMATOR_MODEL  # noqa: E402
from flightlog.replay.log_replay import replay_log  # noqa: E402
from flightlog.replay.position_estimate import DESCRIPTION as NAVIGATION_MODEL  # noqa: E402

AXES = ("roll", "pitch", "yaw", "x", "y", "z", "alt")


def copter_logs_with_rate(paths):
    """``(path, log)`` for every readable copter log among ``paths`` that has RATE."""
    for path in paths:
        if path.suffix.lower() not in (".bin", ".log", ".tlog"):
            continue
        log = flightlog.read(path)
        if log.vehicle == "copter" and "RATE" in log.messages:
            yield path, log


def rate_hz(log) -> float:
    """RATE's median logging rate, Hz."""
    return 1.0 / float(np.median(np.diff(log.messages["RATE"]["time_s"].to_numpy())))


def _cell(fid: dict, axis: str) -> str:
    entry = fid.get(axis)
    if not entry or entry.get("ratio") is None:
        return "-"
    return f"{entry['ratio']:.2f} ({entry['rmse']:.3g}/{entry['baseline_rmse']:.3g})"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*", help="logs (default: every file in ../shared/real_logs)")
    parser.add_argument("--mode", default="attitude", choices=("attitude", "full"))
    parser.add_argument("--no-estimator", action="store_true",
                        help="without the estimator-correction model (the controllers measure the simulated attitude)")
    parser.add_argument("--no-navigation", action="store_true",
                        help="full mode without the navigation-correction model (the controllers measure the simulated "
                             "position itself, not plus the logged position less the integral of the logged velocity)")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.logs] or sorted((REPO.parent / "shared" / "real_logs").iterdir())
    warnings.simplefilter("ignore")
    axes = AXES if args.mode == "full" else AXES[:3]
    lines = [f"# Self-replay of the real logs ({args.mode} mode)", "",
             f"Produced with `python scripts/replay_table.py{' --mode full' if args.mode == 'full' else ''}"
             f"{' --no-estimator' if args.no_estimator else ''}{' --no-navigation' if args.no_navigation else ''}`. "
             + ("Without the estimator-correction model: the controllers measure the simulated attitude and "
                "the fidelity compares it with ATT. " if args.no_estimator else
                f"Attitude on the {ESTIMATOR_MODEL}. ")
             + ((f"Position on the {NAVIGATION_MODEL}. " if not args.no_navigation else
                 "Without the navigation-correction model: the controllers measure the simulated position. ")
                if args.mode == "full" else "")
             + "Each cell: ratio (rmse simulated vs recorded / rmse setpoint vs recorded, same unit); "
             "0 reproduces the flight, 1 is no better than the setpoint. Goal: median <= 0.3.", "",
             "| log | firmware | flight | RATE Hz | " + " | ".join(axes) + " | effectiveness roll/pitch/yaw (rad/s^2) |",
             "|" + "---|" * (5 + len(axes))]
    ratios: dict[str, list[float]] = {a: [] for a in axes}
    for path, log in copter_logs_with_rate(paths):
        result = replay_log(log, mode=args.mode, controllers=["as_flown"], spreads=False,
                            estimator=not args.no_estimator, navigation=not args.no_navigation)
        fw = log.firmware.version if log.firmware is not None else "?"
        if not result.runs:
            lines.append(f"| `{path.name}` | {fw} | - | - | " + " | ".join("-" for _ in axes)
                         + f" | {'; '.join(result.notes)[:120]} |")
            continue
        rate = rate_hz(log)
        eff = result.identified.effectiveness
        eff_text = " / ".join(f"{e.value:.3g} ({e.provenance})" for e in eff.values())
        for fe, fid in zip(result.runs[0].evaluation.flights, result.runs[0].flight_fidelity):
            if not any(fid.get(a, {}).get("n") for a in axes):
                continue
            for a in axes:
                if fid.get(a, {}).get("ratio") is not None:
                    ratios[a].append(fid[a]["ratio"])
            lines.append(f"| `{path.name}` | {fw} | {fe.flight.index} | {rate:.0f} | "
                         + " | ".join(_cell(fid, a) for a in axes) + f" | {eff_text} |")
    lines += ["", "Medians over the flights: " + ", ".join(
        f"{a} {np.median(v):.2f} (n={len(v)})" for a, v in ratios.items() if v) + "."]
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
