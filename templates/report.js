/* flightlog report: interactive time charts, written for this page (no library, no network).

   Each time figure carries its data in data-chart (JSON; series as base64url float32). This
   script redraws a chart's moving part (the g.dyn group) for any time window with the layout
   of flightlog/app/report/timechart.py (dynamic_markup), so the page without JavaScript shows
   the same picture for the whole flight. Charts with the same group (one flight) share the
   window: drag to zoom into a range, Shift + drag to pan, Ctrl + wheel to zoom at the cursor,
   double-click (or the reset button) for the whole flight; hovering shows the values. */
(function () {
  "use strict";
  var X_TICKS = 8, Y_TICKS = 5, EVENT_ROWS = 4, EVENT_CHAR_PX = 5.4;
  var groups = {};

  function decode(s) {
    var b = atob(s.replace(/-/g, "+").replace(/_/g, "/"));
    var u = new Uint8Array(b.length);
    for (var i = 0; i < b.length; i++) { u[i] = b.charCodeAt(i); }
    return new Float32Array(u.buffer);
  }
  function esc(s) {
    return String(s).replace(/&/g, "&amp;").replace(/</g, "&lt;").replace(/>/g, "&gt;").replace(/"/g, "&quot;");
  }
  function n1(v) { return String(Math.round(v * 10) / 10); }
  function niceStep(span, count) {
    if (!isFinite(span) || span <= 0) { return 1; }
    var raw = span / Math.max(count - 1, 1), mag = Math.pow(10, Math.floor(Math.log10(raw)));
    var ms = [1, 2, 2.5, 5, 10];
    for (var i = 0; i < ms.length; i++) { if (ms[i] * mag >= raw * (1 - 1e-12)) { return ms[i] * mag; } }
    return 10 * mag;
  }
  function niceTicks(lo, hi, count) {
    if (!isFinite(lo) || !isFinite(hi)) { return []; }
    if (hi <= lo) { return [lo]; }
    var step = niceStep(hi - lo, count), out = [];
    var first = Math.ceil(lo / step - 1e-9), last = Math.floor(hi / step + 1e-9);
    for (var k = first; k <= last; k++) { out.push(Math.round(k * step * 1e12) / 1e12); }
    return out;
  }
  function tickLabel(v, step) {
    if (!isFinite(v)) { return ""; }
    if (v === 0) { return "0"; }
    if (Math.abs(v) >= 1e6 || Math.abs(v) < 1e-4) { return v.toPrecision(3); }
    var d = Math.max(0, -Math.floor(Math.log10(step) + 1e-9)), m = step * Math.pow(10, d);
    if (d && Math.round(m) % 10 === 5 && m >= 10) { d += 1; }
    m = step * Math.pow(10, d);
    if (Math.abs(m - Math.round(m)) > 1e-6) { d += 1; }
    var t = v.toFixed(d);
    return parseFloat(t) === 0 ? "0" : t;
  }
  function num4(v) {
    if (v === null || !isFinite(v)) { return "\u2014"; }
    if (v === 0) { return "0"; }
    var a = Math.abs(v);
    if (a >= 1e6 || a < 1e-4) { return v.toExponential(3); }
    return v.toFixed(Math.max(0, 3 - Math.floor(Math.log10(a))));
  }
  function scale(d0, d1, p0, p1) {
    return function (v) { return d1 === d0 ? p0 : p0 + (v - d0) / (d1 - d0) * (p1 - p0); };
  }
  function lowerBound(a, x) {
    var lo = 0, hi = a.length;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (a[mid] < x) { lo = mid + 1; } else { hi = mid; } }
    return lo;
  }
  function upperBound(a, x) {
    var lo = 0, hi = a.length;
    while (lo < hi) { var mid = (lo + hi) >> 1; if (a[mid] <= x) { lo = mid + 1; } else { hi = mid; } }
    return lo;
  }
  function rect(x, y, w, h, extra) {
    return "<rect x=\"" + n1(x) + "\" y=\"" + n1(y) + "\" width=\"" + n1(Math.max(w, 0)) + "\" height=\"" +
      n1(Math.max(h, 0)) + "\"" + extra + "/>";
  }
  function line(x1, y1, x2, y2, cls) {
    return "<line x1=\"" + n1(x1) + "\" y1=\"" + n1(y1) + "\" x2=\"" + n1(x2) + "\" y2=\"" + n1(y2) +
      "\" class=\"" + cls + "\"/>";
  }
  function text(x, y, s, cls, anchor) {
    return "<text x=\"" + n1(x) + "\" y=\"" + n1(y) + "\" class=\"" + cls + "\"" +
      (anchor ? " text-anchor=\"" + anchor + "\"" : "") + ">" + esc(s) + "</text>";
  }
  function pathD(t, v, i0, i1, xs, ys) {
    var out = "", run = [], p;
    function flush() {
      if (run.length === 1) { out += "M" + run[0] + "h0.5"; }
      else if (run.length > 1) { out += "M" + run[0] + "L" + run.slice(1).join(" "); }
      run = [];
    }
    for (var i = i0; i < i1; i++) {
      if (isFinite(v[i])) { p = n1(xs(t[i])) + "," + n1(ys(v[i])); run.push(p); } else { flush(); }
    }
    flush();
    return out;
  }
  function yRange(panel, c, lo, hi) {
    if (panel.yr) { return panel.yr; }
    var a = Infinity, b = -Infinity;
    panel.s.forEach(function (s) {
      var i0 = lowerBound(s.tt, lo - c.base), i1 = upperBound(s.tt, hi - c.base);
      for (var i = i0; i < i1; i++) { var y = s.vv[i]; if (isFinite(y)) { if (y < a) { a = y; } if (y > b) { b = y; } } }
    });
    if (panel.zero) { a = Math.min(a, 0); b = Math.max(b, 0); }
    if (!isFinite(a)) { return [0, 1]; }
    if (a === b) { var half = Math.abs(a) * 0.05 || 1; return [a - half, b + half]; }
    var span = b - a;
    return [a - 0.05 * span, b + 0.05 * span];
  }

  function dyn(c, lo, hi) {
    var d = c.spec, xs = scale(lo, hi, d.l, d.r), out = [], band = d.band;
    if (band) {
      d.modes.forEach(function (m) {
        var a = Math.max(m[0], lo), b = Math.min(m[1], hi);
        if (b <= a) { return; }
        var x0 = xs(a), x1 = xs(b);
        out.push(rect(x0, band.y, x1 - x0, band.h, " fill=\"" + esc(m[2]) + "\""));
        if (x1 - x0 > 6.5 * m[3].length + 6) { out.push(text((x0 + x1) / 2, band.y + 11.5, m[3], "bl", "middle")); }
      });
      d.armed.forEach(function (iv) {
        var a = Math.max(iv[0], lo), b = Math.min(iv[1], hi);
        if (b > a) { out.push(rect(xs(a), band.ay, xs(b) - xs(a), band.ah, " fill=\"#c0392b\"")); }
      });
    }
    var xt = niceTicks(lo, hi, X_TICKS), xstep = niceStep(hi - lo, X_TICKS);
    d.panels.forEach(function (p, k) {
      var top = p.y, h = p.h, yr = yRange(p, c, lo, hi), ys = scale(yr[0], yr[1], top + h, top), inner = [];
      d.spans.forEach(function (sp) {
        var a = Math.max(sp[0], lo), b = Math.min(sp[1], hi);
        if (b > a) { inner.push(rect(xs(a), top, xs(b) - xs(a), h, " fill=\"" + esc(sp[2]) + "\" class=\"span\"")); }
      });
      var yt = niceTicks(yr[0], yr[1], Y_TICKS), ystep = niceStep(yr[1] - yr[0], Y_TICKS);
      xt.forEach(function (v) { inner.push(line(xs(v), top, xs(v), top + h, "grid")); });
      yt.forEach(function (v) { inner.push(line(d.l, ys(v), d.r, ys(v), "grid")); });
      if (p.zero && yr[0] < 0 && 0 < yr[1]) { inner.push(line(d.l, ys(0), d.r, ys(0), "zero")); }
      d.marks.forEach(function (mk) {
        if (mk[0] >= lo && mk[0] <= hi) { inner.push(line(xs(mk[0]), top, xs(mk[0]), top + h, "ev")); }
      });
      p.s.forEach(function (s) {
        var i0 = Math.max(lowerBound(s.tt, lo - c.base) - 1, 0);
        var i1 = Math.min(upperBound(s.tt, hi - c.base) + 1, s.tt.length);
        var dd = pathD(s.tt, s.vv, i0, i1, function (t) { return xs(t + c.base); }, ys);
        if (dd) {
          inner.push("<path class=\"s\" d=\"" + dd + "\" stroke=\"" + esc(s.c) + "\" stroke-width=\"" + n1(s.w) + "\"" +
                     (s.d ? " stroke-dasharray=\"5 3\"" : "") + "/>");
        }
      });
      out.push("<svg x=\"" + n1(d.l) + "\" y=\"" + n1(top) + "\" width=\"" + n1(d.r - d.l) + "\" height=\"" + n1(h) +
               "\" viewBox=\"" + n1(d.l) + " " + n1(top) + " " + n1(d.r - d.l) + " " + n1(h) +
               "\" overflow=\"hidden\">" + inner.join("") + "</svg>");
      yt.forEach(function (v) { out.push(text(d.l - 5, ys(v) + 3.5, tickLabel(v, ystep), "tk", "end")); });
      if (k === 0) {
        var rowEnd = [], marks = d.marks.slice().sort(function (a, b) { return a[0] - b[0]; });
        for (var r = 0; r < EVENT_ROWS; r++) { rowEnd.push(-Infinity); }
        marks.forEach(function (mk) {
          if (mk[0] < lo || mk[0] > hi) { return; }
          var x = xs(mk[0]), row = -1, width = EVENT_CHAR_PX * mk[1].length + 6, flip = x + width > d.r;
          var start = flip ? x - width : x;
          for (var q = 0; q < EVENT_ROWS; q++) { if (start > rowEnd[q]) { row = q; break; } }
          if (row < 0) { return; }
          rowEnd[row] = start + width;
          out.push(text(flip ? x - 2 : x + 2, top + 10 + 10.5 * row, mk[1], "evl", flip ? "end" : ""));
        });
      }
    });
    xt.forEach(function (v) { out.push(text(xs(v), d.bottom + 13, tickLabel(v, xstep), "tk", "middle")); });
    return out.join("");
  }

  function draw(c) {
    c.dynEl.innerHTML = dyn(c, c.lo, c.hi);
    c.hovEl.innerHTML = "";
  }
  function setWindow(group, lo, hi) {
    (groups[group] || []).forEach(function (c) {
      var full = c.spec.hi - c.spec.lo, span = Math.max(hi - lo, full * 1e-4);
      var a = Math.max(c.spec.lo, Math.min(lo, c.spec.hi - span)), b = Math.min(c.spec.hi, a + span);
      c.lo = a; c.hi = b;
      draw(c);
      c.resetBtn.disabled = (a <= c.spec.lo && b >= c.spec.hi);
    });
  }
  function svgX(c, ev) {
    var r = c.svgEl.getBoundingClientRect(), vb = c.svgEl.viewBox.baseVal;
    return { x: (ev.clientX - r.left) / r.width * vb.width, y: (ev.clientY - r.top) / r.height * vb.height };
  }
  function timeAt(c, x) { return c.lo + (x - c.spec.l) / (c.spec.r - c.spec.l) * (c.hi - c.lo); }
  function xOf(c, t) { return c.spec.l + (t - c.lo) / (c.hi - c.lo) * (c.spec.r - c.spec.l); }
  function valueAt(c, s, t) {
    var i = lowerBound(s.tt, t - c.base);
    if (i >= s.tt.length) { i = s.tt.length - 1; }
    if (i > 0 && Math.abs(s.tt[i - 1] + c.base - t) < Math.abs(s.tt[i] + c.base - t)) { i -= 1; }
    return i < 0 ? null : s.vv[i];
  }
  function hover(group, t, source) {
    (groups[group] || []).forEach(function (c) {
      if (t === null || t < c.lo || t > c.hi) { c.hovEl.innerHTML = ""; if (c === source) { c.tip.hidden = true; } return; }
      var x = xOf(c, t), parts = [];
      c.spec.panels.forEach(function (p) { parts.push(line(x, p.y, x, p.y + p.h, "xh")); });
      c.hovEl.innerHTML = parts.join("") + (c.sel || "");
      if (c !== source) { return; }
      var rows = ["<b>t = " + esc(t.toFixed(2)) + " s</b>"];
      c.spec.panels.forEach(function (p) {
        var vals = p.s.map(function (s) {
          return "<span style=\"color:" + esc(s.c) + "\">" + esc(s.n) + "</span> " + esc(num4(valueAt(c, s, t)));
        });
        if (vals.length) { rows.push(esc(p.label) + ": " + vals.join(", ")); }
      });
      c.tip.innerHTML = rows.join("<br>");
      c.tip.hidden = false;
      var fr = c.fig.getBoundingClientRect(), sr = c.svgEl.getBoundingClientRect();
      var px = sr.left - fr.left + x / c.svgEl.viewBox.baseVal.width * sr.width;
      c.tip.style.left = (px + 14 + c.tip.offsetWidth > fr.width ? px - 14 - c.tip.offsetWidth : px + 14) + "px";
      c.tip.style.top = "4px";
    });
  }

  function attach(fig) {
    var spec;
    try { spec = JSON.parse(fig.getAttribute("data-chart")); } catch (e) { return; }
    var svgEl = fig.querySelector("svg.tchart");
    if (!svgEl) { return; }
    var c = { fig: fig, spec: spec, svgEl: svgEl, dynEl: svgEl.querySelector("g.dyn"), lo: spec.lo, hi: spec.hi, base: spec.lo };
    spec.panels.forEach(function (p) { p.s.forEach(function (s) { s.tt = decode(s.t); s.vv = decode(s.v); }); });
    svgEl.insertAdjacentHTML("beforeend", "<g class=\"hov\"></g>");
    c.hovEl = svgEl.querySelector("g.hov");
    var tools = document.createElement("div");
    tools.className = "tools";
    tools.innerHTML = "<button type=\"button\" class=\"zout\">zoom out</button> <button type=\"button\" class=\"reset\" disabled>whole flight</button>" +
      " <span>drag: zoom to a range &middot; Shift + drag: pan &middot; Ctrl + wheel: zoom &middot; double-click: reset; " +
      "charts of this flight follow</span>";
    fig.insertBefore(tools, fig.querySelector("figcaption"));
    c.resetBtn = tools.querySelector(".reset");
    c.tip = document.createElement("div");
    c.tip.className = "tip";
    c.tip.hidden = true;
    fig.appendChild(c.tip);
    (groups[spec.g] = groups[spec.g] || []).push(c);
    var drag = null;
    function inPlot(p) { return p.x >= spec.l && p.x <= spec.r; }
    svgEl.addEventListener("mousedown", function (ev) {
      var p = svgX(c, ev);
      if (ev.button !== 0 || !inPlot(p)) { return; }
      ev.preventDefault();
      drag = { x: p.x, t: timeAt(c, p.x), pan: ev.shiftKey, lo: c.lo, hi: c.hi };
    });
    window.addEventListener("mouseup", function (ev) {
      if (!drag) { return; }
      var p = svgX(c, ev), d = drag;
      drag = null; c.sel = "";
      if (d.pan) { return; }
      if (Math.abs(p.x - d.x) > 4) {
        var t = timeAt(c, Math.max(spec.l, Math.min(spec.r, p.x)));
        setWindow(spec.g, Math.min(t, d.t), Math.max(t, d.t));
      } else { c.hovEl.innerHTML = ""; }
    });
    svgEl.addEventListener("mousemove", function (ev) {
      var p = svgX(c, ev);
      if (drag && drag.pan) {
        var dt = (p.x - drag.x) / (spec.r - spec.l) * (drag.hi - drag.lo);
        setWindow(spec.g, drag.lo - dt, drag.hi - dt);
        return;
      }
      if (drag) {
        var a = Math.max(spec.l, Math.min(drag.x, p.x)), b = Math.min(spec.r, Math.max(drag.x, p.x));
        var top = spec.panels[0].y, last = spec.panels[spec.panels.length - 1];
        c.sel = rect(a, top, b - a, last.y + last.h - top, " class=\"sel\"");
      }
      hover(spec.g, inPlot(p) ? timeAt(c, p.x) : null, c);
    });
    svgEl.addEventListener("mouseleave", function () { if (!drag) { hover(spec.g, null, c); } });
    svgEl.addEventListener("dblclick", function () { setWindow(spec.g, spec.lo, spec.hi); });
    svgEl.addEventListener("wheel", function (ev) {
      if (!ev.ctrlKey) { return; }
      ev.preventDefault();
      var t = timeAt(c, svgX(c, ev).x), f = ev.deltaY > 0 ? 1.25 : 0.8;
      setWindow(spec.g, t - (t - c.lo) * f, t + (c.hi - t) * f);
    }, { passive: false });
    tools.querySelector(".zout").addEventListener("click", function () {
      var mid = (c.lo + c.hi) / 2, half = c.hi - c.lo;
      setWindow(spec.g, mid - half, mid + half);
    });
    c.resetBtn.addEventListener("click", function () { setWindow(spec.g, spec.lo, spec.hi); });
    draw(c);
    fig.setAttribute("data-ready", "1");
  }

  /* "#window=LO:HI@GROUP" (the verdict's time links, or a URL): zoom that flight's charts there */
  function fromHash(scroll) {
    var m = /[#&]window=([-0-9.]+):([-0-9.]+)(?:@([A-Za-z0-9_-]+))?/.exec(location.hash);
    if (!m) { return; }
    Object.keys(groups).forEach(function (g) {
      if (!m[3] || m[3] === g) { setWindow(g, parseFloat(m[1]), parseFloat(m[2])); }
    });
    if (scroll && m[3] && groups[m[3]]) { groups[m[3]][0].fig.scrollIntoView({ block: "start" }); }
  }
  function start() {
    Array.prototype.forEach.call(document.querySelectorAll("figure[data-chart]"), attach);
    fromHash(false);
    window.addEventListener("hashchange", function () { fromHash(true); });
    document.documentElement.setAttribute("data-charts", String(document.querySelectorAll("figure[data-ready]").length));
  }
  if (document.readyState === "loading") { document.addEventListener("DOMContentLoaded", start); } else { start(); }
}());
