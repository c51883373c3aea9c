"""Static figures as SVG: small multiples of x/y panels (spectra, step responses, histograms), heat
maps (spectrograms) and grouped bars.

Each function takes plain arrays in :class:`XYPanel` / :class:`Heat` records and returns a
:class:`~flightlog.app.report.timechart.Figure` without script data: the numbers behind these
figures are in the tables next to them (and in the JSON), so they read the same with or without
JavaScript. Axes may be logarithmic; lines break at NaN; a panel without data says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from flightlog.app.report import png, svg
from flightlog.app.report.timechart import Figure


@dataclass(frozen=True)
class Line:
    """A line through ``(x, y)``; ``steps=True`` draws a histogram outline (``x`` has one more
    value than ``y``: bin edges)."""

    x: np.ndarray
    y: np.ndarray
    colour: str
    name: str = ""
    dash: bool = False
    width: float = 1.3
    opacity: float = 1.0
    steps: bool = False


@dataclass(frozen=True)
class Band:
    """A filled band between ``low`` and ``high`` over ``x`` (an uncertainty range)."""

    x: np.ndarray
    low: np.ndarray
    high: np.ndarray
    colour: str
    name: str = ""
    opacity: float = 0.22


@dataclass(frozen=True)
class VLine:
    """A vertical line at ``x`` (a filter frequency) labelled at the top."""

    x: float
    label: str = ""
    colour: str = "#555555"
    dash: bool = True


@dataclass(frozen=True)
class XSpan:
    """A shaded x interval (a notch's bandwidth)."""

    x0: float
    x1: float
    colour: str
    name: str = ""
    opacity: float = 0.15


@dataclass(frozen=True)
class Heat:
    """A heat map: ``z[j, i]`` over x bin ``i`` (edges ``x_edges``) and y bin ``j`` (``y_edges``),
    coloured over ``z_range`` (log10 of z when ``z_log``); NaN cells are white."""

    x_edges: np.ndarray
    y_edges: np.ndarray
    z: np.ndarray
    z_label: str
    z_range: tuple[float, float] | None = None
    z_log: bool = True


@dataclass(frozen=True)
class XYPanel:
    """One panel of a small-multiples figure."""

    title: str
    x_label: str
    y_label: str
    lines: tuple[Line, ...] = ()
    bands: tuple[Band, ...] = ()
    vlines: tuple[VLine, ...] = ()
    xspans: tuple[XSpan, ...] = ()
    hlines: tuple[float, ...] = ()
    heat: Heat | None = None
    x_log: bool = False
    y_log: bool = False
    x_range: tuple[float, float] | None = None
    y_range: tuple[float, float] | None = None
    note: str = ""


MARGIN_L, MARGIN_R, MARGIN_T, MARGIN_B = 54.0, 12.0, 22.0, 36.0
GAP = 18.0


def _range(values: list[np.ndarray], log: bool, fixed: tuple[float, float] | None,
           include: Sequence[float] = ()) -> tuple[float, float]:
    if fixed is not None:
        return fixed
    if log:
        pos = [np.asarray(v, dtype=np.float64) for v in values]
        pos = [v[np.isfinite(v) & (v > 0)] for v in pos]
        pos = [v for v in pos if v.size]
        if not pos:
            return 1.0, 10.0
        lo, hi = min(float(v.min()) for v in pos), max(float(v.max()) for v in pos)
        if hi <= lo:
            return lo / 2, hi * 2
        pad = (math.log10(hi) - math.log10(lo)) * 0.04
        return 10 ** (math.log10(lo) - pad), 10 ** (math.log10(hi) + pad)
    return svg.padded_range(values, pad=0.04, include=include)


def _heat_image(heat: Heat, xs: svg.Scale, ys: svg.Scale) -> tuple[str, tuple[float, float]]:
    z = np.asarray(heat.z, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        zz = np.where(z > 0, np.log10(z), np.nan) if heat.z_log else z.copy()
    if heat.z_range is not None:
        lo, hi = (math.log10(v) if heat.z_log else v for v in heat.z_range)
    else:
        ok = zz[np.isfinite(zz)]
        lo, hi = (float(np.percentile(ok, 2)), float(np.percentile(ok, 99.5))) if ok.size else (0.0, 1.0)
    if hi <= lo:
        hi = lo + 1.0
    rgb = png.colour_map((zz - lo) / (hi - lo))[::-1]  # first image row = top = highest y bin
    uri = png.data_uri(png.encode_rgb(rgb))
    x0, x1 = xs(float(heat.x_edges[0])), xs(float(heat.x_edges[-1]))
    y0, y1 = ys(float(heat.y_edges[-1])), ys(float(heat.y_edges[0]))
    image = (f'<image{svg.attrs(x=x0, y=y0, width=float(x1 - x0), height=float(y1 - y0), preserveAspectRatio="none", class_="heat")}'
             f' href="{uri}"/>')
    return image, (10 ** lo, 10 ** hi) if heat.z_log else (lo, hi)


def _colour_bar(x: float, y: float, h: float, z_range: tuple[float, float], label: str, log: bool) -> str:
    steps = 40
    fr = np.linspace(1, 0, steps)
    rgb = png.colour_map(fr)[:, None, :]
    uri = png.data_uri(png.encode_rgb(rgb))
    out = [f'<image{svg.attrs(x=x, y=y, width=10.0, height=h, preserveAspectRatio="none", class_="heat")} href="{uri}"/>',
           svg.rect(x, y, 10, h, class_="frame")]
    scale = svg.Scale(z_range[0], z_range[1], y + h, y, log=log)
    ticks = scale.ticks(4)
    for v in ticks:
        out.append(svg.text(x + 13, scale(v) + 3, svg.tick_label(v, scale.step(4)), cls="tk"))
    return "".join(out)


def _thin(ticks: list[float], most: int) -> list[float]:
    """Every k-th tick so that at most ``most`` remain (log axes over many decades)."""
    step = max(1, -(-len(ticks) // most))
    return ticks[::step]


def _panel(p: XYPanel, x: float, y: float, w: float, h: float) -> str:
    xl, xr, yt, yb = x + MARGIN_L, x + w - MARGIN_R, y + MARGIN_T, y + h - MARGIN_B
    if p.heat is not None:
        xr -= 48  # room for the colour bar
    xs_data = [ln.x for ln in p.lines] + [b.x for b in p.bands]
    ys_data = [ln.y for ln in p.lines] + [b.low for b in p.bands] + [b.high for b in p.bands]
    if p.heat is not None:
        xs_data.append(np.asarray(p.heat.x_edges))
        ys_data.append(np.asarray(p.heat.y_edges))
    has_data = any(np.isfinite(np.asarray(v, dtype=np.float64)).any() for v in ys_data if np.size(v))
    x0, x1 = _range(xs_data, p.x_log, p.x_range)
    if p.heat is not None and p.x_range is None:
        x0, x1 = float(p.heat.x_edges[0]), float(p.heat.x_edges[-1])
    y0, y1 = _range(ys_data, p.y_log, p.y_range, include=p.hlines)
    if p.heat is not None and p.y_range is None:
        y0, y1 = float(p.heat.y_edges[0]), float(p.heat.y_edges[-1])
    xs = svg.Scale(x0, x1, xl, xr, log=p.x_log)
    ys = svg.Scale(y0, y1, yb, yt, log=p.y_log)
    title = p.title + (f" \u2014 colour: {p.heat.z_label}" if p.heat is not None and p.heat.z_label else "")
    out = [svg.text(xl, y + 13, title, cls="pt")]
    inner: list[str] = []
    colour_bar = ""
    if p.heat is not None and has_data:
        image, z_range = _heat_image(p.heat, xs, ys)
        inner.append(image)
        colour_bar = _colour_bar(xr + 12, yt + 12, yb - yt - 12, z_range, p.heat.z_label, p.heat.z_log)
    for sp in p.xspans:
        a, b = xs(sp.x0), xs(sp.x1)
        if np.isfinite(a) and np.isfinite(b):
            inner.append(svg.rect(min(a, b), yt, abs(b - a), yb - yt, fill=sp.colour, fill_opacity=sp.opacity))
    x_ticks, y_ticks = _thin(xs.ticks(6), 8), _thin(ys.ticks(5), 6)
    if p.heat is None:
        for v in x_ticks:
            inner.append(svg.line(xs(v), yt, xs(v), yb, class_="grid"))
        for v in y_ticks:
            inner.append(svg.line(xl, ys(v), xr, ys(v), class_="grid"))
    for v in p.hlines:
        inner.append(svg.line(xl, ys(v), xr, ys(v), class_="zero"))
    for b in p.bands:
        bx, lo, hi = (np.asarray(a, dtype=np.float64) for a in (b.x, b.low, b.high))
        ok = np.isfinite(bx) & np.isfinite(lo) & np.isfinite(hi)
        if ok.sum() >= 2:
            px, plo, phi = xs(bx[ok]), ys(lo[ok]), ys(hi[ok])
            pts = " ".join(f"{a:.1f},{c:.1f}" for a, c in zip(np.r_[px, px[::-1]], np.r_[phi, plo[::-1]]))
            inner.append(f'<polygon points="{pts}"{svg.attrs(fill=b.colour, fill_opacity=b.opacity)}/>')
    for ln in p.lines:
        lx, ly = np.asarray(ln.x, dtype=np.float64), np.asarray(ln.y, dtype=np.float64)
        if ln.steps and lx.size == ly.size + 1:
            lx, ly = np.repeat(lx, 2)[1:-1], np.repeat(ly, 2)
        d = svg.path_d(xs(lx), ys(ly))
        if d:
            inner.append(f'<path class="s" d="{d}"{svg.attrs(stroke=ln.colour, stroke_width=ln.width, stroke_opacity=ln.opacity if ln.opacity < 1 else None, stroke_dasharray="5 3" if ln.dash else None)}/>')
    row_end = -math.inf
    for k, vl in enumerate(sorted(p.vlines, key=lambda v: v.x)):
        vx = xs(vl.x)
        if not (np.isfinite(vx) and xl <= vx <= xr):
            continue
        inner.append(svg.line(vx, yt, vx, yb, stroke=vl.colour, stroke_width=1.2,
                              stroke_dasharray="4 3" if vl.dash else None))
        if vl.label:
            row = 0 if vx > row_end else 1
            inner.append(svg.text(vx + 3, yt + 10 + 11 * row, vl.label, cls="evl"))
            if row == 0:
                row_end = vx + 5.4 * len(vl.label) + 6
    out.append(svg.viewport(xl, yt, xr - xl, yb - yt, "".join(inner)))
    out.append(svg.rect(xl, yt, xr - xl, yb - yt, class_="frame"))
    for v in x_ticks:
        out.append(svg.text(xs(v), yb + 13, svg.tick_label(v, xs.step(6)), cls="tk", anchor="middle"))
    for v in y_ticks:
        out.append(svg.text(xl - 5, ys(v) + 3.5, svg.tick_label(v, ys.step(5)), cls="tk", anchor="end"))
    out.append(svg.text((xl + xr) / 2, yb + 28, p.x_label, cls="xt", anchor="middle"))
    if p.y_label:
        cy = (yt + yb) / 2
        out.append(svg.text(x + 10, cy, p.y_label, cls="xt", anchor="middle", transform=f"rotate(-90 {svg.num(x + 10)} {svg.num(cy)})"))
    if not has_data:
        out.append(svg.text((xl + xr) / 2, (yt + yb) / 2, p.note or "no data", cls="na", anchor="middle"))
    out.append(colour_bar)
    return "".join(out)


def _legend_items(panels: Sequence[XYPanel]) -> list[tuple[str, str, str]]:
    seen: dict[tuple[str, str, str], None] = {}
    for p in panels:
        for ln in p.lines:
            if ln.name:
                seen.setdefault((ln.name, ln.colour, "dash" if ln.dash else "line"))
        for b in p.bands:
            if b.name:
                seen.setdefault((b.name, b.colour, "box"))
        for sp in p.xspans:
            if sp.name:
                seen.setdefault((sp.name, sp.colour, "box"))
    return list(seen)


def small_multiples(panels: Sequence[XYPanel], *, alt: str, caption: str = "", ncols: int = 3,
                    panel_height: float = 190.0) -> Figure:
    """Panels in a grid of ``ncols`` columns, one legend for all (named lines, bands and spans)."""
    panels = list(panels)
    ncols = max(1, min(ncols, len(panels) or 1))
    nrows = max(1, math.ceil(len(panels) / ncols))
    w = (svg.WIDTH - GAP * (ncols - 1)) / ncols
    out = []
    for k, p in enumerate(panels):
        r, c = divmod(k, ncols)
        out.append(_panel(p, c * (w + GAP), r * (panel_height + 6), w, panel_height))
    y = nrows * (panel_height + 6) + 8
    items = _legend_items(panels)
    legend, lh = svg.legend(items, MARGIN_L, y, svg.WIDTH - MARGIN_L - MARGIN_R)
    height = y + lh + 4 if items else y
    return Figure(svg=svg.svg(svg.WIDTH, height, "".join(out) + legend, label=alt), caption=caption, alt=alt)


def bars(groups: Sequence[str], series: dict[str, Sequence[float | None]], *, y_label: str, alt: str,
         caption: str = "", colours: Sequence[str] | None = None, reference: float | None = None,
         height: float = 220.0, ranges: dict[str, Sequence[tuple[float | None, float | None] | None]] | None = None,
         missing: dict[str, Sequence[str]] | None = None) -> Figure:
    """Grouped bars: one group per entry of ``groups``, one bar per series (None: no bar, "n/a").

    ``reference`` draws a dashed horizontal line (e.g. ratio 1 = an ideal follower). ``ranges``
    (per series, per group ``(low, high)`` or None) draws each bar's uncertainty band over it;
    ``missing`` (per series, per group) is the text written where a bar has no value (default "n/a")."""
    colours = tuple(colours) if colours else svg.SIM_COLOURS
    ranges = ranges or {}
    missing = missing or {}
    xl, xr, yt, yb = MARGIN_L, svg.WIDTH - MARGIN_R, 14.0, height - 40.0
    values = [v for vs in series.values() for v in vs if v is not None and math.isfinite(v)]
    values += [v for rs in ranges.values() for r in rs if r is not None for v in r
               if v is not None and math.isfinite(v)]
    top = max(values + ([reference] if reference is not None else []) + [0.0]) or 1.0
    ys = svg.Scale(0.0, top * 1.08, yb, yt)
    out = []
    for v in ys.ticks(5):
        out.append(svg.line(xl, ys(v), xr, ys(v), class_="grid"))
        out.append(svg.text(xl - 5, ys(v) + 3.5, svg.tick_label(v, ys.step(5)), cls="tk", anchor="end"))
    gw = (xr - xl) / max(len(groups), 1)
    bw = gw * 0.8 / max(len(series), 1)
    for g, name in enumerate(groups):
        gx = xl + g * gw + gw * 0.1
        for k, (sname, vals) in enumerate(series.items()):
            v = vals[g] if g < len(vals) else None
            bx = gx + k * bw
            if v is None or not math.isfinite(v):
                texts = missing.get(sname) or ()
                label = texts[g] if g < len(texts) and texts[g] else "n/a"
                out.append(svg.text(bx + bw / 2, yb - 4, label, cls="tk", anchor="middle",
                                    transform=f"rotate(-90 {svg.num(bx + bw / 2 + 3)} {svg.num(yb - 4)})"
                                    if len(label) > 3 else None))
                continue
            out.append(svg.rect(bx, ys(v), bw * 0.92, yb - ys(v), fill=colours[k % len(colours)]))
            spans = ranges.get(sname) or ()
            span = spans[g] if g < len(spans) else None
            if span is not None and all(s is not None and math.isfinite(s) for s in span):
                lo, hi = ys(min(span)), ys(max(span))
                out.append(svg.rect(bx + bw * 0.16, hi, bw * 0.6, max(lo - hi, 1.0), class_="band"))
                for y_px in (lo, hi):
                    out.append(svg.line(bx + bw * 0.1, y_px, bx + bw * 0.82, y_px, class_="whisker"))
        out.append(svg.text(xl + g * gw + gw / 2, yb + 14, name, cls="tk", anchor="middle"))
    if reference is not None:
        out.append(svg.line(xl, ys(reference), xr, ys(reference), class_="ref"))
    out.append(svg.rect(xl, yt, xr - xl, yb - yt, class_="frame"))
    out.append(svg.text(4, yt - 4, y_label, cls="tk"))
    items = [(n, colours[k % len(colours)], "box") for k, n in enumerate(series)]
    legend, lh = svg.legend(items, xl, yb + 32, xr - xl)
    return Figure(svg=svg.svg(svg.WIDTH, yb + 32 + lh, "".join(out) + legend, label=alt), caption=caption, alt=alt)
