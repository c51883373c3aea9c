"""Print the flights, phases, endings and flags the segmentation finds in ../shared/real_logs as
the markdown tables of docs/phases_real_logs.md (``--readme``: the short table of the README).

    python scripts/phases_table.py > /tmp/table.md
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import flightlog
from flightlog.evaluation.phases import segment_log

REAL_LOGS = Path(__file__).resolve().parents[1].parent / "shared" / "real_logs"


def _span(a: float, b: float) -> str:
    return f"{a:.1f}-{b:.1f}"


def _t(value: float) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.1f}"


def rows(readme: bool) -> list[str]:
    out = []
    for path in sorted(p for p in REAL_LOGS.iterdir() if p.suffix.lower() in {".bin", ".log", ".tlog"}):
        log = flightlog.read(path)
        seg = segment_log(log)
        fw = log.firmware.string if log.firmware else "unknown"
        ground = [g for g in seg.flags if g.kind == "ground_test"]
        if not seg.flights:
            why = "; ".join(g.message for g in ground[:2]) or "; ".join(seg.notes[-1:])
            out.append(f"| `{path.name}` | {fw} | - | no flight: {len(ground)} ground test(s) | | | | | "
                       + ("" if readme else f"| {why} |"))
            continue
        for f in seg.flights:
            ph = {p.name: p for p in f.phases}
            cells = [f"`{path.name}`", fw, str(f.index), _span(f.start_s, f.end_s), _t(f.liftoff_s), _t(f.touchdown_s),
                     _span(ph["takeoff"].start_s, ph["takeoff"].end_s) if "takeoff" in ph else "-",
                     _span(ph["flight"].start_s, ph["flight"].end_s) if "flight" in ph else "-",
                     _span(ph["land"].start_s, ph["land"].end_s) if "land" in ph else "-",
                     f.ending + (f" from {f.crash_window.start_s:.1f}" if f.crash_window else "")]
            if not readme:
                kinds: dict[str, int] = {}
                for g in f.flags:
                    kinds[g.kind] = kinds.get(g.kind, 0) + 1
                cells.append(", ".join(f"{k} x{n}" if n > 1 else k for k, n in sorted(kinds.items())) or "-")
                cells.append(f"takeoff end: {ph['takeoff'].end_reason}" if "takeoff" in ph else "")
            out.append("| " + " | ".join(cells) + " |")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--readme", action="store_true")
    args = ap.parse_args()
    head = "| log | firmware | # | armed | liftoff | touchdown | takeoff | flight | land | ending |"
    sep = "|---|---|---|---|---|---|---|---|---|---|"
    if not args.readme:
        head += " flags | reasons |"
        sep += "---|---|"
    print(head)
    print(sep)
    print("\n".join(rows(args.readme)))


if __name__ == "__main__":
    main()
