"""Where each real log's self-replay residual comes from, per log and axis, as markdown.

    python scripts/replay_diagnose.py                       # every log with RATE in ../shared/real_logs
    python scripts/replay_diagnose.py LOG [LOG ...] [--horizon 1]

Three numbers per axis (``flightlog.replay.diagnosis``), attitude mode:

* ``ctrl out``: the as-flown controller stepped on the *recorded* state and targets, its outputs
  vs RATE.ROut/POut/YOut (rmse / std of the recorded output); ``ctrl tgt`` the same for its rate
  targets vs RATE.RDes/PDes/YDes (the angle controller alone);
* ``plant``: the identified plant driven by the *recorded* outputs plus the reconstructed
  disturbance, restarted from the recorded state every ``--horizon`` seconds, attitude vs
  recorded (rmse / rmse(setpoint - recorded), the fidelity ratio's denominator);
* ``kin``: the floor of ``plant``: the recorded attitude vs the integral of the recorded body
  rates over the same horizon (no plant can do better than the log's own kinematics);
* ``loop``: the closed-loop self-replay's fidelity ratio.

Then, for logs with position targets, the full-mode controller check
(``position_controller_on_recorded_state``).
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
from flightlog.replay import log_replay  # noqa: E402
from flightlog.replay.diagnosis import diagnose, position_controller_on_recorded_state  # noqa: E402
from flightlog.replay.identify import AXES  # noqa: E402
from replay_table import copter_logs_with_rate, rate_hz  # noqa: E402  (scripts/ is on sys.path)


def _fmt(check) -> str:
    if check is None:
        return "-"
    value = check if isinstance(check, float) else check.ratio
    return "-" if value is None or not np.isfinite(value) else f"{value:.2f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("logs", nargs="*")
    parser.add_argument("--horizon", type=float, default=1.0, help="plant check restart interval, s")
    args = parser.parse_args(argv)
    paths = [Path(p) for p in args.logs] or sorted((REPO.parent / "shared" / "real_logs").iterdir())
    warnings.simplefilter("ignore")
    cols = ("ctrl tgt", "ctrl out", "kin", "plant", "loop")
    lines = ["| log | RATE Hz | " + " | ".join(f"{a} {c}" for a in AXES for c in cols) + " |",
             "|" + "---|" * (2 + 3 * len(cols))]
    medians: dict[str, list[float]] = {}
    full_paths: list[Path] = []
    for path, log in copter_logs_with_rate(paths):
        found = diagnose(log, args.horizon)
        if found is None:
            continue
        full_paths.append(path)
        rate = rate_hz(log)
        cells = []
        for axis in AXES:
            for key, col in zip(("ctrl_tgt", "ctrl_out", "kin", "plant", "loop"), cols):
                text = _fmt(found[axis][key])
                cells.append(text)
                if text != "-":
                    medians.setdefault(f"{axis} {col}", []).append(float(text))
        lines.append(f"| `{path.name}` | {rate:.0f} | " + " | ".join(cells) + " |")
        sys.stderr.write(f"{path.name} done\n")
    lines += ["", "Medians: " + ", ".join(f"{k} {np.median(v):.2f}" for k, v in medians.items()) + ".", "",
              "Full mode, the position controller on the recorded state (lean targets vs ATT.DesRoll/DesPitch, "
              "throttle vs the logged throttle: rmse / std, mean difference in deg / throttle):", "",
              "| log | roll target | pitch target | throttle |", "|---|---|---|---|"]
    for path in full_paths:
        log = flightlog.read(path)
        result = log_replay.replay_log(log, mode="full", controllers=["as_flown"], spreads=False)
        if result.mode != "full" or not result.reconstructions:
            continue
        plant = log_replay.nominal_plant(result)
        ctrl = log_replay._controller("as_flown", plant, log, result.gains, result.identified)
        checks = position_controller_on_recorded_state(
            ctrl, result, log_replay.recorded_signals(log, result.gains.output_scale), plant)
        cells = [f"{checks[k].ratio:.2f} ({checks['bias'][k]:+.3g})" if k in checks else "-"
                 for k in ("roll_target", "pitch_target", "throttle")]
        lines.append(f"| `{path.name}` | " + " | ".join(cells) + " |")
    sys.stdout.write("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
