"""The report's drawing primitives: scales, round ticks, paths and escaped text as SVG markup.

The report draws its figures itself, as inline SVG (no matplotlib): a figure is text in the
page, prints sharply, reads without JavaScript and costs milliseconds. This module holds what
every figure shares; :mod:`~flightlog.app.report.timechart` (time series, made interactive by
``templates/report.js``) and :mod:`~flightlog.app.report.plots` (spectra, step responses,
histograms, bars) build on it.

Rules the page relies on: no ``xmlns`` (inline SVG needs none, and the page holds no URL),
no ``url(...)`` references (plot areas clip through nested ``<svg>`` viewports instead of
``clip-path``), and every text is escaped here (:func:`text`), whatever its origin.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from markupsafe import Markup, escape

#: the report's figure width in SVG user units (one unit = one CSS pixel at full width)
WIDTH = 1000

#: colours shared with the CSS - keep them in step with templates/report.css
PHASE_COLOURS = {"takeoff": "#f6c28b", "flight": "#a8d5a2", "land": "#9fb8e0"}
DESIRED_COLOUR = "#222222"
ACTUAL_COLOUR = "#1f6fb4"
ERROR_COLOUR = "#c0392b"
PERCENT_COLOUR = "#7b3294"
SIM_COLOURS = ("#e67e22", "#8e44ad", "#16a085", "#7f8c8d")
#: distinct colours for modes, motors and other categorical series (colour-blind friendly order)
PALETTE = ("#4e79a7", "#f28e2b", "#e15759", "#76b7b2", "#59a14f", "#edc948", "#b07aa1",
           "#ff9da7", "#9c755f", "#bab0ac", "#1b9e77", "#d95f02")


def colour_of(index: int) -> str:
    """The ``index``-th categorical colour (cycling)."""
    return PALETTE[index % len(PALETTE)]


# --------------------------------------------------------------------------- numbers


def nice_step(span: float, count: int = 5) -> float:
    """A round step (1, 2, 2.5 or 5 times a power of ten) giving about ``count`` ticks over ``span``."""
    if not math.isfinite(span) or span <= 0:
        return 1.0
    raw = span / max(count - 1, 1)
    magnitude = 10 ** math.floor(math.log10(raw))
    return next(m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw * (1 - 1e-12))


def nice_ticks(lo: float, hi: float, count: int = 5) -> list[float]:
    """Round tick values inside ``[lo, hi]`` (about ``count`` of them); ``[lo]`` when the span is empty."""
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return []
    if hi <= lo:
        return [lo]
    step = nice_step(hi - lo, count)
    first = math.ceil(lo / step - 1e-9)
    last = math.floor(hi / step + 1e-9)
    return [round(k * step, 12) + 0.0 for k in range(first, last + 1)]


def log_ticks(lo: float, hi: float) -> list[float]:
    """Ticks of a log axis over ``[lo, hi]`` (both > 0): decades, plus 2 and 5 when few decades show."""
    if not (lo > 0 and hi > lo and math.isfinite(hi)):
        return []
    first, last = math.floor(math.log10(lo)), math.ceil(math.log10(hi))
    mantissas = (1, 2, 5) if math.log10(hi / lo) <= 3 else (1,)
    out = [m * 10.0 ** e for e in range(first, last + 1) for m in mantissas]
    return [v for v in out if lo * (1 - 1e-9) <= v <= hi * (1 + 1e-9)]


def tick_label(value: float, step: float | None = None) -> str:
    """A tick value with as many decimals as its step needs (``"0"``, never ``"-0"``)."""
    if not math.isfinite(value):
        return ""
    if value == 0:
        return "0"
    if abs(value) >= 1e6 or abs(value) < 1e-4:
        return f"{value:.3g}"
    if step is None or step <= 0:
        return f"{value:.4g}"
    decimals = max(0, -math.floor(math.log10(step) + 1e-9))
    if decimals and round(step * 10 ** decimals) % 10 == 5 and step * 10 ** decimals >= 10:
        decimals += 1  # 2.5, 0.25 ...
    if abs(step * 10 ** decimals - round(step * 10 ** decimals)) > 1e-6:
        decimals += 1
    text = f"{value:.{decimals}f}"
    return "0" if float(text) == 0 else text


def padded_range(values: Iterable[np.ndarray], pad: float = 0.05,
                 include: Sequence[float] = ()) -> tuple[float, float]:
    """``(lo, hi)`` covering every finite value (and ``include``), padded by ``pad`` of the span.

    A flat signal gets a range of +-1 (at zero) or +-5 % of its value around it; no finite value
    gives ``(0, 1)``.
    """
    lo, hi = math.inf, -math.inf
    for v in values:
        v = np.asarray(v, dtype=np.float64)
        ok = v[np.isfinite(v)]
        if ok.size:
            lo, hi = min(lo, float(ok.min())), max(hi, float(ok.max()))
    for v in include:
        lo, hi = min(lo, v), max(hi, v)
    if not math.isfinite(lo):
        return 0.0, 1.0
    if hi == lo:
        half = abs(lo) * 0.05 or 1.0
        return lo - half, hi + half
    span = hi - lo
    return lo - pad * span, hi + pad * span


@dataclass(frozen=True)
class Scale:
    """Map a data interval ``[d0, d1]`` onto a pixel interval ``[p0, p1]`` (linear or log10)."""

    d0: float
    d1: float
    p0: float
    p1: float
    log: bool = False

    def _f(self, v):
        return np.log10(v) if self.log else v

    def __call__(self, v):
        """Pixel position of ``v`` (arrays map element-wise; non-positive values on a log scale give NaN)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            a, b = self._f(self.d0), self._f(self.d1)
            x = self._f(np.asarray(v, dtype=np.float64))
            out = self.p0 + (x - a) / (b - a) * (self.p1 - self.p0) if b != a else np.full_like(x, self.p0)
        return out if np.ndim(out) else float(out)

    def ticks(self, count: int = 5) -> list[float]:
        lo, hi = min(self.d0, self.d1), max(self.d0, self.d1)
        return log_ticks(lo, hi) if self.log else nice_ticks(lo, hi, count)

    def step(self, count: int = 5) -> float | None:
        return None if self.log else nice_step(abs(self.d1 - self.d0), count)


# --------------------------------------------------------------------------- markup


def round1(v):
    """Round to one decimal, halves up (as the page's script does: ``Math.round(v * 10) / 10``)."""
    return np.floor(np.asarray(v, dtype=np.float64) * 10.0 + 0.5) / 10.0


def num(v: float) -> str:
    """A coordinate with one decimal ("12.3"); whole numbers without one."""
    r = float(round1(v)) + 0.0
    return str(int(r)) if r == int(r) else f"{r:.1f}"


def attrs(**kw) -> str:
    """`` a="1" b="x"`` from keyword arguments (``class_`` -> ``class``, ``_`` -> ``-``); None is left out."""
    out = []
    for k, v in kw.items():
        if v is None:
            continue
        name = k.rstrip("_").replace("_", "-")
        value = num(v) if isinstance(v, (float, np.floating)) else v
        out.append(f' {name}="{escape(str(value))}"')
    return "".join(out)


def text(x: float, y: float, content: object, *, cls: str | None = None, anchor: str | None = None,
         **kw) -> str:
    """An escaped ``<text>`` element (``anchor``: start, middle or end)."""
    return f"<text{attrs(x=float(x), y=float(y), class_=cls, text_anchor=anchor, **kw)}>{escape(str(content))}</text>"


def rect(x: float, y: float, w: float, h: float, **kw) -> str:
    return f"<rect{attrs(x=float(x), y=float(y), width=float(max(w, 0.0)), height=float(max(h, 0.0)), **kw)}/>"


def line(x1: float, y1: float, x2: float, y2: float, **kw) -> str:
    return f"<line{attrs(x1=float(x1), y1=float(y1), x2=float(x2), y2=float(y2), **kw)}/>"


def path_d(x: np.ndarray, y: np.ndarray) -> str:
    """SVG path data through the points ``(x, y)`` (pixels); a non-finite point breaks the line.

    A lone point between two breaks is drawn as a dot-sized segment so it stays visible.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    ok = np.isfinite(x) & np.isfinite(y)
    if not ok.any():
        return ""
    xs = round1(x) + 0.0
    ys = round1(y) + 0.0
    parts: list[str] = []
    edges = np.diff(np.concatenate(([0], ok.astype(np.int8), [0])))
    for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)):
        xy = np.empty(2 * (e - s))
        xy[0::2], xy[1::2] = xs[s:e], ys[s:e]
        values = tuple(xy.tolist())
        if e - s == 1:
            parts.append("M%g,%gh0.5" % values)
        else:  # one C-level format call per run (a Python loop per point cost 3x more)
            parts.append("M%g,%gL" % values[:2] + " ".join(["%g,%g"] * (e - s - 1)) % values[2:])
    return "".join(parts)


def svg(width: float, height: float, body: str, *, cls: str = "fig", label: str = "", **kw) -> Markup:
    """The outer ``<svg>`` element of a figure (scales with the page width; ``label`` for screen readers)."""
    return Markup(f'<svg{attrs(class_=cls, viewBox=f"0 0 {num(width)} {num(height)}", role="img", aria_label=label, **kw)}>'
                  f"{body}</svg>")


def viewport(x: float, y: float, w: float, h: float, body: str, **kw) -> str:
    """A nested ``<svg>`` clipping ``body`` (drawn in the parent's coordinates) to the box."""
    return (f'<svg{attrs(x=float(x), y=float(y), width=float(w), height=float(h), viewBox=f"{num(x)} {num(y)} {num(w)} {num(h)}", overflow="hidden", **kw)}>'
            f"{body}</svg>")


def legend(items: Sequence[tuple[str, str, str]], x: float, y: float, max_width: float,
           *, cls: str = "legend") -> tuple[str, float]:
    """A wrapped row of legend entries ``(label, colour, kind)`` (kind: line, dash, box) from ``(x, y)``.

    Returns the markup and the height it used. Label widths are estimated (6.2 units a character
    at the legend's 11-unit font).
    """
    out, cx, cy = [], x, y
    row_h = 16.0
    for label, colour, kind in items:
        w = 26 + 6.2 * len(label)
        if cx > x and cx + w > x + max_width:
            cx, cy = x, cy + row_h
        if kind == "box":
            out.append(rect(cx, cy - 9, 14, 10, fill=colour))
        else:
            out.append(line(cx, cy - 4, cx + 16, cy - 4, stroke=colour, stroke_width=2.0,
                            stroke_dasharray="4 3" if kind == "dash" else None))
        out.append(text(cx + 19, cy, label, cls="lg"))
        cx += w
    return f'<g class="{cls}">' + "".join(out) + "</g>", (cy - y) + row_h if items else 0.0
