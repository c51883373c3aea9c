"""``flightlog replay LOG``: explain the recorded flight, then fly it with other controllers.

Each recorded flight's airborne stretch is simulated on its own (fresh controller state, the
recorded state at its start) on the plant identified from the log, through the disturbance
reconstructed from the log. Prints the identified vehicle with provenance and ranges, the
reconstructed disturbance, then per run (the recorded flight, ``as_flown`` -- the self-replay
with ArduPilot's controllers and the log's gains -- and the counterfactual controllers) the
tracking tables over the recorded flights and phases, the fidelity per flight and axis (rmse of
simulated vs recorded, the setpoint's own rmse, their ratio), the output fidelity and, for every
run, the spread of its tracking error over the plant's uncertainty ranges. The self-replay block
says per flight which axes it explains (ratio <= ``RATIO_GOAL``); a counterfactual run marks the
rows of the other axes "(not supported)" and says that its numbers there describe the model, not
how this vehicle would have flown. ``--json`` writes the ``flightlog.replay/2`` document.
"""

from __future__ import annotations

import argparse

from flightlog.app.commands._common import check_output_file, write_text
from flightlog.errors import FlightLogError, UsageError
from flightlog.replay.disturbance_help import SPEC_HELP

MODES = ("attitude", "full")


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "replay", help="replay the log's setpoints through the simulated plant with each controller",
        description="Drive a simulated vehicle with the log's setpoints. attitude mode: the ATT setpoints and "
                    "the logged throttle drive the attitude loop and the rotational plant. full mode (default): "
                    "the position and altitude targets (PSCN/PSCE/PSCD TP*, or PSC/NTUN and CTUN DAlt in older "
                    "logs) drive the whole stack; a log without them is replayed in attitude mode, with a note "
                    "saying why. Only airborne stretches are simulated. The plant is identified from the log (hover "
                    "throttle, control effectiveness, motor lag, rate damping, each with provenance and range) "
                    "unless --vehicle is given; the disturbance is reconstructed from the recorded rates, "
                    "outputs and velocities; as-flown is ArduPilot's controller with the log's gains.")
    p.add_argument("log", help="a .bin, .log or .tlog file")
    p.add_argument("--controller", default="as-flown,hybrid,cascade-pid", metavar="LIST",
                   help="comma-separated controllers: as-flown (ArduPilot as the log flew it: the self-replay), "
                        "hybrid, cascade-pid (default all three)")
    p.add_argument("--mode", choices=MODES, default="full", help="attitude or full (default full)")
    p.add_argument("--vehicle", metavar="FILE.toml|PRESET", help="vehicle TOML file or preset name")
    p.add_argument("--disturbance", metavar="SPEC", help=f"disturbances for the simulated runs: {SPEC_HELP}")
    p.add_argument("--seed", type=int, default=1, help="seed of the disturbance random numbers (default 1)")
    p.add_argument("--tuning", default="as_logged", choices=("as_logged", "matched"),
                   help="gains of hybrid and cascade-pid: as_logged (the log's PARM; the hybrid's defaults; default) "
                        "or matched (the tuning-parity procedure on the replay's vehicle, outdoor environment; "
                        "cached per vehicle). as_flown always flies the log's gains")
    p.add_argument("--write-vehicle", metavar="FILE.toml",
                   help="also write the identified vehicle as a TOML file that --vehicle reads back")
    p.add_argument("--still-air", action="store_true",
                   help="do not reconstruct the disturbance (the simulated vehicles fly in still air; "
                        "explains nothing about the controllers; no self-replay)")
    p.add_argument("--no-spreads", action="store_true",
                   help="skip the re-runs at the ends of the plant's uncertainty ranges")
    p.add_argument("--quick", action="store_true",
                   help="keep the effectiveness priors instead of identifying it by output error "
                        "(a few dozen fewer simulations)")
    p.add_argument("--json", action="store_true", help="write the flightlog.replay/2 JSON document")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.set_defaults(run=run)


def _num(value, digits: int = 3) -> str:
    from flightlog.app.numfmt import number

    return number(value, digits, missing="-")


def _vehicle_lines(result) -> list[str]:
    ident = result.identified
    v = result.vehicle
    if ident is None:
        return [f"vehicle: {v.name} ({result.vehicle_source}), {v.frame}, {v.mass_kg:g} kg"]
    lines = [f"vehicle: identified from the log, {ident.frame} ({ident.frame_source})"]
    for name, est in ident.estimates().items():
        lines.append(f"  {name}: {_num(est.value)} [{_num(est.low)}, {_num(est.high)}] {est.unit}  "
                     f"{est.provenance}: {est.source}")
    return lines


def _disturbance_lines(result) -> list[str]:
    from flightlog.replay.describe import format_disturbances

    summary = result.reconstruction_summary()
    extra = format_disturbances(result.disturbances, result.seed)
    if not summary["available"]:
        lines = [f"disturbance: {summary['reason']}"]
    else:
        parts = [f"{axis} {_num(s['rms'])} {s['unit']}" for axis, s in summary["summary"].items()]
        lines = ["disturbance: reconstructed from the log (rms " + ", ".join(parts) + ")"]
    if extra:
        lines.append(f"extra disturbances: {extra}")
    if result.corrections:
        lines.append(f"attitude: {result.estimator_summary()['model']}")
    if result.positions:
        lines.append(f"position: {result.estimator_summary()['position']['model']}")
    return lines


def _fidelity_lines(run, support) -> list[str]:
    """Per flight: the fidelity table; on the self-replay which axes it explains, on a
    counterfactual run the axes where its numbers are not supported (the self-replay does not
    reproduce the recorded flight there)."""
    from flightlog.app.choices import RATIO_GOAL

    lines = []
    for fe, fid, out, spread in zip(run.evaluation.flights, run.flight_fidelity, run.flight_output_fidelity,
                                    run.spread or [{}] * len(run.flight_fidelity)):
        axes = [axis for axis, v in fid.items() if v["n"]]
        if not axes:
            continue
        lines.append(f"Flight {fe.flight.index}: fidelity (rmse simulated vs recorded, baseline setpoint vs recorded, "
                     "ratio, tracking rmse setpoint vs simulated and its spread over the plant's ranges)")
        lines.append(f"  {'axis':10s} {'rmse':>8s} {'baseline':>8s} {'ratio':>6s} {'tracking':>8s} {'spread':>17s} "
                     f"{'n':>6s}")
        unsupported = [axis for axis in axes if not support.supported(fe.flight.index, axis)]
        for axis in axes:
            v = fid[axis]
            mark = "  (not supported)" if run.role == "counterfactual" and axis in unsupported else ""
            lines.append(f"  {axis:10s} {_num(v['rmse']):>8s} {_num(v['baseline_rmse']):>8s} {_num(v['ratio'], 2):>6s} "
                         f"{_num(v['tracking_rmse']):>8s} {_spread(spread.get(axis)):>17s} {v['n']:>6d} {v['unit']}"
                         f"{mark}")
        if out:
            lines.append("  outputs (rmse simulated vs recorded, ratio to the recorded spread): " + ", ".join(
                f"{axis} {_num(v['rmse'])} ({_num(v['ratio'], 2)})" for axis, v in out.items()))
        if run.role == "self_replay":
            explained = [axis for axis in axes if axis not in unsupported]
            lines.append(f"  the self-replay explains (ratio <= {RATIO_GOAL:g}): "
                         + (", ".join(explained) if explained else "no axis")
                         + ("; not (ratio): " + ", ".join(f"{axis} {_num(support.ratios.get((fe.flight.index, axis)), 3)}"
                                                           for axis in unsupported) if unsupported else ""))
        elif run.role == "counterfactual" and unsupported:
            lines.append(f"  not supported by this log on {', '.join(unsupported)}: "
                         + (support.reason if support.reason else
                            "the self-replay does not reproduce the recorded flight there")
                         + "; this run's numbers on those axes, here and in the tables above, describe the model, "
                           "not how this vehicle would have flown")
    return lines


def _spread(entry) -> str:
    if not entry or entry.get("variants", 0) == 0:
        return "-"
    return f"{_num(entry['low'])}-{_num(entry['high'])}"


def format_replay(result) -> str:
    """The terminal report: vehicle, disturbance, then one block per run."""
    from flightlog.app.replay_support import support_of
    from flightlog.evaluation.tables import flight_tables
    from flightlog.replay.describe import format_windows
    from flightlog.replay.tuning import format_tuning

    lines = [f"{result.log.source.path}: replay in {result.mode} mode"
             + (f" (asked for {result.requested_mode})" if result.mode != result.requested_mode else "")
             + (f"; {format_windows(result.windows_s)} s since boot" if result.windows_s else "; nothing replayed")]
    lines += _vehicle_lines(result) + _disturbance_lines(result)
    support = support_of(result)
    blocks = [("recorded", "recorded", result.recorded, None)] + [
        (run.name, run.role.replace("_", "-"), run.evaluation, run) for run in result.runs]
    for name, role, evaluation, run in blocks:
        lines.append("")
        lines.append(f"=== run: {name} ({role}) ===")
        if run is not None and run.tuning:
            lines.append(f"tuning {format_tuning(run.tuning)}")
        for fe in evaluation.flights:
            lines.append(flight_tables(fe))
        if run is not None:
            lines += _fidelity_lines(run, support)
    if result.notes:
        lines.append("")
        lines.append("Notes:")
        lines += [f"  {note}" for note in result.notes]
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    import flightlog
    from flightlog.app.commands.simulate import load_vehicle_arg
    from flightlog.jsonout import dumps
    from flightlog.replay.disturbances import parse_spec
    from flightlog.replay.log_replay import replay_log
    from flightlog.replay.registry import known_spellings, parse_controller_list

    try:
        controllers = parse_controller_list(args.controller)
    except UsageError as exc:
        raise UsageError(f"--controller: {exc}") from None
    if not controllers:
        raise UsageError(f"--controller: give at least one of {known_spellings()}")
    disturbances = parse_spec(args.disturbance) if args.disturbance else None
    vehicle = load_vehicle_arg(args.vehicle)
    check_output_file(args.output)
    if args.write_vehicle:
        check_output_file(args.write_vehicle, "--write-vehicle")
    log = flightlog.read(args.log)
    from flightlog.ardupilot import log_heli_evidence as heli_evidence

    heli = heli_evidence(log)
    if heli:
        raise FlightLogError(f"{args.log}: a traditional helicopter ({heli}): not replayed: the replay's plant "
                             "is a multirotor (motor thrusts mixed into roll, pitch, yaw and lift) and does not "
                             "model a collective-pitch rotor; 'flightlog metrics' scores its attitude tracking")
    t0, t1 = log.time_range_s
    if not (t0 == t0 and t1 == t1) and any(len(t) for t in log.tables.values()):
        raise FlightLogError(f"{args.log}: no record carries a time (no TimeUS/TimeMS, no GPS time): the airborne "
                             "stretches the replay simulates cannot be placed, so nothing is replayed (this is "
                             "not a ground test: whether it flew cannot be told)")
    result = replay_log(log, mode=args.mode, controllers=controllers, vehicle=vehicle,
                        disturbances=disturbances, seed=args.seed, reconstruct_disturbance=not args.still_air,
                        spreads=not args.no_spreads, identify_by_output_error=not args.quick,
                        tuning=args.tuning)
    if args.write_vehicle:
        if result.identified is None:
            raise UsageError(f"--write-vehicle: {args.log}: no vehicle was identified (the replay used "
                             f"{result.vehicle_source})")
        write_text(result.identified.vehicle_toml(args.log), args.write_vehicle, "replay")
    text = dumps(result.to_dict()) if args.json else format_replay(result)
    write_text(text, args.output, "replay")
    return 0

