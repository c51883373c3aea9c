"""The self-replay's floor on known truth: the `outdoor_wind` flight flown by `as_flown` with a
known plant and disturbance, gyro noise in its loop (what the rate loop reads), logged the
ArduPilot way (RATE = the gyro after INS_GYRO_FILTER, `flightlog.replay.frames.ardupilot_style_frames`)
at several logging rates, and self-replayed with the plant identified from the log's own FLOG_*
vehicle. Prints a markdown table of the attitude ratios: what a perfect controller and plant
model score at that logging rate and gyro noise.

    python scripts/replay_noise_floor.py [--noise 0,1.5,5] [--rates 10,25,50]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import flightlog  # noqa: E402
from flightlog.formats.dataflash_writer import write_dataflash  # noqa: E402
from flightlog.replay.disturbances import BoundedRandomTorque, ConstantTorque, DisturbanceSet, DrydenWind  # noqa: E402
from flightlog.replay.frames import ardupilot_style_frames  # noqa: E402
from flightlog.replay.log_replay import replay_log  # noqa: E402
from flightlog.replay.mission import fly  # noqa: E402
from flightlog.replay.scenarios import outdoor_wind  # noqa: E402
from flightlog.replay.sensors import SensorModel  # noqa: E402
from flightlog.replay.vehicle import preset  # noqa: E402

DISTURBANCE = DisturbanceSet((BoundedRandomTorque(bound_nm=(0.05, 0.05, 0.01)), ConstantTorque((0.02, -0.03, 0.005)),
                              DrydenWind(mean_speed_mps=6.0)))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--noise", default="0,1.5,5", help="gyro noise levels, deg/s rms per 400 Hz sample")
    parser.add_argument("--rates", default="10,25,50", help="logging rates, Hz")
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args(argv)
    warnings.simplefilter("ignore")
    rates = [float(r) for r in args.rates.split(",")]
    lines = ["| gyro noise (deg/s) | " + " | ".join(f"{r:g} Hz roll / pitch / yaw" for r in rates) + " |",
             "|---|" + "---|" * len(rates)]
    with tempfile.TemporaryDirectory() as tmp:
        for noise in (float(n) for n in args.noise.split(",")):
            scenario = outdoor_wind(240.0, vehicle=preset("generic-quad-x"), disturbances=DISTURBANCE,
                                    sensors=SensorModel(name="gyro-noise", gyro_noise_deg_s=noise))
            mission = fly(scenario, "as_flown", seed=args.seed, log_rate_hz=400.0)
            cells = []
            for rate in rates:
                path = Path(tmp) / f"noise{noise:g}_{rate:g}.bin"
                write_dataflash(path, ardupilot_style_frames(mission.frames, rate))
                result = replay_log(flightlog.read(path), mode="attitude", controllers=["as_flown"], spreads=False)
                fid = result.runs[0].fidelity
                cells.append(" / ".join(f"{fid[a]['ratio']:.3f}" for a in ("roll", "pitch", "yaw")))
            lines.append(f"| {noise:g} | " + " | ".join(cells) + " |")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
