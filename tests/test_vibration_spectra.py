"""Vibration levels (both VIBE layouts, MAVLink VIBRATION), filter settings and the notch centre
track, and IMU / batch-sampler spectra with known content; checked on the real logs too."""

from __future__ import annotations


import numpy as np
import pandas as pd
import pytest

import flightlog
from analysis_logs import read_quiet
from conftest import REAL_LOGS, real_log_params
from flightlog.evaluation.filters import (FilterSettings, NotchSettings, filter_settings, harmonic_numbers,
                                          notch_tracks)
from flightlog.evaluation.spectra import batch_blocks, spectra, spectrogram, spectrum
from flightlog.evaluation.vibration import clip_increase, vibration
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.log import FlightLog, MessageFormat, SourceInfo


def make_log(messages, params=None, fmt="dataflash", formats=None) -> FlightLog:
    return FlightLog(messages=messages, formats=formats or {}, source=SourceInfo("synthetic.bin", fmt, 0),
                     params=params or {}, vehicle="copter")


def frame(t, **cols) -> pd.DataFrame:
    d = {"TimeUS": (np.asarray(t) * 1e6).astype(np.int64)}
    d.update({k: np.asarray(v) for k, v in cols.items()})
    d["time_s"] = np.asarray(t, dtype=np.float64)
    return pd.DataFrame(d)


# ----------------------------------------------------------------------------- vibration


def test_clip_counter_increase_survives_a_reset():
    assert clip_increase(np.array([0, 0, 3, 3, 7, 0, 2])) == (0, 2, 9)
    assert clip_increase(np.array([])) == (0, 0, 0)


def test_vibe_per_imu_layout_levels_and_clipping():
    t = np.arange(0, 100, 0.1)
    rows = []
    for imu, level in ((0, 10.0), (1, 40.0)):
        x = np.linspace(0, 2 * level, t.size)  # uniform 0..2 level: mean = level, p95 = 1.9 level
        rows.append(frame(t, IMU=np.full(t.size, imu), VibeX=x, VibeY=x / 2, VibeZ=x / 4,
                          Clip=np.where(t > 50, 5 * imu, 0)))
    log = make_log({"VIBE": pd.concat(rows).sort_values("time_s", kind="stable")})
    v = vibration(log, 0, 100)
    assert v.layout.startswith("per-IMU") and [i.imu for i in v.levels] == [0, 1]
    x1 = v.levels[1].axes[0]
    assert x1.mean_mps2 == pytest.approx(40.0, rel=1e-6)
    assert x1.percentile_mps2 == pytest.approx(0.95 * 80.0, rel=1e-3)
    assert x1.max_mps2 == pytest.approx(80.0)
    imu, axis = v.worst
    assert (imu.imu, axis.axis) == (1, "x")
    assert [(c.imu, c.increase) for c in v.clipping] == [(0, 0), (1, 5)] and v.clip_increase == 5
    # a window before the clipping sees none
    assert vibration(log, 0, 40).clip_increase == 0
    frame_ = v.to_frame()
    assert set(frame_["series"]) == {"IMU 0", "IMU 1"} and len(frame_) == 2 * t.size


def test_old_layout_clip0_2_and_mavlink_vibration():
    t = np.arange(0, 30, 0.1)
    old = make_log({"VIBE": frame(t, VibeX=np.full(t.size, 12.0), VibeY=np.full(t.size, 13.0),
                                  VibeZ=np.full(t.size, 25.0), Clip0=np.where(t > 10, 4, 0),
                                  Clip1=np.zeros(t.size), Clip2=np.where(t > 20, 1, 0))})
    v = vibration(old, 0, 30)
    assert v.levels[0].imu is None and v.levels[0].label == "primary IMU"
    assert v.worst[1].axis == "z" and v.worst[1].percentile_mps2 == pytest.approx(25.0)
    assert [(c.imu, c.increase) for c in v.clipping] == [(0, 4), (1, 0), (2, 1)]
    tlog = make_log({"VIBRATION": frame(t, vibration_x=np.full(t.size, 5.0), vibration_y=np.full(t.size, 6.0),
                                        vibration_z=np.full(t.size, 7.0), clipping_0=np.zeros(t.size),
                                        clipping_1=np.zeros(t.size), clipping_2=np.zeros(t.size))}, fmt="tlog")
    tv = vibration(tlog, 0, 30)
    assert tv.source == "VIBRATION" and tv.worst[1].percentile_mps2 == pytest.approx(7.0)
    none = vibration(make_log({}), 0, 30)
    assert not none.available and "no vibration data" in none.note


# ----------------------------------------------------------------------------- filters


def test_harmonics_and_the_throttle_notch_formula():
    assert harmonic_numbers(3) == (1, 2) and harmonic_numbers(0b101) == (1, 3)
    n = NotchSettings("INS_HNTCH_", True, 80.0, 40.0, 40.0, (1, 2), mode=1, reference=0.25, min_ratio=0.75)
    thr = np.array([0.0, 0.09, 0.25, 0.5])
    # 80 * max(0.75, sqrt(thr / 0.25)): 0.75 floor, sqrt(0.36) = 0.6 -> floor, 1, sqrt(2)
    assert n.throttle_centre_hz(thr) == pytest.approx([60.0, 60.0, 80.0, 80.0 * np.sqrt(2)])
    fixed = NotchSettings("INS_HNTCH_", True, 80.0, 40.0, 40.0, (1,), mode=1, reference=0.0)
    assert fixed.fixed and fixed.throttle_centre_hz(thr) == pytest.approx([80.0] * 4)
    assert NotchSettings("x", True, 1, 1, 1, options=1).composite == 2
    assert NotchSettings("x", True, 1, 1, 1, options=16).composite == 3


def test_notch_track_computed_from_throttle_and_harmonic_cut():
    t = np.arange(0, 20, 0.1)
    thr = np.where(t < 10, 0.25, 0.49)
    params = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 100.0, "INS_HNTCH_BW": 50, "INS_HNTCH_REF": 0.25,
              "INS_HNTCH_MODE": 1, "INS_HNTCH_HMNCS": 3, "INS_GYRO_FILTER": 40.0, "INS_ACCEL_FILTER": 20.0}
    log = make_log({"CTUN": frame(t, ThO=thr), "IMU": frame(t, I=np.zeros(t.size), GHz=np.full(t.size, 400.0))},
                   params)
    fs = filter_settings(log)
    assert fs.gyro_lowpass_hz == 40.0 and fs.gyro_rate_hz == 400.0 and len(fs.enabled_notches) == 1
    (track,) = notch_tracks(log, fs, 0, 20)
    assert track.source == "computed" and "CTUN.ThO" in track.how
    assert track.base_hz[t < 10] == pytest.approx(100.0)
    assert track.base_hz[t >= 10] == pytest.approx(100.0 * np.sqrt(0.49 / 0.25))  # 140 Hz
    # the 2nd harmonic (200 and 280 Hz) lies above 0.48 * 400 = 192 Hz: the firmware disables it
    assert np.isnan(track.harmonic_hz(2, fs.gyro_rate_hz)).all()
    assert track.harmonic_hz(2) == pytest.approx(2 * track.base_hz)


def test_harmonic_at_or_above_048_of_the_gyro_rate_is_disabled():
    t = np.array([0.0, 1.0])
    base = NotchSettings("INS_HNTCH_", True, 90.0, 40.0, 40.0, (1, 2, 3), mode=0)
    from flightlog.evaluation.filters import NotchTrack

    track = NotchTrack(base, "computed", "", t, np.array([90.0, 100.0]))
    # 0.48 * 400 = 192 Hz: the 2nd harmonic at 180 stays, at 200 goes; the 3rd goes
    assert track.harmonic_hz(2, 400.0)[0] == pytest.approx(180.0) and np.isnan(track.harmonic_hz(2, 400.0)[1])
    assert np.isnan(track.harmonic_hz(3, 400.0)).all()
    assert track.harmonic_hz(3) == pytest.approx([270.0, 300.0])  # rate unknown: not cut


def test_sensor_modes_use_the_logged_track_or_say_why_not():
    t = np.arange(0, 10, 0.1)
    params = {"INS_HNTCH_ENABLE": 1, "INS_HNTCH_FREQ": 80.0, "INS_HNTCH_REF": 1.0, "INS_HNTCH_MODE": 3}
    no_ftn = notch_tracks(make_log({}, params), filter_settings(make_log({}, params)), 0, 10)
    assert len(no_ftn) == 1 and not no_ftn[0].base_hz.size and "ESC telemetry" in no_ftn[0].note
    ftn = frame(t, I=np.zeros(t.size), NDn=np.full(t.size, 2), NF1=np.where(t < 2, 0.0, 95.0),
                NF2=np.full(t.size, 97.0), NF3=np.zeros(t.size))
    log = make_log({"FTN": ftn}, params)
    (track,) = notch_tracks(log, filter_settings(log), 0, 10)
    assert track.source == "logged" and track.how == "FTN.NF1"
    assert np.isnan(track.base_hz[t < 2]).all() and track.base_hz[t >= 2] == pytest.approx(95.0)
    assert track.extra_hz.shape == (t.size, 2)
    assert track.extra_hz[:, 0] == pytest.approx(97.0) and np.isnan(track.extra_hz[:, 1]).all()


def test_filter_settings_without_notch_parameters():
    fs = filter_settings(make_log({}, {"INS_GYRO_FILTER": 20.0}))
    assert isinstance(fs, FilterSettings) and not fs.notches and fs.notes


# ----------------------------------------------------------------------------- spectra


def test_imu_spectrum_finds_a_known_tone_and_states_the_nyquist_limit():
    fs_hz = 25.0
    t = np.arange(0, 120, 1 / fs_hz)
    rng = np.random.default_rng(0)
    gyr = np.radians(5.0) * np.sin(2 * np.pi * 7.0 * t) + rng.normal(0, 0.002, t.size)
    imu = frame(t, I=np.zeros(t.size), GyrX=gyr, GyrY=0.1 * gyr, GyrZ=np.zeros(t.size) + rng.normal(0, 1e-3, t.size),
                AccX=np.zeros(t.size), AccY=np.zeros(t.size), AccZ=np.full(t.size, -9.8))
    log = make_log({"IMU": imu})
    s = spectrum(log, 0, 120, sensor="gyro")
    assert s.available and s.source == "IMU" and s.unit == "deg/s"
    assert s.sample_rate_hz == pytest.approx(25.0) and s.nyquist_hz == pytest.approx(12.5)
    top = max((p for p in s.peaks if p.axis == "x"), key=lambda p: p.psd)
    assert top.freq_hz == pytest.approx(7.0, abs=0.5)
    # Parseval: the tone's power (amplitude^2 / 2 = 12.5 (deg/s)^2) is the PSD's integral
    df = s.freq_hz[1] - s.freq_hz[0]
    assert np.sum(s.psd["x"]) * df == pytest.approx(12.5, rel=0.1)
    assert s.note.startswith("IMU logged at 25 Hz: spectrum only to 12.5 Hz, too slow to see motor noise")


def _batch_frames(rate_hz: float, n_blocks: int, tone_hz: float, instance: int = 0, post_tone_hz: float | None = None):
    """ISBH/ISBD records of gyro blocks (1024 samples each) with a tone, as the firmware writes
    them: value * mul stored as int16, 32 samples per ISBD row."""
    mul = 938  # INT16_MAX / radians(2000)
    heads, datas = [], []
    t0 = 10.0
    seq = 0
    for b in range(n_blocks):
        for j, (inst, tone) in enumerate(((instance, tone_hz),) + (((instance + 1, post_tone_hz),) if post_tone_hz
                                                                    else ())):
            start = t0 + b * 1.0 + 0.2 * j
            ts = start + np.arange(1024) / rate_hz
            x = np.radians(20.0) * np.sin(2 * np.pi * tone * ts)
            raw = np.round(x * mul).astype(np.int16)
            heads.append({"time_s": start + 0.5, "N": seq, "type": 1, "instance": inst, "mul": mul, "smp_cnt": 1024,
                          "SampleUS": int(start * 1e6), "smp_rate": rate_hz})
            for k in range(32):
                chunk = raw[32 * k:32 * (k + 1)]
                datas.append({"time_s": start + 0.5 + 0.001 * (k + 1), "N": seq, "seqno": k, "x": chunk,
                              "y": np.zeros(32, np.int16), "z": np.zeros(32, np.int16)})
            seq += 1
    h = pd.DataFrame(heads)
    h["TimeUS"] = (h["time_s"] * 1e6).astype(np.int64)
    d = pd.DataFrame(datas)
    d["TimeUS"] = (d["time_s"] * 1e6).astype(np.int64)
    return h, d


def test_batch_sampler_blocks_give_the_raw_rate_spectrum():
    h, d = _batch_frames(1000.0, 6, 120.0)
    log = make_log({"ISBH": h, "ISBD": d})
    blocks = batch_blocks(log)["gyro"]
    assert len(blocks) == 6 and blocks[0][1] == "pre-filter" and blocks[0][4].shape == (3, 1024)
    assert np.max(np.abs(blocks[0][4][0])) == pytest.approx(np.radians(20.0), rel=2e-3)
    s = spectrum(log, 0, 100, sensor="gyro")
    assert s.source == "ISBD" and s.sample_rate_hz == 1000.0 and s.n_segments == 6 and not s.note
    top = max((p for p in s.peaks if p.axis == "x"), key=lambda p: p.psd)
    assert top.freq_hz == pytest.approx(120.0, abs=1.0)
    # a block that lost an ISBD record is left out, not filled
    log2 = make_log({"ISBH": h, "ISBD": d.drop(index=40)})
    assert len(batch_blocks(log2)["gyro"]) == 5


def test_pre_and_post_filter_blocks_are_told_apart():
    """INS_LOG_BAT_OPT 4: the post-filter block of IMU 0 is written as instance 0 + the IMU
    count (here 1)."""
    h, d = _batch_frames(1000.0, 4, 120.0, post_tone_hz=40.0)
    t = np.arange(0, 20, 0.1)
    imu = frame(t, I=np.zeros(t.size), GyrX=np.zeros(t.size), GyrY=np.zeros(t.size), GyrZ=np.zeros(t.size),
                AccX=np.zeros(t.size), AccY=np.zeros(t.size), AccZ=np.zeros(t.size))
    log = make_log({"ISBH": h, "ISBD": d, "IMU": imu}, {"INS_LOG_BAT_OPT": 4})
    found = {(s.stage, round(max(s.peaks, key=lambda p: p.psd).freq_hz)) for s in spectra(log, 0, 100)
             if s.sensor == "gyro" and s.available}
    assert found == {("pre-filter", 120), ("post-filter", 40)}


def test_spectrogram_over_throttle():
    """The tone follows the throttle (60 Hz at 0.35, 100 Hz at 0.65): the throttle bins show it."""
    rate = 1000.0
    h1, d1 = _batch_frames(rate, 5, 60.0)
    h2, d2 = _batch_frames(rate, 5, 100.0)
    shift = 6.0
    h2["time_s"] += shift
    d2["time_s"] += shift
    h2["SampleUS"] += int(shift * 1e6)
    h2["N"] += 100
    d2["N"] += 100
    h = pd.concat([h1, h2], ignore_index=True)
    d = pd.concat([d1, d2], ignore_index=True)
    for f in (h, d):
        f["TimeUS"] = (f["time_s"] * 1e6).astype(np.int64)
    t = np.arange(0, 30, 0.1)
    ctun = frame(t, ThO=np.where(t < 15.5, 0.35, 0.65))
    log = make_log({"ISBH": h, "ISBD": d, "CTUN": ctun})
    sg = spectrogram(log, 0, 30, sensor="gyro")
    assert sg.available and sg.psd["x"].shape == (10, sg.freq_hz.size)
    assert sg.throttle[:5] == pytest.approx(0.35) and sg.throttle[5:] == pytest.approx(0.65)
    by = sg.by_throttle(0.1)
    peak = {round(float(by.throttle_edges[k]), 1): by.freq_hz[np.argmax(by.psd["x"][k])]
            for k in np.flatnonzero(by.count)}
    assert sorted(peak) == [0.3, 0.6] and list(by.count[by.count > 0]) == [5, 5]
    assert peak[0.3] == pytest.approx(60.0, abs=1.0) and peak[0.6] == pytest.approx(100.0, abs=1.0)


def test_no_imu_data_says_so():
    s = spectrum(make_log({}), 0, 10)
    assert not s.available and "no IMU 0 gyro data" in s.note
    with pytest.raises(ValueError, match="sensor"):
        spectrum(make_log({}), 0, 10, sensor="mag")


def test_written_batch_log_round_trip(tmp_path):
    """ISBH/ISBD written as a DataFlash log (32-element int16 arrays, format 'a') and read back
    decode to the same blocks."""
    h, d = _batch_frames(2000.0, 3, 250.0)
    fmts = {"ISBH": MessageFormat("ISBH", 210, "QHBBHHQf", ("TimeUS", "N", "type", "instance", "mul", "smp_cnt",
                                                              "SampleUS", "smp_rate")),
            "ISBD": MessageFormat("ISBD", 211, "QHHaaa", ("TimeUS", "N", "seqno", "x", "y", "z"))}
    d = d.assign(x=[np.asarray(v, np.int16) for v in d["x"]])
    path = tmp_path / "isb.bin"
    write_dataflash(path, {"ISBH": h.drop(columns="time_s"), "ISBD": d.drop(columns="time_s")}, fmts)
    log = flightlog.read(path)
    blocks = batch_blocks(log)["gyro"]
    assert len(blocks) == 3 and blocks[0][3] == pytest.approx(2000.0)
    s = spectrum(log, 0, 100)
    assert max((p for p in s.peaks if p.axis == "x"), key=lambda p: p.psd).freq_hz == pytest.approx(250.0, abs=2.0)


# ----------------------------------------------------------------------------- real logs


@pytest.mark.real_logs
@pytest.mark.parametrize("path", real_log_params())
def test_real_logs_vibration_and_spectra_are_physical(path):
    log = read_quiet(path)
    lo, hi = log.time_range_s
    v = vibration(log, lo, hi)
    if v.available:
        for imu in v.levels:
            for axis in imu.axes:
                assert 0 <= axis.mean_mps2 <= axis.percentile_mps2 <= axis.max_mps2 < 1000
        assert all(c.increase >= 0 for c in v.clipping)
    for s in spectra(log, lo, hi):
        if s.available:
            assert s.freq_hz[-1] == pytest.approx(s.nyquist_hz, rel=0.02)
            assert all(np.all(np.isfinite(p)) and np.all(p >= 0) for p in s.psd.values())
            if s.nyquist_hz < 50:
                assert "too slow to see motor noise" in s.note


@pytest.mark.real_logs
def test_real_batch_sampler_log(real_logs_dir):
    """andy8901 (4.7-dev): batch blocks of IMU 0 at 2 kHz, pre and post filter (INS_LOG_BAT_OPT 4,
    two IMUs: post-filter blocks are written as instance 2); the decoded accelerometer sits at
    -1 g on Z, and the notch is in-flight FFT mode with its logged centre (FTNS)."""
    log = read_quiet(REAL_LOGS / "andy8901__log_11_2026-6-3-09-17-42.bin")
    blocks = batch_blocks(log)
    stages = {(b[0], b[1]) for b in blocks["gyro"]}
    assert stages == {(0, "pre-filter"), (0, "post-filter")}
    acc_z = np.concatenate([b[4][2] for b in blocks["accel"] if b[1] == "pre-filter"])
    assert np.median(acc_z) == pytest.approx(-9.8, abs=1.5)
    rates = {round(b[3]) for b in blocks["gyro"]}
    assert rates == {2016}
    fs = filter_settings(log)
    (notch,) = fs.enabled_notches
    assert notch.mode == 4 and notch.harmonics == (1, 2, 3)
    tracks = notch_tracks(log, fs, *log.time_range_s)
    assert [t.source for t in tracks] == ["logged"] and tracks[0].how == "FTNS.NF"


def test_instance_rows_of_a_log_joining_both_layouts_keep_every_row():
    """A log that joins a 4.x file (IMU.I) and an older one (no instance column): the rows without
    an instance are the single-instance layout's, instance 0; none is lost and nothing raises."""
    import pandas as pd

    from flightlog.evaluation.logseries import instance_frames

    imu = pd.DataFrame({"time_s": np.arange(6.0), "GyrX": np.arange(6.0),
                        "I": [0.0, 1.0, 0.0, 1.0, np.nan, np.nan]})
    out = instance_frames({"IMU": imu}, "IMU", "I")
    assert sorted(out) == [0, 1]
    assert out[0]["GyrX"].tolist() == [0.0, 2.0, 4.0, 5.0] and out[1]["GyrX"].tolist() == [1.0, 3.0]
    assert sum(len(f) for f in out.values()) == len(imu)


def test_vibration_levels_of_a_log_joining_both_layouts():
    """VIBE rows with and without the IMU column (fuzz: concat_other on Erle-Brain3 raised "cannot
    convert float NaN to integer"): the rows without an instance are IMU 0's, and nothing raises."""
    import pandas as pd

    from flightlog.evaluation.vibration import vibration

    vibe = pd.DataFrame({"time_s": np.arange(8.0), "VibeX": np.arange(8.0), "VibeY": 1.0, "VibeZ": 2.0,
                         "Clip": 0.0, "IMU": [0.0, 1.0, 0.0, 1.0, np.nan, np.nan, np.nan, np.nan]})
    vib = vibration({"VIBE": vibe}, 0.0, 7.0)
    assert [lvl.imu for lvl in vib.levels] == [0, 1]


def test_battery_with_voltage_too_sparse_for_its_rolling_median():
    """BAT with a finite voltage in one row of twenty (a joined log's other layout leaves it NaN):
    no sustained minimum can be formed, and the battery is still reported (fuzz: All-NaN slice)."""
    import pandas as pd

    from flightlog.evaluation.power import battery

    t = np.arange(0.0, 100.0, 0.1)
    volt = np.where(np.arange(t.size) % 20 == 0, 12.0, np.nan)
    bat = pd.DataFrame({"time_s": t, "Volt": volt, "Curr": np.where(np.isfinite(volt), 10.0, np.nan)})
    (b,) = battery({"BAT": bat}, 0.0, 100.0)
    assert b.sustained_min_v is None and b.loaded_median_v == pytest.approx(12.0)
