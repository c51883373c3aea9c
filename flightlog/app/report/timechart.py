"""Time-series figures: stacked panels over one time axis, drawn as SVG and made interactive in the page.

A :class:`TimeChart` is data (panels of :class:`Series`, phase :class:`Span` shading, event
:class:`Marker` lines, a flight-mode band with its legend, armed intervals). :func:`draw` turns
it into a :class:`Figure`: the SVG the page shows without JavaScript (and prints), plus the
chart's data for ``templates/report.js``, which redraws the same picture for any time window:
zoom (drag a range, or Ctrl + wheel), pan (Shift + drag), hover values, double-click to reset,
with every chart of the same ``group`` (one flight) following the same time window.

The part of the picture that depends on the time window (:func:`dynamic_markup`: grid, ticks,
shading, lines, markers, band) is written by this module for the full window and by the
script for any other; both follow the same layout numbers, which travel in the chart data.
Series are decimated per chart (min and max per time bucket, :mod:`~flightlog.app.report.decimate`),
so spikes survive and a long flight stays small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from markupsafe import Markup

from flightlog.app.report import svg
from flightlog.app.report.decimate import minmax_decimate
from flightlog.app.report.payload import attribute_json, encode_f32

#: time buckets per series in the page's data (each keeps its min and max sample): enough for a
#: 20x zoom at about one point per pixel column on most of a 1000-px figure
DATA_BUCKETS = 1500
#: plot area, in SVG units
LEFT, RIGHT = 58.0, svg.WIDTH - 12.0
PANEL_HEIGHT = 120.0
LABEL_GAP = 16.0
BAND_HEIGHT = 16.0
ARMED_HEIGHT = 6.0
X_TICKS = 8
Y_TICKS = 5
#: event labels: rows at the top of the first panel, estimated width per character
EVENT_ROWS = 4
EVENT_CHAR_PX = 5.4


@dataclass(frozen=True)
class Series:
    """One line: samples ``values`` at ``time_s`` (s since boot); NaN breaks the line."""

    name: str
    time_s: np.ndarray
    values: np.ndarray
    colour: str
    dash: bool = False
    width: float = 1.2


@dataclass(frozen=True)
class Panel:
    """One y axis: ``label`` names quantity and unit ("roll (deg)"); ``y_range`` fixes the axis
    (else it fits the data shown); ``note`` is written in the panel when it has no data."""

    label: str
    series: tuple[Series, ...]
    height: float = PANEL_HEIGHT
    y_range: tuple[float, float] | None = None
    zero_line: bool = False
    note: str = ""


@dataclass(frozen=True)
class Span:
    """A shaded interval on every panel (a flight phase); ``label`` goes into the legend."""

    start_s: float
    end_s: float
    colour: str
    label: str = ""


@dataclass(frozen=True)
class Marker:
    """A dotted vertical line at ``time_s`` with a label (an event)."""

    time_s: float
    label: str


@dataclass(frozen=True)
class Segment:
    """A flight mode from ``start_s`` to ``end_s`` on the mode band."""

    start_s: float
    end_s: float
    name: str
    colour: str


@dataclass(frozen=True)
class TimeChart:
    """What one time figure shows; ``group`` links the time windows of charts (one per flight)."""

    chart_id: str
    group: str
    t_range: tuple[float, float]
    panels: tuple[Panel, ...]
    spans: tuple[Span, ...] = ()
    markers: tuple[Marker, ...] = ()
    modes: tuple[Segment, ...] = ()
    armed: tuple[tuple[float, float], ...] = ()
    alt: str = ""
    x_label: str = "time since boot (s)"


@dataclass(frozen=True)
class Figure:
    """A figure for the page: its SVG, the data its script needs (None: a static figure), a caption."""

    svg: Markup
    caption: str
    alt: str
    data: str | None = None
    chart_id: str = ""
    notes: tuple[str, ...] = field(default=())

    @property
    def size_bytes(self) -> int:
        return len(self.svg) + len(self.data or "")


# --------------------------------------------------------------------------- layout


def _layout(chart: TimeChart) -> dict:
    """Vertical positions of the band, the panels, the axis and the legends (SVG units)."""
    y = 6.0
    out: dict = {"band": None}
    if chart.modes or chart.armed:
        out["band"] = {"y": y, "h": BAND_HEIGHT, "ay": y + BAND_HEIGHT + 3, "ah": ARMED_HEIGHT}
        y += BAND_HEIGHT + 3 + ARMED_HEIGHT + 6
        names = list(dict.fromkeys((m.name, m.colour) for m in chart.modes))
        items = [(n, c, "box") for n, c in names] + ([("armed", "#c0392b", "box")] if chart.armed else [])
        out["mode_legend"] = (items, y + 10)
        _, h = svg.legend(items, LEFT, y + 10, RIGHT - LEFT)
        y += h + 4
    panels = []
    for p in chart.panels:
        y += LABEL_GAP
        panels.append({"y": y, "h": p.height})
        y += p.height + 4
    out["panels"] = panels
    out["bottom"] = y - 4
    y += 34
    out["x_title"] = y - 6
    items = _series_legend(chart)
    out["legend"] = (items, y + 10)
    _, h = svg.legend(items, LEFT, y + 10, RIGHT - LEFT)
    out["height"] = y + h + 8
    return out


def _series_legend(chart: TimeChart) -> list[tuple[str, str, str]]:
    seen: dict[tuple[str, str, bool], None] = {}
    for p in chart.panels:
        for s in p.series:
            seen.setdefault((s.name, s.colour, s.dash))
    items = [(n, c, "dash" if d else "line") for n, c, d in seen]
    phases = list(dict.fromkeys((s.label, s.colour) for s in chart.spans if s.label))
    return items + [(label, colour, "box") for label, colour in phases]


# --------------------------------------------------------------------------- data


def _visible(t: np.ndarray, lo: float, hi: float) -> slice:
    return slice(int(np.searchsorted(t, lo, "left")), int(np.searchsorted(t, hi, "right")))


def _decimate(s: Series, lo: float, hi: float, buckets: int) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(s.time_s, dtype=np.float64)
    y = np.asarray(s.values, dtype=np.float64)
    if t.size and np.any(np.diff(t) < 0):
        order = np.argsort(t, kind="stable")
        t, y = t[order], y[order]
    sl = _visible(t, lo, hi)
    return minmax_decimate(t[sl], y[sl], buckets)


def _as_embedded(t: np.ndarray, y: np.ndarray, lo: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` as the page's script sees them: ``lo + float32(t - lo)`` and ``float32(y)``."""
    return lo + (t - lo).astype(np.float32).astype(np.float64), y.astype(np.float32).astype(np.float64)


def _y_range(panel: Panel, data: list[tuple[np.ndarray, np.ndarray]], lo: float, hi: float) -> tuple[float, float]:
    if panel.y_range is not None:
        return panel.y_range
    shown = [y[_visible(t, lo, hi)] for t, y in data]
    return svg.padded_range(shown, include=(0.0,) if panel.zero_line else ())


# --------------------------------------------------------------------------- markup


def dynamic_markup(chart: TimeChart, layout: dict, data: list[list[tuple[np.ndarray, np.ndarray]]],
                   lo: float, hi: float) -> str:
    """Everything that moves with the time window ``[lo, hi]``; ``templates/report.js`` (``dyn``)
    writes the same for any window."""
    xs = svg.Scale(lo, hi, LEFT, RIGHT)
    out: list[str] = []
    band = layout["band"]
    if band is not None:
        for m in chart.modes:
            a, b = max(m.start_s, lo), min(m.end_s, hi)
            if b <= a:
                continue
            x0, x1 = xs(a), xs(b)
            out.append(svg.rect(x0, band["y"], x1 - x0, band["h"], fill=m.colour))
            if x1 - x0 > 6.5 * len(m.name) + 6:
                out.append(svg.text((x0 + x1) / 2, band["y"] + 11.5, m.name, cls="bl", anchor="middle"))
        for a, b in chart.armed:
            a, b = max(a, lo), min(b, hi)
            if b > a:
                out.append(svg.rect(xs(a), band["ay"], xs(b) - xs(a), band["ah"], fill="#c0392b"))
    x_ticks = svg.nice_ticks(lo, hi, X_TICKS)
    x_step = svg.nice_step(hi - lo, X_TICKS)
    for k, (p, box) in enumerate(zip(chart.panels, layout["panels"])):
        top, h = box["y"], box["h"]
        y0, y1 = _y_range(p, data[k], lo, hi)
        ys = svg.Scale(y0, y1, top + h, top)
        inner: list[str] = []
        for sp in chart.spans:
            a, b = max(sp.start_s, lo), min(sp.end_s, hi)
            if b > a:
                inner.append(svg.rect(xs(a), top, xs(b) - xs(a), h, fill=sp.colour, class_="span"))
        y_ticks = svg.nice_ticks(y0, y1, Y_TICKS)
        y_step = svg.nice_step(y1 - y0, Y_TICKS)
        for v in x_ticks:
            inner.append(svg.line(xs(v), top, xs(v), top + h, class_="grid"))
        for v in y_ticks:
            inner.append(svg.line(LEFT, ys(v), RIGHT, ys(v), class_="grid"))
        if p.zero_line and y0 < 0 < y1:
            inner.append(svg.line(LEFT, ys(0.0), RIGHT, ys(0.0), class_="zero"))
        for mk in chart.markers:
            if lo <= mk.time_s <= hi:
                inner.append(svg.line(xs(mk.time_s), top, xs(mk.time_s), top + h, class_="ev"))
        for s, (t, y) in zip(p.series, data[k]):
            sl = _visible(t, lo, hi)
            sl = slice(max(sl.start - 1, 0), min(sl.stop + 1, t.size))  # run the line to the edges
            d = svg.path_d(xs(t[sl]), ys(y[sl]))
            if d:
                inner.append(f'<path class="s" d="{d}"{svg.attrs(stroke=s.colour, stroke_width=s.width, stroke_dasharray="5 3" if s.dash else None)}/>')
        out.append(svg.viewport(LEFT, top, RIGHT - LEFT, h, "".join(inner)))
        for v in y_ticks:
            out.append(svg.text(LEFT - 5, ys(v) + 3.5, svg.tick_label(v, y_step), cls="tk", anchor="end"))
        if k == 0:
            out.extend(_event_labels(chart, xs, top, lo, hi))
    bottom = layout["bottom"]
    for v in x_ticks:
        out.append(svg.text(xs(v), bottom + 13, svg.tick_label(v, x_step), cls="tk", anchor="middle"))
    return "".join(out)


def _event_labels(chart: TimeChart, xs: svg.Scale, top: float, lo: float, hi: float) -> list[str]:
    """Event names in up to :data:`EVENT_ROWS` staggered rows where they do not overlap."""
    out = []
    row_end = [-math.inf] * EVENT_ROWS
    for mk in sorted(chart.markers, key=lambda m: m.time_s):
        if not lo <= mk.time_s <= hi:
            continue
        x = xs(mk.time_s)
        width = EVENT_CHAR_PX * len(mk.label) + 6
        flip = x + width > RIGHT  # near the right edge: the label ends at the line
        start = x - width if flip else x
        row = next((r for r in range(EVENT_ROWS) if start > row_end[r]), None)
        if row is None:
            continue
        row_end[row] = start + width
        out.append(svg.text(x - 2 if flip else x + 2, top + 10 + 10.5 * row, mk.label, cls="evl",
                            anchor="end" if flip else None))
    return out


def _static_markup(chart: TimeChart, layout: dict, empty: list[bool]) -> str:
    out: list[str] = []
    if layout["band"] is not None:
        items, y = layout["mode_legend"]
        out.append(svg.legend(items, LEFT, y, RIGHT - LEFT)[0])
    for p, box, is_empty in zip(chart.panels, layout["panels"], empty):
        out.append(svg.rect(LEFT, box["y"], RIGHT - LEFT, box["h"], class_="frame"))
        out.append(svg.text(LEFT, box["y"] - 4, p.label, cls="pl"))
        if is_empty and p.note:
            out.append(svg.text((LEFT + RIGHT) / 2, box["y"] + box["h"] / 2, p.note, cls="na", anchor="middle"))
    out.append(svg.text((LEFT + RIGHT) / 2, layout["x_title"], chart.x_label, cls="xt", anchor="middle"))
    items, y = layout["legend"]
    out.append(svg.legend(items, LEFT, y, RIGHT - LEFT)[0])
    return "".join(out)


def draw(chart: TimeChart, *, caption: str = "", buckets: int = DATA_BUCKETS) -> Figure:
    """The chart as SVG (full time window) and the data the page's script redraws it from."""
    lo, hi = (float(v) for v in chart.t_range)
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        hi = lo + 1.0 if math.isfinite(lo) else 1.0
        lo = hi - 1.0
    layout = _layout(chart)
    # the page's data are float32 (times relative to lo): draw the server's picture from the same values
    data = [[_as_embedded(*_decimate(s, lo, hi, buckets), lo) for s in p.series] for p in chart.panels]
    empty = [not any(np.isfinite(y).any() for _, y in d) for d in data]
    body = _static_markup(chart, layout, empty) + '<g class="dyn">' + dynamic_markup(chart, layout, data, lo, hi) + "</g>"
    image = svg.svg(svg.WIDTH, layout["height"], body, cls="fig tchart", label=chart.alt, data_chart_id=chart.chart_id)
    payload = {
        "id": chart.chart_id, "g": chart.group, "lo": lo, "hi": hi, "l": LEFT, "r": RIGHT,
        "bottom": layout["bottom"], "band": layout["band"],
        "modes": [[m.start_s, m.end_s, m.colour, m.name] for m in chart.modes],
        "armed": [[a, b] for a, b in chart.armed],
        "spans": [[s.start_s, s.end_s, s.colour] for s in chart.spans],
        "marks": [[m.time_s, m.label] for m in chart.markers],
        "panels": [{"y": box["y"], "h": box["h"], "label": p.label,
                    "yr": list(p.y_range) if p.y_range is not None else None, "zero": p.zero_line,
                    "s": [{"n": s.name, "c": s.colour, "d": s.dash, "w": s.width,
                           "t": encode_f32(t - lo), "v": encode_f32(y)} for s, (t, y) in zip(p.series, d)]}
                   for p, box, d in zip(chart.panels, layout["panels"], data)],
    }
    return Figure(svg=image, caption=caption, alt=chart.alt, data=attribute_json(payload), chart_id=chart.chart_id)
