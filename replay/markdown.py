"""A replay as a markdown table (for the README / docs): recorded and simulated runs side by side.

    cd /work/main && python -m flightlog.replay.markdown ../shared/real_logs/beastayyg__sample.bin > docs/replay_real_log.md
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flightlog.replay.describe import format_windows

AXES = ("x", "y", "z", "alt", "roll", "pitch", "yaw")


def _fmt(value, digits: int = 3) -> str:
    if value is None or not isinstance(value, (int, float)) or not math.isfinite(value):
        return "-"
    return f"{value:.{digits}g}"


def replay_markdown(doc: dict, *, title: str, command: str) -> str:
    """Markdown for a ``flightlog.replay/2`` document: per flight and phase, mean |e| / std / % per run,
    then the fidelity (self-replay first), the counterfactuals' spreads and the disturbance."""
    runs = doc["runs"]
    lines = [f"# {title}", "", f"Produced with `{command}`.", "",
             f"Log: `{Path(doc['log']['path']).name}` ({doc['log'].get('firmware') or 'unknown firmware'}), "
             f"replay mode **{doc['mode']}** (asked: {doc['requested_mode']}), "
             f"{format_windows(doc.get('windows_s') or [doc['window_s']])} s since boot "
             "(each flight's airborne stretch simulated on its own). Simulated vehicle: "
             f"{doc['vehicle']['simulated']['name']} ({doc['vehicle']['source']}), through the disturbance "
             "reconstructed from the log.", "",
             "Each cell: mean |error| / standard deviation / error as % of the mean |actual| (paper Tables I-III), "
             "for the recorded flight and for each controller driven by the same setpoints.", ""]
    flights = runs[0]["flights"]
    for f_index, flight in enumerate(flights):
        lines.append(f"## Flight {flight['index']} ({flight['start_s']:.1f}-{flight['end_s']:.1f} s)")
        lines.append("")
        header = "| phase | axis | unit | " + " | ".join(r["name"] for r in runs) + " |"
        lines += [header, "|" + "---|" * (3 + len(runs))]
        for p_index, phase in enumerate(flight["phases"]):
            for axis in AXES:
                cells = []
                unit = ""
                for run in runs:
                    try:
                        metrics = run["flights"][f_index]["phases"][p_index]["metrics"]
                    except (IndexError, KeyError):
                        metrics = []
                    m = next((m for m in metrics if m["axis"] == axis), None)
                    if m is None:
                        cells.append("-")
                        continue
                    unit = m["unit"]
                    pct = m.get("percent_of_mean_actual")
                    cells.append(f"{_fmt(m['mean_abs_error'])} / {_fmt(m['std_error'])} / "
                                 f"{_fmt(pct, 2) + '%' if pct is not None else '-'}")
                if all(c == "-" for c in cells):
                    continue
                lines.append(f"| {phase['name']} | {axis} | {unit} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Fidelity", "", "Per run (role in brackets): rmse of the simulated against the recorded actual / "
              "rmse of the setpoint against the recorded actual (the baseline) = their ratio, inside the replayed "
              "airborne windows of all flights. The self-replay's ratio says whether the model explains the flight.", "",
              "| run | " + " | ".join(AXES) + " |", "|" + "---|" * (1 + len(AXES))]
    for run in runs[1:]:
        fid = run.get("fidelity", {})
        cells = []
        for a in AXES:
            entry = fid.get(a)
            if not entry or entry.get("rmse") is None:
                cells.append("-")
                continue
            cells.append(f"{_fmt(entry['rmse'])} / {_fmt(entry.get('baseline_rmse'))} {entry['unit']} = "
                         f"{_fmt(entry.get('ratio'), 2)}")
        lines.append(f"| {run['name']} ({run.get('role', '')}) | " + " | ".join(cells) + " |")
    spreads = [(run["name"], flight["index"], axis, entry) for run in runs[1:] for flight in run.get("flights", [])
               for axis, entry in (flight.get("spread") or {}).items() if axis in AXES and entry.get("variants")]
    if spreads:
        lines += ["", "Tracking rmse (recorded setpoint vs simulated) with its spread over the plant's uncertainty "
                  "ranges:", "", "| run | flight | axis | tracking | low | high |", "|---|---|---|---|---|---|"]
        lines += [f"| {name} | {index} | {axis} | {_fmt(e['tracking_rmse'])} | {_fmt(e['low'])} | {_fmt(e['high'])} |"
                  for name, index, axis, e in spreads]
    recon = doc.get("reconstruction") or {}
    if recon.get("available"):
        lines += ["", "Reconstructed disturbance (rms over the windows): " + ", ".join(
            f"{axis} {_fmt(v['rms'])} {v['unit']}" for axis, v in recon.get("summary", {}).items()) + "."]
    notes = [i["message"] for i in doc.get("issues", []) if i.get("kind") == "replay"]
    if notes:
        lines += ["", "Notes:", ""] + [f"* {n}" for n in notes]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    import flightlog
    from flightlog.jsonout import json_safe
    from flightlog.replay.log_replay import replay_log

    parser = argparse.ArgumentParser(description="replay a log and print the markdown table")
    parser.add_argument("log")
    parser.add_argument("--mode", default="full", choices=("attitude", "full"))
    args = parser.parse_args(argv)
    result = replay_log(flightlog.read(args.log), mode=args.mode)
    doc = json_safe(result.to_dict())
    command = f"python -m flightlog.replay.markdown {args.log}" + (f" --mode {args.mode}" if args.mode != "full" else "")
    sys.stdout.write(replay_markdown(doc, title="Replay of a real log: recorded, as flown, hybrid, cascade PID",
                                     command=command))
    return 0


if __name__ == "__main__":
    sys.exit(main())
