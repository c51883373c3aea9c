"""Seeded mutation fuzzing of the readers on small synthetic logs of all three formats.

Every variant (tests/mutate.py: 37 kinds of damage, seeded) must give a FlightLog or a
documented FlightLogError, never another exception; and what holds today must keep holding:
truncation recovers every intact record, a zeroed block every record outside it whose FMT
survived, never fewer rows than pymavlink, reads are deterministic, and every byte of a
DataFlash log is a record's or a reported skipped span's. Bounded to well under a minute;
``bench/fuzz.py`` runs thousands of variants of the real logs through every stage.
"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pandas as pd
import pytest

import flightlog
from flightlog.errors import FlightLogError
from flightlog.formats.dataflash import parse_dataflash, record_index
from flightlog.formats.dataflash_writer import write_dataflash
from flightlog.log import skipped_bytes
from logbytes import tiny_text_log, tiny_tlog
from mutate import KINDS, kinds_for, variant

SEED = 20250101
VARIANTS_PER_KIND = {"dataflash": 8, "text": 8, "tlog": 8}


def _synthetic_bin(tmp_path_factory) -> bytes:
    """A 40 s flight written with the project's writer (ATT, CTUN, MODE, EV, ARM, PARM, MSG)."""
    rng = np.random.default_rng(7)
    t = np.arange(1.0, 41.0, 0.1)
    n = t.size
    us = np.rint(t * 1e6).astype(np.uint64)
    roll = np.sin(t).astype(np.float32)
    frames = {
        "ATT": pd.DataFrame({"TimeUS": us, "DesRoll": roll, "Roll": roll + rng.normal(0, 0.1, n).astype(np.float32),
                             "DesPitch": roll, "Pitch": roll, "DesYaw": np.full(n, 90, np.float32),
                             "Yaw": np.full(n, 91, np.float32), "AEKF": np.full(n, 3, np.uint8), "time_s": us / 1e6}),
        "CTUN": pd.DataFrame({"TimeUS": us, "ThI": np.full(n, 0.4, np.float32), "ABst": np.zeros(n, np.float32),
                              "ThO": np.full(n, 0.4, np.float32), "ThH": np.full(n, 0.35, np.float32),
                              "DAlt": np.clip(t - 5, 0, 10).astype(np.float32),
                              "Alt": np.clip(t - 5.2, 0, 10).astype(np.float32), "BAlt": np.clip(t - 5, 0, 10),
                              "DSAlt": np.zeros(n, np.float32), "SAlt": np.zeros(n, np.float32),
                              "TAlt": np.zeros(n, np.float32), "DCRt": np.zeros(n, np.int16), "CRt": np.zeros(n, np.int16),
                              "time_s": us / 1e6}),
        "MODE": pd.DataFrame({"TimeUS": np.array([1_000_000, 20_000_000], np.uint64), "Mode": np.array([5, 9], np.int8),
                              "ModeNum": np.array([5, 9], np.uint8), "Rsn": np.array([1, 1], np.uint8),
                              "time_s": [1.0, 20.0]}),
        "EV": pd.DataFrame({"TimeUS": np.array([2_000_000, 38_000_000], np.uint64), "Id": np.array([10, 11], np.uint8),
                            "time_s": [2.0, 38.0]}),
        "ARM": pd.DataFrame({"TimeUS": np.array([2_000_000, 38_000_000], np.uint64), "ArmState": np.array([1, 0], np.uint8),
                             "ArmChecks": np.zeros(2, np.uint32), "Forced": np.zeros(2, np.uint8),
                             "Method": np.zeros(2, np.uint8), "time_s": [2.0, 38.0]}),
        "PARM": pd.DataFrame({"TimeUS": np.array([900_000, 900_000], np.uint64), "Name": ["ATC_RAT_RLL_P", "MOT_SPIN_MIN"],
                              "Value": np.array([0.135, 0.15], np.float32), "Default": np.array([0.135, 0.15], np.float32),
                              "time_s": [0.9, 0.9]}),
        "MSG": pd.DataFrame({"TimeUS": np.array([950_000], np.uint64), "Message": ["ArduCopter V4.5.7 (2a3dc4b7)"],
                             "time_s": [0.95]}),
    }
    path = tmp_path_factory.mktemp("fuzz") / "clean.bin"
    write_dataflash(path, frames)
    return path.read_bytes()


@pytest.fixture(scope="module")
def clean_logs(tmp_path_factory):
    return {"dataflash": _synthetic_bin(tmp_path_factory), "text": tiny_text_log(200), "tlog": tiny_tlog(60)}


def _read(path) -> flightlog.FlightLog | FlightLogError:
    try:
        return flightlog.read(path)
    except FlightLogError as exc:  # documented: fine
        return exc


def _variants(fmt: str):
    for kind in kinds_for(fmt):
        for k in range(VARIANTS_PER_KIND[fmt]):
            yield kind, SEED + k


@pytest.mark.parametrize("fmt", ["dataflash", "text", "tlog"])
def test_every_variant_reads_or_raises_a_documented_error(tmp_path, clean_logs, fmt):
    clean = clean_logs[fmt]
    path = tmp_path / f"v.{ {'dataflash': 'bin', 'text': 'log', 'tlog': 'tlog'}[fmt]}"
    undocumented = []
    outcomes = {"log": 0, "error": 0}
    for number, (kind, seed) in enumerate(_variants(fmt)):
        data = variant(clean, kind, seed)
        path.write_bytes(data)
        try:
            result = _read(path)
        except Exception as exc:  # noqa: BLE001 - what this test is looking for
            undocumented.append(f"{kind} seed {seed}: {type(exc).__name__}: {exc}")
            continue
        outcomes["log" if isinstance(result, flightlog.FlightLog) else "error"] += 1
        if isinstance(result, flightlog.FlightLog) and number % 4 == 0:  # deterministic
            again = flightlog.read(path)
            assert again.issues == result.issues, (kind, seed)
            assert set(again.messages) == set(result.messages)
            for name, frame in result.messages.items():
                assert frame.equals(again.messages[name]), (kind, seed, name)
    assert not undocumented, "\n".join(undocumented)
    assert outcomes["log"] > outcomes["error"]  # damage is mostly recovered, not refused


def _record_lengths(data: bytes) -> np.ndarray:
    """Length of each record of a clean log (up to the next record or the end)."""
    offsets, _ = record_index(data)
    return np.diff(np.append(offsets, len(data)))


def test_truncation_recovers_every_intact_record(clean_logs):
    clean = clean_logs["dataflash"]
    offsets, _ = record_index(clean)
    ends = offsets + _record_lengths(clean)
    rng = np.random.default_rng(SEED)
    for cut in rng.integers(200, len(clean), size=25).tolist():
        got = set(record_index(clean[:cut])[0].tolist())
        intact = set(offsets[ends <= cut].tolist())
        assert intact <= got, cut


def test_zeroed_blocks_recover_every_record_whose_fmt_survived(clean_logs):
    clean = clean_logs["dataflash"]
    offsets, types = record_index(clean)
    ends = offsets + _record_lengths(clean)
    fmt_of = {int(clean[o + 3]): (int(o), int(o) + 89) for o in offsets[types == 0x80].tolist()}
    rng = np.random.default_rng(SEED + 1)
    for _ in range(25):
        a = int(rng.integers(0, len(clean) - 100))
        b = min(len(clean), a + int(rng.integers(1, 4097)))
        damaged = clean[:a] + bytes(b - a) + clean[b:]
        got = set(record_index(damaged)[0].tolist())
        outside = (ends <= a) | (offsets >= b)
        survived = np.array([t == 0x80 or (t in fmt_of and (fmt_of[t][1] <= a or fmt_of[t][0] >= b))
                             for t in types.tolist()])
        assert set(offsets[outside & survived].tolist()) <= got, (a, b)


@pytest.mark.parametrize("fmt", ["dataflash", "tlog"])
def test_never_fewer_rows_than_pymavlink(tmp_path, clean_logs, fmt):
    from pymavlink import mavutil
    from pymavlink.DFReader import DFReader_binary

    clean = clean_logs[fmt]
    kinds = ["truncate", "bit_flips", "insert_garbage", "zero_block", "delete_span", "duplicate_span"]
    path = tmp_path / ("v.bin" if fmt == "dataflash" else "v.tlog")
    compared = 0
    for kind in kinds:
        for seed in range(SEED, SEED + 3):
            path.write_bytes(variant(clean, kind, seed))
            theirs: dict[str, int] = {}  # (packets of unknown MAVLink ids are bad_packet issues here)
            try:
                with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                    reader = DFReader_binary(str(path)) if fmt == "dataflash" else mavutil.mavlink_connection(str(path))
                    while (m := reader.recv_msg()) is not None:
                        if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN_"):
                            theirs[m.get_type()] = theirs.get(m.get_type(), 0) + 1
            except Exception:  # noqa: BLE001 - pymavlink gives up on some damage; then nothing to compare
                continue
            ours = _read(path)
            if not isinstance(ours, flightlog.FlightLog):
                assert sum(theirs.values()) == 0, (kind, seed, ours)
                continue
            short = {name: (len(ours.messages.get(name, ())), count) for name, count in theirs.items()
                     if len(ours.messages.get(name, ())) < count}
            assert not short, (kind, seed, short)
            compared += 1
    assert compared >= 10


def test_every_byte_is_a_record_or_a_skipped_span(clean_logs):
    clean = clean_logs["dataflash"]
    checked = 0
    for kind in ("truncate", "bit_flips", "insert_garbage", "zero_block", "ff_block", "delete_span",
                 "duplicate_span", "zero_tail", "prepend_garbage", "splice_header", "fmt_length", "fmt_format"):
        for seed in range(SEED, SEED + 4):
            data = variant(clean, kind, seed)
            try:
                parsed = parse_dataflash(data)
            except FlightLogError:
                continue
            if any("different ways" in i.message for i in parsed.issues):
                continue  # a name with two lengths: rows x one length does not apply
            records = sum(len(frame) * parsed.formats[name].length for name, frame in parsed.messages.items())
            assert records + skipped_bytes(parsed.issues) == len(data), (kind, seed)
            checked += 1
    assert checked >= 30


def test_the_kinds_cover_every_format():
    assert len(KINDS) == 37
    for fmt in ("dataflash", "text", "tlog"):
        assert len(kinds_for(fmt)) >= 16
