"""Replay speed: simulated seconds per wall-clock second for the 1500 s penstock mission at 400 Hz.

The penstock scenario flies with everything on: the chimney flow with Dryden turbulence and gust
torques, recirculation, ceiling/wall and ground effects, rotor drag / flapping / inflow in the
plant, and the sensor model (delay, estimator lag, gyro and accelerometer filters and noise).

    cd /work/main && python bench/replay.py            # both controllers, 3 repeats

Prints, per controller:

* ``loop``: the compiled closed loop alone (reference, disturbances and sensor errors prepared
  beforehand, kernels already compiled), with the penstock's disturbances, the rotor
  aerodynamics and the sensor model on -- goal >= 1000x real time;
* ``fly``: scenario -> reference -> disturbances -> loop -> log frames, in-process;
* ``simulate CLI``: ``python -m flightlog simulate --scenario penstock -o OUT.bin`` end to end in
  a fresh process (imports, numba cache load, writing the .bin and the truth) -- goal >= 300x.

The best of the repeats is reported (the machine is shared); CPU time is shown beside wall time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

import numpy as np  # noqa: E402

from flightlog.replay.controllers.base import MEM_SIZE  # noqa: E402
from flightlog.replay.mission import fly  # noqa: E402
from flightlog.replay.plant import initial_state  # noqa: E402
from flightlog.replay.registry import make_controller  # noqa: E402
from flightlog.replay.scenarios import penstock  # noqa: E402
from flightlog.replay.simulate import REC_SIZE, prepare_run, run_loop  # noqa: E402


def time_loop(controller_name: str, repeats: int) -> tuple[float, float, float]:
    """The compiled loop alone on the penstock scenario with everything on: its disturbances
    (chimney flow with Dryden turbulence, recirculation, ceiling and walls, ground effect), the
    plant's rotor aerodynamics and the penstock sensor model (delay, estimator lag, noise, filters)."""
    scenario = penstock()
    reference = scenario.reference()
    vehicle = scenario.vehicle
    ctrl = make_controller(controller_name, vehicle)
    prepared = prepare_run(vehicle, reference, disturbances=scenario.disturbances, sensors=scenario.sensors,
                           rng=np.random.default_rng(1))
    assert prepared.sensor[0] == 1.0 and len(scenario.disturbances.members) >= 4
    n = len(reference.time_s)
    record_every = 40
    gains = np.ascontiguousarray(ctrl.packed_gains())
    times = np.ascontiguousarray(reference.time_s, dtype=np.float64)
    values = np.ascontiguousarray(reference.values)
    armed = np.ascontiguousarray(reference.armed, dtype=np.bool_)
    best_wall, best_cpu = np.inf, np.inf
    for _ in range(repeats + 1):  # the first call loads the compiled kernels
        rec = np.zeros(((n + record_every - 1) // record_every, REC_SIZE))
        events = np.zeros(2, dtype=np.int64)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        run_loop(int(ctrl.kernel_id), gains, np.zeros(MEM_SIZE), prepared.plant, initial_state(), times, values,
                 prepared.ext, prepared.ext_every, armed, reference.dt_s, record_every, rec, events,
                 prepared.sensor, prepared.sens_err, prepared.ring_depth, prepared.att_offset)
        wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
        best_wall, best_cpu = min(best_wall, wall), min(best_cpu, cpu)
    return float(reference.time_s[-1]), best_wall, best_cpu


def time_fly(controller_name: str, repeats: int) -> tuple[float, float]:
    best = np.inf
    for _ in range(repeats):
        wall0 = time.perf_counter()
        mission = fly(penstock(), controller_name, seed=1)
        best = min(best, time.perf_counter() - wall0)
    return float(mission.reference.time_s[-1]), best


def time_cli(controller_name: str, repeats: int) -> tuple[float, float]:
    best = np.inf
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder) / "penstock.bin"
        for _ in range(repeats):
            wall0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "flightlog", "simulate", "--scenario", "penstock",
                            "--controller", controller_name, "-o", str(out)], check=True, env=env, cwd=folder,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            best = min(best, time.perf_counter() - wall0)
        size = out.stat().st_size
    return best, size


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--controller", action="append", help="hybrid and/or cascade-pid (default both)")
    args = parser.parse_args(argv)
    names = args.controller or ["hybrid", "cascade-pid"]
    print(f"penstock mission, 400 Hz RK4, {os.cpu_count()} CPUs, best of {args.repeats}")
    for name in names:
        sim_s, wall, cpu = time_loop(name, args.repeats)
        print(f"{name:12s} loop          {sim_s:7.0f} s simulated in {wall:6.3f} s wall ({cpu:6.3f} s CPU): "
              f"{sim_s / wall:7.0f}x real time (goal 1000x; {sim_s / cpu:.0f}x per CPU second)")
        sim_s, wall = time_fly(name, args.repeats)
        print(f"{name:12s} fly           {sim_s:7.0f} s simulated in {wall:6.3f} s wall: {sim_s / wall:7.0f}x real time")
        wall, size = time_cli(name, args.repeats)
        print(f"{name:12s} simulate CLI  {sim_s:7.0f} s simulated in {wall:6.3f} s wall (.bin {size / 1e6:.1f} MB): "
              f"{sim_s / wall:7.0f}x real time (goal 300x)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
