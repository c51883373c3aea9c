"""``flightlog tune``: the matched gains of each controller for a vehicle (tuning parity).

Runs (or reads from the per-vehicle cache) the procedure of ``flightlog.replay.tuning`` for
every controller asked for and prints, per controller, the cost before and after, its terms,
the gain factors, the margins and the cache file; ``--json`` writes the results.
"""

from __future__ import annotations

import argparse
import sys

from flightlog.app.commands._common import check_output_file, write_text
from flightlog.errors import UsageError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tune", help="tune every controller for a vehicle by the same procedure (matched tuning)",
        description="Tuning parity: each controller's gains are optimised on the same test flight (steps, moves "
                    "and hover in the environment's disturbances and sensor noise), by the same cost (time-weighted "
                    "tracking error plus effort) and the same budget of evaluations, then checked for margins "
                    "(loop gain x1.5 and x2, delay margin). Results are cached per vehicle; the cache is never "
                    "needed for correctness.")
    p.add_argument("--vehicle", metavar="FILE.toml|PRESET", help="vehicle TOML file or preset (default penstock-quad)")
    p.add_argument("--environment", default="penstock", choices=("penstock", "outdoor", "calm"),
                   help="disturbances and sensors of the test flight (default penstock)")
    p.add_argument("--controller", default="hybrid,cascade-pid", metavar="LIST",
                   help="controllers to tune: hybrid, cascade-pid (default both)")
    p.add_argument("--budget", type=int, default=None, metavar="N",
                   help="evaluations per controller (default 160; the same for every controller)")
    p.add_argument("--seed", type=int, default=None, help="seed of the search and of the test flight's draws")
    p.add_argument("--no-cache", action="store_true", help="tune again and do not write the cache")
    p.add_argument("--json", action="store_true", help="write the results as JSON (flightlog.tuning/2)")
    p.add_argument("-o", "--output", metavar="FILE", help="write to FILE instead of stdout")
    p.set_defaults(run=run)


def format_result(result, cache: str | None) -> str:
    from flightlog.replay.tuning import format_tuning

    lines = [format_tuning(result)]
    if result.cost_terms:
        lines.append("  cost terms: " + ", ".join(f"{k} {v:.3g}" for k, v in result.cost_terms.items()))
    if result.knobs:
        lines.append("  gain factors: " + ", ".join(f"{k} x{v:.3g}" for k, v in result.knobs.items()))
    lines.append("  gains: " + ", ".join(f"{k} {v:.4g}" for k, v in result.gains.items()))
    if cache:
        lines.append(f"  cache: {cache}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from flightlog.app.commands.simulate import load_vehicle_arg
    from flightlog.jsonout import dumps
    from flightlog.replay.registry import parse_controller_list
    from flightlog.replay.tuning import (
        DEFAULT_BUDGET, DEFAULT_SEED, PROCEDURE, TUNED_CONTROLLERS, cache_path, environment, matched_tuning,
    )
    from flightlog.replay.vehicle import preset

    try:
        names = parse_controller_list(args.controller)
    except UsageError as exc:
        raise UsageError(f"--controller: {exc}") from None
    untuned = [n for n in names if n not in TUNED_CONTROLLERS]
    if untuned or not names:
        raise UsageError(f"--controller: the procedure tunes {', '.join(TUNED_CONTROLLERS)}"
                         + (f", not {', '.join(untuned)}" if untuned else ""))
    budget = DEFAULT_BUDGET if args.budget is None else args.budget
    if budget < 1:
        raise UsageError("--budget must be at least 1")
    seed = DEFAULT_SEED if args.seed is None else args.seed
    vehicle = load_vehicle_arg(args.vehicle) or preset("penstock-quad")
    env = environment(args.environment)
    check_output_file(args.output)
    use_cache = not args.no_cache
    results = [matched_tuning(name, vehicle, env, budget=budget, seed=seed, use_cache=use_cache) for name in names]
    cache = str(cache_path(vehicle, env)) if use_cache else None
    if args.json:
        text = dumps({"schema": PROCEDURE, "vehicle": vehicle.to_dict(), "environment": env.describe(),
                      "cache": cache, "controllers": [r.to_dict() for r in results]})
    else:
        text = (f"tuning parity for {vehicle.name} in the {env.name} environment "
                f"(budget {budget} evaluations per controller, seed {seed})\n"
                + "\n".join(format_result(r, cache) for r in results) + "\n")
    write_text(text, args.output, "tune")
    if cache:
        print(f"flightlog tune: matched gains cached in {cache}", file=sys.stderr)
    return 0
