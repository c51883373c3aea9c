"""Every field of every message of every real .bin log equals what pymavlink 2.4.50 gives.

pymavlink is read the way users read it: ``DFReader_binary`` + a ``recv_msg()`` loop and
attribute access per column. Skips when ../shared/real_logs is absent.
"""

from __future__ import annotations

import contextlib
import io
from array import array

import numpy as np
import pytest

from conftest import real_log_paths, REAL_LOGS
from flightlog.formats import ALWAYS_READ
from flightlog.formats.dataflash import read_dataflash

BIN_LOGS = [p for p in real_log_paths() if p.suffix.lower() == ".bin"]


def _pymavlink_rows(path):
    """name -> (column labels, list of value tuples) from pymavlink's sequential walk."""
    from pymavlink.DFReader import DFReader_binary

    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
        reader = DFReader_binary(str(path), zero_time_base=True)
        out: dict[str, tuple[list[str], list[tuple]]] = {}
        while True:
            m = reader.recv_msg()
            if m is None:
                break
            name = m.get_type()
            cols = m._fieldnames
            entry = out.get(name)
            if entry is None:
                entry = out[name] = (list(cols), [])
            assert list(cols) == entry[0], f"{name} redefined inside {path.name}"
            entry[1].append(tuple(getattr(m, c) for c in cols))
        reader.close()
    return out


def _assert_column_equal(name, col, ours, theirs):
    sample = theirs[0]
    where = f"{name}.{col}"
    if isinstance(sample, array):
        got = np.stack(ours.tolist())
        want = np.array([list(v) for v in theirs], dtype=np.int16)
        assert got.dtype == np.int16 and np.array_equal(got, want), where
    elif isinstance(sample, (str, bytes)):
        got = ours.tolist()
        assert all(type(v) is type(sample) for v in got), where
        if got != list(theirs):
            bad = next(i for i, (a, b) in enumerate(zip(got, theirs)) if a != b)
            pytest.fail(f"{where} row {bad}: {got[bad]!r} != {theirs[bad]!r}")
    elif isinstance(sample, float):
        values = ours.to_numpy()
        assert values.dtype.kind == "f", f"{where}: {values.dtype} for float values"
        want = np.array(theirs, dtype=np.float64)
        got = values.astype(np.float64)
        same = (got == want) | (np.isnan(got) & np.isnan(want))
        if not same.all():
            bad = int(np.flatnonzero(~same)[0])
            pytest.fail(f"{where} row {bad}: {got[bad]!r} != {want[bad]!r}")
    else:
        values = ours.to_numpy()
        assert values.dtype.kind in "iu", f"{where}: {values.dtype} for int values"
        want = np.array(theirs, dtype=values.dtype)
        assert np.array_equal(values, want), where
        assert values.tolist() == list(theirs), where


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, id=p.name) for p in BIN_LOGS]
    or [pytest.param(None, marks=pytest.mark.skip(reason=f"{REAL_LOGS} not present"))],
)
def test_every_value_matches_pymavlink(path):
    ours = read_dataflash(path)
    theirs = _pymavlink_rows(path)
    ours_names = {k for k, f in ours.messages.items() if len(f)}
    assert ours_names == set(theirs)
    for name, (cols, rows) in theirs.items():
        frame = ours.messages[name]
        assert len(frame) == len(rows), name
        extra = [c for c in frame.columns if c not in set(cols)]
        assert [c for c in frame.columns if c in set(cols)] == cols, name
        # beyond pymavlink's columns only time_s, positional "_k" names for fields pymavlink
        # cannot reach (fewer labels than fields), and FMT's standard "Columns" label
        assert extra[-1] == "time_s", name
        assert all(c.startswith("_") or (name, c) == ("FMT", "Columns") for c in extra[:-1]), (name, extra)
        for k, col in enumerate(cols):
            _assert_column_equal(name, col, frame[col], [r[k] for r in rows])
        if "TimeUS" in frame:
            expect = frame["TimeUS"].to_numpy().astype(np.float64) / 1e6
            assert np.array_equal(frame["time_s"].to_numpy(), expect), name
        assert frame["time_s"].dtype == np.float64
        assert not frame["time_s"].isna().any(), name


@pytest.mark.parametrize(
    "path",
    [pytest.param(p, id=p.name) for p in BIN_LOGS[:1]]
    or [pytest.param(None, marks=pytest.mark.skip(reason=f"{REAL_LOGS} not present"))],
)
def test_message_filter_keeps_metadata_and_same_values(path):
    full = read_dataflash(path)
    some = read_dataflash(path, messages={"ATT"})
    assert set(some.messages) == {"ATT"} | (ALWAYS_READ["dataflash"] & set(full.messages))
    for name, frame in some.messages.items():
        assert name == "ATT" or name in ALWAYS_READ["dataflash"]
        assert frame.equals(full.messages[name]), name
