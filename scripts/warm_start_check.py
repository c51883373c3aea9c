"""The self-replay's warm start held to the logged integrators, as markdown.

    python scripts/warm_start_check.py                  # the shared logs with PIDR/PIDP/PIDY and RATE
    python scripts/warm_start_check.py LOG [LOG ...]

For every replay window of each log, one start per second (up to 4 s before the window's end):
the rate integrators :func:`flightlog.replay.warm_start.estimated_rate_integrators` estimates
there from RATE alone, over fit stretches of 1, 2 and 4 s, against the logged PIDR/PIDP/PIDY.I
(normalised output units); and the estimate it replaced, the 0.5 s average of
output - P x error - FF x target. rms error per axis (roll / pitch / yaw) and the logged
integrators' own spread (std) for scale.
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
from flightlog.replay import log_replay, warm_start  # noqa: E402

FITS_S = (1.0, 2.0, 4.0)


def _average_estimate(rec, gains, start_s: float, span_s: float = 0.5) -> np.ndarray:
    """The former estimate: mean(output - P x error - FF x target) over ``span_s``."""
    t = rec.rates.time_s
    head = (t >= start_s) & (t <= start_s + span_s)
    target = np.column_stack([rec.rate_targets.at(t[head], i) for i in range(3)])
    output = np.column_stack([rec.rate_outputs.at(t[head], i) for i in range(3)])
    error = target - rec.rates.values[head]
    return (output - error * np.asarray(gains.rat_p) - target * np.asarray(gains.rat_ff)).mean(axis=0)


def _fmt(v: np.ndarray) -> str:
    return " / ".join(f"{x:.4f}" for x in v)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.logs] or sorted((REPO.parent / "shared" / "real_logs").glob("*.[bB][iI][nN]"))
    warnings.simplefilter("ignore")
    print("| log | starts | logged std | 0.5 s average | " + " | ".join(f"fit {f:g} s" for f in FITS_S) + " |")
    print("|" + "---|" * (4 + len(FITS_S)))
    for path in paths:
        log = flightlog.read(path)
        if log.vehicle != "copter" or not {"RATE", "PIDR", "PIDP", "PIDY"} <= set(log.messages):
            continue
        result = log_replay.replay_log(log, mode="attitude", controllers=["as_flown"], spreads=False)
        rec = log_replay.recorded_signals(log, result.gains.output_scale)
        logged = rec.rate_integrators
        if logged is None or not result.references:
            continue
        truth, old, new = [], [], {f: [] for f in FITS_S}
        for ref in result.references:
            for start in np.arange(ref.start_s, ref.end_s - max(FITS_S), 1.0):
                truth.append([float(logged.at(np.array([start]), i)[0]) for i in range(3)])
                old.append(_average_estimate(rec, result.gains, start))
                for fit in FITS_S:
                    new[fit].append(warm_start.estimated_rate_integrators(rec, result.gains, start, ref.end_s, fit))
        if not truth:
            continue
        truth_a = np.array(truth)

        def rms(values) -> np.ndarray:
            return np.sqrt(np.mean((np.array(values) - truth_a) ** 2, axis=0))

        cells = [_fmt(truth_a.std(axis=0)), _fmt(rms(old))] + [_fmt(rms(new[f])) for f in FITS_S]
        print(f"| `{path.name}` | {len(truth)} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
