"""The report's own figures: SVG primitives, the data embedded for the page's script, and the script itself.

The script is run in headless Chromium where it is installed (Debian's ``chromium``; the tests
skip without it): at the whole-flight window it must draw exactly what the server drew, a time
window given in the URL must reach every chart of that flight and no other.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from html import unescape
from html.parser import HTMLParser

import numpy as np
import pytest

import flightlog
from flightlog.app.report import make_report, svg
from flightlog.app.report import timechart as tc
from flightlog.app.report.payload import decode_f32, encode_f32, script_markup
from flightlog.formats.dataflash_writer import write_dataflash

from helpers import simulated_frames

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
needs_chromium = pytest.mark.skipif(CHROMIUM is None, reason="headless Chromium not installed (apt-get install chromium)")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    d = tmp_path_factory.mktemp("charts")
    write_dataflash(d / "full.bin", simulated_frames())
    log = flightlog.read(d / "full.bin")
    rep = make_report(log)
    page = d / "full.html"
    page.write_text(rep.html, encoding="utf-8")
    return log, rep, page


def charts(html: str) -> dict[str, dict]:
    """chart id -> its data-chart JSON."""
    out = {}
    for m in re.finditer(r'<figure class="chart" id="chart-([^"]+)" data-chart="([^"]*)"', html):
        out[m.group(1)] = json.loads(unescape(m.group(2)))
    return out


def dynamic_groups(html: str) -> dict[str, str]:
    """chart id -> the markup of its moving part (g.dyn holds nested svg elements but no g)."""
    out = {}
    for m in re.finditer(r'<svg class="fig tchart"[^>]*data-chart-id="([^"]+)"', html):
        start = html.index('<g class="dyn">', m.end()) + len('<g class="dyn">')
        out[m.group(1)] = html[start:html.index("</g>", start)]
    return out


# --------------------------------------------------------------------------- primitives


def test_nice_ticks_and_labels():
    assert svg.nice_ticks(0, 10, 5) == [0.0, 2.5, 5.0, 7.5, 10.0]
    assert svg.nice_ticks(203.7, 251.4, 8) == [210.0, 220.0, 230.0, 240.0, 250.0]  # step 47.7 / 7 -> 10
    assert svg.nice_ticks(-0.013, 0.021, 5) == [-0.01, 0.0, 0.01, 0.02]
    assert svg.nice_ticks(3.0, 3.0) == [3.0] and svg.nice_ticks(float("nan"), 1.0) == []
    assert [svg.tick_label(v, 2.5) for v in (0.0, 2.5, 5.0)] == ["0", "2.5", "5.0"]
    assert svg.tick_label(-0.0001 + 0.0001, 0.01) == "0" and svg.tick_label(0.25, 0.25) == "0.25"
    assert svg.tick_label(1200.0, 200.0) == "1200" and svg.tick_label(2.5e-6, 1e-6) == "2.5e-06"
    assert svg.log_ticks(0.5, 300) == [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 200.0]
    assert svg.log_ticks(0.5, 3000) == [1.0, 10.0, 100.0, 1000.0]  # more than three decades: decades only


def test_scale_linear_and_log():
    s = svg.Scale(0.0, 10.0, 100.0, 200.0)
    assert s(5.0) == 150.0 and np.allclose(s(np.array([0.0, 10.0])), [100.0, 200.0])
    log = svg.Scale(1.0, 100.0, 0.0, 2.0, log=True)
    assert log(10.0) == pytest.approx(1.0) and np.isnan(log(np.array([-1.0]))[0])


def test_path_breaks_at_nan_and_keeps_lone_points():
    d = svg.path_d(np.array([0.0, 1.0, 2.0, 3.0, 4.0, 5.0]), np.array([1.0, 2.0, np.nan, 4.0, np.nan, 6.04]))
    assert d == "M0,1L1,2M3,4h0.5M5,6h0.5"
    assert svg.path_d(np.array([1.25, 2.35]), np.array([0.05, -0.04])) == "M1.3,0.1L2.4,0"  # halves up, no -0


def test_text_is_escaped():
    assert svg.text(1, 2, "<b>&x") == '<text x="1" y="2">&lt;b&gt;&amp;x</text>'
    assert 'aria-label="a&#34;b"' in str(svg.svg(10, 10, "", label='a"b'))


def test_float32_payload_round_trip():
    values = np.array([0.0, -1.5, np.nan, 3.1415927, 1e-30], dtype=np.float64)
    text = encode_f32(values)
    assert "/" not in text and "+" not in text
    back = decode_f32(text)
    assert back.dtype == np.float32 and np.array_equal(back, values.astype(np.float32), equal_nan=True)


def test_script_text_cannot_end_its_element():
    assert str(script_markup("var a = '</text>';")) == "var a = '</text>';"
    for bad in ("x = '</script>'", "x = '</SCRIPT '", "<!-- y"):
        with pytest.raises(ValueError):
            script_markup(bad)


def test_time_chart_clips_through_viewports_and_names_modes():
    t = np.linspace(0, 100, 2001)
    chart = tc.TimeChart("c", "g", (0.0, 100.0),
                         (tc.Panel("roll (deg)", (tc.Series("actual", t, np.sin(t), "#123456"),)),),
                         spans=(tc.Span(10, 20, "#a8d5a2", "flight"),), markers=(tc.Marker(50.0, "<EV>"),),
                         modes=(tc.Segment(0, 40, "LOITER", "#4e79a7"), tc.Segment(40, 100, "RTL", "#f28e2b")),
                         armed=((5.0, 95.0),))
    fig = tc.draw(chart)
    markup = str(fig.svg)
    assert "url(" not in markup and "xmlns" not in markup and 'overflow="hidden"' in markup
    assert markup.count(">LOITER<") == 2 and markup.count(">RTL<") == 2  # on the band and in its legend
    assert "&lt;EV&gt;" in markup and "<EV>" not in markup
    data = json.loads(fig.data)
    assert data["modes"] == [[0, 40, "#4e79a7", "LOITER"], [40, 100, "#f28e2b", "RTL"]]


# --------------------------------------------------------------------------- embedded data


def test_embedded_series_are_the_logged_samples_with_their_envelope(report):
    """Every point the page embeds is a recorded sample (float32 of its time and value), and per
    time bucket the embedded minimum and maximum are the recorded ones: spikes are never lost."""
    log, rep, _ = report
    data = charts(rep.html)
    att = data["f1-att"]
    flight = rep.document["flights"][0]
    lo, hi = flight["start_s"], flight["end_s"]
    assert att["lo"] == lo and att["hi"] == hi and att["g"] == "f1"
    roll_panel = next(p for p in att["panels"] if p["label"].startswith("roll"))
    series = {s["n"]: s for s in roll_panel["s"]}
    att_frame = log.messages["ATT"]
    t_log = att_frame["time_s"].to_numpy()
    inside = (t_log >= lo) & (t_log <= hi)
    for name, column in (("actual", "Roll"), ("desired", "DesRoll")):
        t = decode_f32(series[name]["t"]).astype(np.float64) + lo
        v = decode_f32(series[name]["v"])
        want_t, want_v = t_log[inside], att_frame[column].to_numpy()[inside].astype(np.float32)
        finite = np.isfinite(v)
        idx = np.searchsorted(want_t, t[finite])
        idx = np.clip(idx, 0, want_t.size - 1)
        nearest = np.where(np.abs(want_t[np.maximum(idx - 1, 0)] - t[finite]) < np.abs(want_t[idx] - t[finite]),
                           np.maximum(idx - 1, 0), idx)
        assert np.all(np.abs(want_t[nearest] - t[finite]) < 1e-4)  # float32 time resolution
        assert np.array_equal(v[finite], want_v[nearest])
        assert v.size == want_v.size  # 1 000 samples are fewer than 2 x 1 500 buckets: all kept
        assert float(v[finite].max()) == float(want_v.max()) and float(v[finite].min()) == float(want_v.min())


def test_embedded_data_of_a_long_series_keep_each_buckets_extremes():
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 600.0, 0.0025)  # 400 Hz for 10 min: 240 000 samples
    y = rng.normal(0, 1, t.size)
    y[123_457] = 40.0  # one spike
    fig = tc.draw(tc.TimeChart("c", "g", (0.0, 600.0), (tc.Panel("p", (tc.Series("s", t, y, "#000000"),)),)))
    s = json.loads(fig.data)["panels"][0]["s"][0]
    te = decode_f32(s["t"]).astype(np.float64)
    ve = decode_f32(s["v"])
    assert ve.size <= 2 * tc.DATA_BUCKETS + 2 and float(ve.max()) == np.float32(40.0)
    bucket = np.minimum((t / 600.0 * tc.DATA_BUCKETS).astype(int), tc.DATA_BUCKETS - 1)
    eb = np.minimum((te / 600.0 * tc.DATA_BUCKETS).astype(int), tc.DATA_BUCKETS - 1)
    for b in (0, 77, 514, 1499):
        assert float(ve[eb == b].max()) == np.float32(y[bucket == b].max())
        assert float(ve[eb == b].min()) == np.float32(y[bucket == b].min())


# --------------------------------------------------------------------------- the page's script


class _Items(HTMLParser):
    """Elements as (tag, sorted attributes) and texts, whatever the serialiser's spelling."""

    def __init__(self):
        super().__init__()
        self.items: list[tuple] = []

    def handle_starttag(self, tag, attrs):
        self.items.append((tag, tuple(sorted(attrs))))

    def handle_data(self, data):
        if data.strip():
            self.items.append(("#text", data))


def _items(markup: str) -> list[tuple]:
    p = _Items()
    p.feed(markup)
    return p.items


def _chromium_dom(page, fragment: str = "") -> str:
    url = page.resolve().as_uri() + fragment
    result = subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
                             "--disable-background-networking", f"--user-data-dir={page.parent / 'profile'}",
                             "--virtual-time-budget=10000", "--enable-logging=stderr", "--v=0", "--dump-dom", url],
                            capture_output=True, text=True, timeout=180)
    assert "Uncaught" not in result.stderr, [ln for ln in result.stderr.splitlines() if "CONSOLE" in ln]
    return result.stdout


@needs_chromium
def test_script_draws_what_the_server_drew_and_zooms_one_flight(report):
    _, rep, page = report
    served = dynamic_groups(rep.html)
    dom = _chromium_dom(page)
    assert f'data-charts="{len(charts(rep.html))}"' in dom  # every chart initialised
    drawn = dynamic_groups(dom)
    assert set(drawn) == set(served) and len(served) >= 5
    for chart_id, markup in served.items():
        assert _items(drawn[chart_id]) == _items(markup), chart_id  # the same picture, number for number
    zoomed = dynamic_groups(_chromium_dom(page, "#window=40:60@f1"))
    for chart_id, markup in zoomed.items():
        ticks = [float(x) for x in re.findall(r'class="tk" text-anchor="middle">([-0-9.]+)<', markup)]
        if chart_id.startswith("f1-"):
            assert ticks and min(ticks) >= 40 and max(ticks) <= 60, chart_id
        else:
            assert _items(markup) == _items(served[chart_id]), chart_id  # another group: untouched


def test_a_20_minute_flight_report_stays_under_5_mb(tmp_path):
    """The benchmark's simulated 20-minute flight (ATT/RATE 25 Hz, IMU 50 Hz, the rest 10 Hz): every
    time chart is decimated to its buckets, so the page stays small whatever the log's length."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location("bench_report", Path(__file__).parents[1] / "bench" / "report.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    path = tmp_path / "long.bin"
    write_dataflash(path, bench.simulated_frames(flight_minutes=20.0))
    rep = make_report(flightlog.read(path))
    (flight,) = rep.document["flights"]
    assert flight["end_s"] - flight["start_s"] == pytest.approx(1200.0, abs=2.0)
    size = len(rep.html.encode("utf-8"))
    assert size < 5_000_000, size
    data = charts(rep.html)
    assert len(data) >= 8 and all(len(decode_f32(s["t"])) <= 2 * tc.DATA_BUCKETS + 2 + 200  # + gap breaks
                                  for c in data.values() for p in c["panels"] for s in p["s"])
