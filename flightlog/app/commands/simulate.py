"""``flightlog simulate --scenario NAME [--seed N] [--duration S] [--controller C] [--tuning T] -o OUT.bin``.

Flies a synthetic mission through the replay plant and controller and writes it as a DataFlash
log, with ``OUT.truth.json`` beside it: the true phases (seconds since boot), the vehicle, the
disturbances, the sensor model, the seed, the tuning the controller flew (``as_logged`` or
``matched``, :mod:`flightlog.replay.tuning`) and the plant variant (``--plant``).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys

from flightlog.app.commands._common import check_output_file
from flightlog.errors import UsageError
from flightlog.replay.disturbance_help import SPEC_HELP

SCENARIO_HELP = ("penstock: inspection mission in a 12.4 m / 64.3 m-elevation penstock (GPS-denied, "
                 "chimney airflow); outdoor-wind: the paper's force-5 position test in 9 m/s Dryden wind")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="fly a synthetic mission and write it as a .bin log with its truth",
                       description="Fly a scenario mission with the replay plant (RK4, 400 Hz) and a controller, "
                                   "and write a DataFlash log (ArduCopter 4.x message layouts) plus "
                                   "OUT.truth.json with the true phases, vehicle, disturbances and seed.")
    p.add_argument("--scenario", required=True, metavar="NAME", help=SCENARIO_HELP)
    p.add_argument("--seed", type=int, default=1, help="seed of the disturbance random numbers (default 1)")
    p.add_argument("--duration", type=float, default=1500.0, metavar="S",
                   help="mission length from arming to the end of landing, s (default 1500; at least 180)")
    p.add_argument("--controller", default="hybrid", metavar="NAME",
                   help="hybrid (adaptive backstepping + PID, default), cascade-pid (ArduPilot structure, "
                        "4.5 defaults) or as-flown (ArduPilot's controllers with input shaping and feed-forward)")
    p.add_argument("--vehicle", metavar="FILE.toml|PRESET",
                   help="vehicle TOML file or preset name (default penstock-quad)")
    p.add_argument("--disturbance", metavar="SPEC",
                   help=f"replace the scenario's disturbances: {SPEC_HELP}")
    p.add_argument("--tuning", default="as_logged", choices=("as_logged", "matched"),
                   help="the controller's gains: as_logged (its defaults, default) or matched (the tuning-parity "
                        "procedure for this vehicle in this scenario's environment; cached per vehicle)")
    p.add_argument("--plant", metavar="VARIANT",
                   help="fly the plant off by a stated amount while the controller keeps the nominal vehicle: "
                        "mass+20%%, mass-20%%, inertia+40%%, inertia-40%%, motor-lag x2, delay+20ms, ...")
    p.add_argument("--sensors", metavar="MODEL",
                   help="replace the scenario's sensor model: ideal, penstock, outdoor-gps")
    p.add_argument("--rate", type=float, default=10.0, metavar="HZ",
                   help="log rate of ATT/RATE/PSC*/CTUN/RCOU, Hz (default 10)")
    p.add_argument("-o", "--output", required=True, metavar="OUT.bin", help="log file to write")
    p.set_defaults(run=run)


def load_vehicle_arg(text: str | None):
    """A vehicle from ``--vehicle``: a TOML path, a preset name, or None for the default."""
    from pathlib import Path

    from flightlog.replay.vehicle import available_presets, load_vehicle, preset

    if text is None:
        return None
    if text in available_presets():
        return preset(text)
    if not Path(text).exists():
        raise UsageError(f"--vehicle: {text} is neither a file nor a preset ({', '.join(available_presets())})")
    return load_vehicle(text)


def run(args: argparse.Namespace) -> int:
    from flightlog.replay.disturbances import parse_spec
    from flightlog.replay.mission import fly, truth_path, write_mission
    from flightlog.replay.registry import canonical_name
    from flightlog.replay.robustness import parse_variant
    from flightlog.replay.scenarios import scenario
    from flightlog.replay.sensors import sensor_model
    from flightlog.replay.tuning import environment_of, format_tuning

    try:
        canonical_name(args.controller)
    except UsageError as exc:
        raise UsageError(f"--controller: {exc}") from None
    if not args.rate > 0:
        raise UsageError("--rate must be positive")
    kwargs = {}
    vehicle = load_vehicle_arg(args.vehicle)
    if vehicle is not None:
        kwargs["vehicle"] = vehicle
    if args.disturbance is not None:
        kwargs["disturbances"] = parse_spec(args.disturbance)
    if args.sensors is not None:
        try:
            kwargs["sensors"] = sensor_model(args.sensors)
        except UsageError as exc:
            raise UsageError(f"--sensors: {exc}") from None
    try:
        variant = parse_variant(args.plant) if args.plant is not None else None
    except UsageError as exc:
        raise UsageError(f"--plant: {exc}") from None
    nominal = scenario(args.scenario, args.duration, **kwargs)
    mission_scenario = nominal
    if variant is not None and not variant.nominal:
        mission_scenario = dataclasses.replace(nominal, sensors=variant.sensors(nominal.sensors))
    check_output_file(args.output)
    check_output_file(truth_path(args.output), "-o (its truth file)")
    mission = fly(mission_scenario, args.controller, seed=args.seed, log_rate_hz=args.rate, tuning=args.tuning,
                  tuning_env=environment_of(nominal),
                  plant=variant.plant(nominal.vehicle) if variant is not None and not variant.nominal else None,
                  robustness="" if variant is None or variant.nominal else variant.name)
    bin_path, truth_path, size = write_mission(mission, args.output)
    phases = ", ".join(f"{p['name']} {p['start_s']:.1f}-{p['end_s']:.1f} s" for p in mission.truth["phases"])
    print(f"wrote {bin_path} ({size / 1e6:.2f} MB) and {truth_path.name}: {mission_scenario.name}, "
          f"{mission.controller}, seed {args.seed}; phases {phases or 'none (the vehicle never flew)'}",
          file=sys.stderr)
    print(f"tuning {format_tuning(mission.truth['tuning'])}"
          + (f"; plant {variant.name} (the controller keeps the nominal vehicle)"
             if variant is not None and not variant.nominal else ""), file=sys.stderr)
    return 0
