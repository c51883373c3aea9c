"""Render a flightlog HTML report in headless Chromium and check the screenshot is not blank.

    python bench/screenshot.py REPORT.html [-o docs/report_screenshot.png] [--height 4000]
    python bench/screenshot.py --log LOG [-o ...]      # make the report first (into a temp dir)

Uses Debian's ``chromium`` with networking switched off; the page must render from itself alone.

``docs/report_screenshot.png`` (the top of the report: header, verdict, summary) was made with::

    flightlog report ../shared/real_logs/andy8901__log_11_2026-6-3-09-17-42.bin -o /tmp/shot/andy.html
    python bench/screenshot.py /tmp/shot/andy.html -o docs/report_screenshot.png --height 1100
Exit code 0 when the PNG exists and is not blank (enough distinct colours and non-white pixels).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CHROMIUM_FLAGS = (
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
    "--hide-scrollbars",
)


def find_chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    raise SystemExit("screenshot: no chromium found (apt-get install -y chromium)")


def screenshot(html: Path, png: Path, width: int = 1280, height: int = 4000, timeout_s: float = 120.0) -> float:
    """Screenshot ``html`` into ``png``; returns the seconds Chromium took."""
    png.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="flightlog-chromium-") as profile:
        cmd = [find_chromium(), *CHROMIUM_FLAGS, f"--user-data-dir={profile}", f"--screenshot={png.resolve()}",
               f"--window-size={width},{height}", html.resolve().as_uri()]
        start = time.perf_counter()
        subprocess.run(cmd, check=True, timeout=timeout_s, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def blank_check(png: Path) -> dict:
    """Statistics that tell a rendered page from a blank one."""
    from matplotlib.image import imread

    img = imread(str(png))
    rgb = (img[..., :3] * 255).astype(np.uint8) if img.dtype != np.uint8 else img[..., :3]
    flat = rgb.reshape(-1, 3)
    non_white = float(np.mean(np.any(flat < 245, axis=1)))
    step = max(1, flat.shape[0] // 200_000)
    colours = int(np.unique(flat[::step], axis=0).shape[0])
    return {"width": rgb.shape[1], "height": rgb.shape[0], "non_white_fraction": non_white, "colours": colours,
            "blank": non_white < 0.02 or colours < 16}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("html", nargs="?", help="report HTML file")
    ap.add_argument("--log", help="make a report of this log first")
    ap.add_argument("-o", "--output", default="docs/report_screenshot.png")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=4000)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flightlog-report-") as tmp:
        if args.log:
            from flightlog.app.cli import main as cli_main

            html = Path(tmp) / "report.html"
            code = cli_main(["report", args.log, "-o", str(html)])
            if code != 0:
                return code
        elif args.html:
            html = Path(args.html)
        else:
            ap.error("give a report HTML file or --log LOG")
        seconds = screenshot(html, Path(args.output), args.width, args.height)
    stats = blank_check(Path(args.output))
    print(f"screenshot {args.output}: {stats['width']}x{stats['height']} px, "
          f"{stats['non_white_fraction']:.1%} non-white, {stats['colours']} colours, chromium {seconds:.1f} s")
    if stats["blank"]:
        print("screenshot: the page looks blank", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
