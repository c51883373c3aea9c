"""The numpy tables of a read log against its DataFrames, and the read path without pandas.

Every message of every real log (and of damaged copies, and of a time-windowed read) has a
:class:`~flightlog.table.Table` whose columns are exactly what ``frame[column].to_numpy()`` of
its DataFrame gives (labels, order, dtype, values); frames are built only when asked for;
``flightlog.read``, ``flightlog info`` and ``flightlog metrics`` load neither pandas nor numba.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flightlog
from flightlog.table import Messages, Table, as_frame_column
from tests.conftest import real_log_paths

REPO = Path(__file__).resolve().parents[1]
LOGS = real_log_paths()
SAMPLE = REPO / "sample_logs" / "sample_copter.bin"


def _same_values(a: np.ndarray, b: np.ndarray) -> bool:
    if a.dtype.kind in "fc" and b.dtype.kind in "fc":
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=True))
    if a.shape != b.shape:
        return False
    for x, y in zip(a.tolist(), b.tolist()):
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        same = x == y
        if not (bool(np.all(same)) if isinstance(same, np.ndarray) else bool(same)):
            return False
    return True


def _assert_tables_are_the_frames(messages, tables) -> None:
    assert list(tables) == list(messages)
    for name in messages:
        table, frame = tables[name], messages[name]
        assert list(table.columns) == list(frame.columns), name
        assert len(table) == len(frame), name
        for column in frame.columns:
            ours, theirs = table[column], frame[column].to_numpy()
            assert ours.dtype == theirs.dtype, (name, column, ours.dtype, theirs.dtype)
            assert _same_values(ours, theirs), (name, column)


@pytest.mark.parametrize("path", LOGS or [pytest.param(None, marks=pytest.mark.skip("no real logs"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_every_table_is_its_frame(path):
    log = flightlog.read(path)
    assert isinstance(log.messages, Messages)
    assert not any(log.messages.built(n) for n in log.messages)  # nothing built by the read itself
    _assert_tables_are_the_frames(log.messages, log.tables)


@pytest.mark.parametrize("path", LOGS[:8] or [pytest.param(None, marks=pytest.mark.skip("no real logs"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_windowed_and_selected_reads_keep_tables_and_frames_together(path):
    full = flightlog.read(path)
    lo, hi = full.time_range_s
    if not math.isfinite(lo):
        pytest.skip("no timed record")
    mid = (lo + hi) / 2
    names = sorted(full.messages)[:5]
    log = flightlog.read(path, messages=names, time_range=(lo, mid))
    _assert_tables_are_the_frames(log.messages, log.tables)
    for name in log.messages:  # the same rows the full read's frame has in the window
        frame = full.messages[name]
        if "time_s" in frame:
            t = frame["time_s"].to_numpy()
            expected = frame.loc[(t >= lo) & (t < mid)].reset_index(drop=True)
            assert log.messages[name].equals(expected), name


def test_as_frame_column_is_what_pandas_gives():
    import pandas as pd

    cases = [np.array(["a", None, "b"], dtype=object), np.array(["a", np.nan], dtype=object),
             np.array([1, 2], dtype=object), np.array([None, None], dtype=object), np.array([], dtype=object),
             np.array(["x", "yz"]), np.array([b"a", b"b"], dtype=object), np.array([1.5, np.nan]),
             np.array([True, False]), np.array(["a", 1], dtype=object)]
    for values in cases:
        theirs = pd.DataFrame({"c": values})["c"].to_numpy()
        ours = as_frame_column(values)
        assert ours.dtype == theirs.dtype and _same_values(ours, theirs), values


def test_a_log_of_dataframes_has_tables_too():
    import pandas as pd

    frame = pd.DataFrame({"TimeUS": np.array([1, 2], dtype=np.uint64), "Roll": [0.5, 1.5], "time_s": [1e-6, 2e-6]})
    log = flightlog.FlightLog(messages={"ATT": frame}, formats={},
                              source=flightlog.log.SourceInfo("x.bin", "dataflash", 0))
    assert isinstance(log.table("ATT"), Table) and log.column("ATT", "Roll").tolist() == [0.5, 1.5]
    assert log.has("ATT", "Roll") and not log.has("ATT", "Pitch") and log.table("GPS") is None
    with pytest.raises(flightlog.MissingMessageError):
        log.column("ATT", "Pitch")


PROBE = """
import contextlib, io, json, sys
{body}
print(json.dumps(sorted(m for m in ("pandas", "numba", "scipy", "matplotlib", "pyarrow", "llvmlite") if m in sys.modules)))
"""


def _loaded_after(body: str) -> list[str]:
    out = subprocess.run([sys.executable, "-c", PROBE.format(body=body)], cwd=str(REPO), capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.skipif(not SAMPLE.exists(), reason="no sample log")
def test_reading_a_dataflash_log_loads_no_pandas_nor_numba():
    assert _loaded_after(f"import flightlog\nlog = flightlog.read({str(SAMPLE)!r})\nlog.tables; log.time_range_s") == []


def _one_of_each_format() -> list[Path]:
    out = [SAMPLE]
    for suffix in (".log", ".tlog"):
        out += [p for p in LOGS if p.suffix.lower() == suffix][:1]
    return out


@pytest.mark.parametrize("path", _one_of_each_format(), ids=lambda p: p.name)
def test_flightlog_info_and_metrics_load_no_pandas_nor_numba(path):
    if not path.exists():
        pytest.skip("no log")
    body = "from flightlog.app.cli import main\n" + "".join(
        f"with contextlib.redirect_stdout(io.StringIO()):\n    main({argv!r})\n"
        for argv in (["info", str(path)], ["info", "--json", str(path)], ["metrics", str(path)]))
    assert _loaded_after(body) == []


@pytest.mark.parametrize("path", LOGS or [pytest.param(None, marks=pytest.mark.skip("no real logs"))],
                         ids=lambda p: getattr(p, "name", "none"))
def test_the_gaps_the_read_found_are_the_logs_own(path):
    # assemble hands its logging gaps to the log: they must be what the log's tables give
    from flightlog.timegaps import find_gaps, logging_gaps

    log = flightlog.read(path)
    fresh = find_gaps(log.tables, log.formats, every_record_timed=log.source.format == "tlog")[0]
    assert logging_gaps(log) == fresh
