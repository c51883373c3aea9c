"""Vibration and filters: VIBE levels and clipping, IMU spectra with the notch and low-pass settings
drawn on them, and a spectrogram over time and over throttle (in the manner of ArduPilot
WebTools' Filter Review).

Numbers come from the typed analysis (:mod:`flightlog.evaluation.vibration`, ``.spectra``,
``.filters``); the spectrogram of a flight is computed here on demand (it is large and not part
of the JSON). Figures only: the levels, peaks and settings are in the tables beside them.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from flightlog.app import numfmt
from flightlog.app.report import flightfigures as ff
from flightlog.app.report import plots, svg
from flightlog.app.report import timechart as tc
from flightlog.evaluation.document import FlightEvaluation
from flightlog.evaluation.filters import FilterSettings, NotchTrack
from flightlog.evaluation.spectra import Spectrogram, Spectrum

AXIS_COLOURS = {"x": "#1f6fb4", "y": "#2e7d32", "z": "#b35c00"}
NOTCH_COLOUR = "#c0392b"
#: notch centres drawn over a heat map (visible on the whole colour map and on white)
HEAT_LINE_COLOUR = "#ff3fd2"
LOWPASS_COLOUR = "#6a3d9a"
#: at most this many heat-map columns (time or throttle bins) and rows (frequency bins)
HEAT_COLUMNS = 240
HEAT_ROWS = 160
#: spectrum panels per flight (gyro and accel of each instance and stage)
MAX_SPECTRA = 6


def filters_table(settings: FilterSettings) -> dict:
    """The gyro/accel low-pass filters and every notch, as rows for the template."""
    notches = [{"prefix": n.prefix, "enabled": n.enabled, "mode": n.mode_name, "freq_hz": n.freq_hz,
                "bandwidth_hz": n.bandwidth_hz, "attenuation_db": n.attenuation_db,
                "harmonics": ", ".join(str(h) for h in n.harmonics), "reference": n.reference,
                "composite": n.composite} for n in settings.notches]
    return {"gyro_lowpass_hz": settings.gyro_lowpass_hz, "accel_lowpass_hz": settings.accel_lowpass_hz,
            "gyro_rate_hz": settings.gyro_rate_hz, "loop_rate_hz": settings.loop_rate_hz, "notches": notches,
            "notes": list(settings.notes)}


def _levels(vib) -> list[dict]:
    rows = []
    for imu in vib.levels:
        for a in imu.axes:
            rows.append({"imu": imu.label, "axis": a.axis.upper(), "mean": a.mean_mps2, "percentile": a.percentile_mps2,
                         "max": a.max_mps2, "n": imu.n})
    return rows


def vibe_chart(flight: FlightEvaluation, vib, thresholds) -> tc.Figure | None:
    """VIBE x/y/z per accelerometer and the clip counters over the flight (linked to its charts)."""
    if not vib.series:
        return None
    lo, hi = flight.flight.start_s, flight.flight.end_s
    panels = []
    top = max((float(np.nanmax(np.r_[s.x_mps2, s.y_mps2, s.z_mps2])) for s in vib.series
               if np.isfinite(np.r_[s.x_mps2, s.y_mps2, s.z_mps2]).any()), default=0.0)
    refs = [tc.Series(f"warn {thresholds.vibration_warn_mps2:g}", np.array([lo, hi]),
                      np.full(2, thresholds.vibration_warn_mps2), "#e0a526", dash=True, width=1.0)]
    if top > thresholds.vibration_warn_mps2:
        refs.append(tc.Series(f"fail {thresholds.vibration_fail_mps2:g}", np.array([lo, hi]),
                              np.full(2, thresholds.vibration_fail_mps2), NOTCH_COLOUR, dash=True, width=1.0))
    for s in vib.series:
        series = [tc.Series(f"{a.upper()}", s.time_s, v, AXIS_COLOURS[a], width=1.0)
                  for a, v in (("x", s.x_mps2), ("y", s.y_mps2), ("z", s.z_mps2))]
        panels.append(tc.Panel(f"vibration {s.label} (m/s/s)", tuple(series + refs), height=110, zero_line=True))
    clips = [s for s in vib.series if s.clip is not None and np.isfinite(s.clip).any()]
    if clips:
        panels.append(tc.Panel("accelerometer clip count (cumulative)",
                               tuple(tc.Series(f"clip {s.label}", s.time_s, s.clip, svg.colour_of(k + 2), width=1.2)
                                     for k, s in enumerate(clips)), height=80, zero_line=True))
    title = f"Flight {flight.index}: vibration levels and clipping"
    chart = tc.TimeChart(f"f{flight.index}-vibe", ff.group_of(flight.index), (lo, hi), tuple(panels),
                         ff.phase_spans(flight), alt=title)
    return tc.draw(chart, caption=f"VIBE levels ({vib.source}, {numfmt.number(vib.rate_hz, 3)} Hz) per axis with the "
                                  f"verdict's thresholds (dashed), and the clip counters, while airborne.")


def _notch_marks(spec: Spectrum, tracks: Sequence[NotchTrack], settings: FilterSettings
                 ) -> tuple[tuple[plots.VLine, ...], tuple[plots.XSpan, ...]]:
    """Notch centres (median over the flight, per harmonic) as lines, the range the centre moved
    through widened by the bandwidth as spans, and the gyro low-pass as a line."""
    lines, spans = [], []
    nyquist = spec.nyquist_hz
    if spec.sensor == "gyro" and settings.gyro_lowpass_hz:
        lines.append(plots.VLine(settings.gyro_lowpass_hz, f"LPF {settings.gyro_lowpass_hz:g} Hz", LOWPASS_COLOUR))
    if spec.sensor == "accel" and settings.accel_lowpass_hz:
        lines.append(plots.VLine(settings.accel_lowpass_hz, f"LPF {settings.accel_lowpass_hz:g} Hz", LOWPASS_COLOUR))
    if spec.sensor != "gyro":
        return tuple(lines), tuple(spans)
    by_prefix = {t.notch.prefix: t for t in tracks}
    for n in settings.enabled_notches:
        t = by_prefix.get(n.prefix)
        f = t.base_hz[np.isfinite(t.base_hz)] if t is not None else np.array([])
        lo_c, med, hi_c = (float(f.min()), float(np.median(f)), float(f.max())) if f.size else (n.freq_hz,) * 3
        for h in n.harmonics:
            centre = med * h
            if not np.isfinite(centre) or centre >= nyquist:
                continue
            name = n.prefix.rstrip("_")
            lines.append(plots.VLine(centre, f"{name} {centre:.0f} Hz" if h == n.harmonics[0] else "", NOTCH_COLOUR))
            spans.append(plots.XSpan(max(lo_c * h - n.bandwidth_hz * h / 2, 0.0), hi_c * h + n.bandwidth_hz * h / 2,
                                     NOTCH_COLOUR, "notch centre range + bandwidth"))
    return tuple(lines), tuple(spans)


def spectrum_figure(flight: FlightEvaluation, spectra: Sequence[Spectrum], tracks: Sequence[NotchTrack],
                    settings: FilterSettings) -> tuple[plots.Figure | None, list[dict]]:
    """Spectra of one flight as small multiples, and a row per spectrum (source, rate, peaks, note)."""
    rows, panels = [], []
    for spec in spectra:
        peaks = ", ".join(f"{p.axis.upper()} {p.freq_hz:.0f} Hz" for p in spec.peaks[:6])
        rows.append({"sensor": spec.sensor, "instance": spec.instance, "source": spec.source, "stage": spec.stage,
                     "rate_hz": spec.sample_rate_hz, "segments": spec.n_segments, "peaks": peaks, "note": spec.note,
                     "available": spec.available})
        if not spec.available or len(panels) >= MAX_SPECTRA:
            continue
        vlines, spans = _notch_marks(spec, tracks, settings)
        lines = tuple(plots.Line(spec.freq_hz, spec.psd[a], AXIS_COLOURS[a], a.upper(), width=1.0)
                      for a in ("x", "y", "z") if a in spec.psd)
        panels.append(plots.XYPanel(f"{spec.sensor} IMU {spec.instance}, {spec.source} {spec.stage}".strip(),
                                    "frequency (Hz)", f"PSD {spec.psd_unit}", lines=lines, vlines=vlines, xspans=spans,
                                    y_log=True, x_range=(0.0, spec.nyquist_hz)))
    if not panels:
        return None, rows
    title = f"Flight {flight.index}: IMU spectra with the filter settings"
    fig = plots.small_multiples(panels, alt=title, ncols=2, panel_height=210,
                                caption="Power spectral density per axis (log scale) while airborne. Dashed: the gyro "
                                        "low-pass and each harmonic notch's centre (median over the flight); shaded: "
                                        "the range the notch centre moved through, widened by its bandwidth.")
    return fig, rows


def _binned(values: np.ndarray, centres: np.ndarray, edges: np.ndarray) -> np.ndarray:
    """Mean of the rows of ``values`` whose ``centres`` fall in each bin of ``edges`` (NaN if none)."""
    idx = np.clip(np.digitize(centres, edges) - 1, 0, edges.size - 2)
    ok = np.isfinite(centres)
    out = np.zeros((edges.size - 1, values.shape[1]))
    count = np.bincount(idx[ok], minlength=edges.size - 1)
    np.add.at(out, idx[ok], values[ok])
    with np.errstate(invalid="ignore", divide="ignore"):
        out = out / count[:, None]
    out[count == 0] = np.nan
    return out


def _rows(freq_hz: np.ndarray, psd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Average frequency bins down to at most :data:`HEAT_ROWS`; returns (edges, psd (n, rows))."""
    n = freq_hz.size
    k = max(1, int(np.ceil(n / HEAT_ROWS)))
    m = n // k
    p = psd[:, : m * k].reshape(psd.shape[0], m, k).mean(axis=2)
    f = freq_hz[: m * k].reshape(m, k)
    step = (freq_hz[1] - freq_hz[0]) if n > 1 else 1.0
    edges = np.r_[f[:, 0] - step / 2, f[-1, -1] + step / 2]
    return np.maximum(edges, 0.0), p


def spectrogram_figure(flight: FlightEvaluation, sg: Spectrogram, tracks: Sequence[NotchTrack],
                       settings: FilterSettings) -> plots.Figure | None:
    """Gyro PSD (sum of the axes) over time and over motor throttle, the notch centres drawn on it."""
    if not sg.available:
        return None
    total = sum(sg.psd[a] for a in sg.psd)
    f_edges, p = _rows(sg.freq_hz, total)
    lo, hi = float(np.nanmin(sg.time_s)), float(np.nanmax(sg.time_s))
    cols = min(HEAT_COLUMNS, max(sg.time_s.size, 1))
    t_edges = np.linspace(lo, hi if hi > lo else lo + 1.0, cols + 1)
    heat_t = plots.Heat(t_edges, f_edges, _binned(p, sg.time_s, t_edges).T, f"PSD ({sg.unit})^2/Hz")
    lines_t, lines_thr = [], []
    by_prefix = {t.notch.prefix: t for t in tracks}
    for n in settings.enabled_notches:
        t = by_prefix.get(n.prefix)
        for h in n.harmonics:
            if t is not None and t.time_s.size:
                lines_t.append(plots.Line(t.time_s, t.harmonic_hz(h, settings.gyro_rate_hz), HEAT_LINE_COLOUR,
                                          "notch centres" if h == n.harmonics[0] else "", dash=True, width=1.0))
            thr = np.linspace(0.0, 1.0, 101)
            lines_thr.append(plots.Line(thr, n.throttle_centre_hz(thr) * h, HEAT_LINE_COLOUR,
                                        "notch centres" if h == n.harmonics[0] else "", dash=True, width=1.0))
    panels = [plots.XYPanel(f"{sg.sensor} IMU {sg.instance} over time ({sg.source} {sg.stage})".strip(),
                            "time since boot (s)", "frequency (Hz)", heat=heat_t, lines=tuple(lines_t),
                            y_range=(0.0, float(f_edges[-1])), x_range=(lo, hi if hi > lo else lo + 1.0))]
    if np.isfinite(sg.throttle).any():
        by = sg.by_throttle(0.05)
        total_thr = sum(by.psd[a] for a in by.psd)
        _, pt = _rows(by.freq_hz, total_thr)
        used = np.flatnonzero(by.count > 0)
        a, b = used.min(), used.max() + 1
        heat_thr = plots.Heat(by.throttle_edges[a:b + 1], f_edges, pt[a:b].T, f"PSD ({sg.unit})^2/Hz")
        panels.append(plots.XYPanel(f"over motor throttle ({sg.throttle_source})", "throttle (0..1)", "frequency (Hz)",
                                    heat=heat_thr, lines=tuple(lines_thr), y_range=(0.0, float(f_edges[-1])),
                                    x_range=(float(by.throttle_edges[a]), float(by.throttle_edges[b]))))
    title = f"Flight {flight.index}: gyro spectrogram"
    return plots.small_multiples(panels, alt=title, ncols=2, panel_height=230,
                                 caption="Gyro power (sum of the three axes, colour: log scale) over time and averaged "
                                         "per 5 % of motor throttle; magenta dashed: the notch centres per harmonic "
                                         "(as logged or computed from the settings). Motor noise that follows the "
                                         "throttle should lie on them.")


def section(analysis, flights: Sequence[FlightEvaluation], draw: set[int]) -> dict:
    """Template data of the vibration and filters section (``draw``: flights that get figures)."""
    if analysis is None:
        return {"available": False, "filters": None, "flights": []}
    out = []
    t = analysis.verdict.thresholds
    for f in flights:
        fa = analysis.flight(f.index)
        if fa is None:
            continue
        vib = fa.vibration
        entry = {"index": f.index, "available": vib.available, "note": vib.note, "source": vib.source,
                 "percentile": vib.percentile, "levels": _levels(vib),
                 "clipping": [c.to_dict() for c in vib.clipping], "figures": [], "spectra": []}
        spec_fig, entry["spectra"] = spectrum_figure(f, fa.spectra, fa.notch_tracks, analysis.filters)
        entry["tracks"] = [tr.summary() for tr in fa.notch_tracks]
        if f.index in draw:
            vc = vibe_chart(f, vib, t)
            entry["figures"] = [x for x in (vc, spec_fig) if x is not None]
            gyros = [s for s in fa.spectra if s.sensor == "gyro" and s.available]
            gyro = next((s for s in gyros if "pre" in s.stage), gyros[0] if gyros else None)  # raw noise first
            if gyro is not None:
                sg = analysis.spectrogram(f.index, sensor="gyro", instance=gyro.instance, source=
                                          "batch" if gyro.source.startswith("ISB") else "imu",
                                          stage=gyro.stage if gyro.source.startswith("ISB") else None)
                fig = spectrogram_figure(f, sg, fa.notch_tracks, analysis.filters)
                if fig is not None:
                    entry["figures"].append(fig)
        out.append(entry)
    return {"available": True, "filters": filters_table(analysis.filters), "flights": out}
