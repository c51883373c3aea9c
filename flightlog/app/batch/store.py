"""The SQLite result store: every read and write, one transaction per log.

Tables (schema version 3; DDL and migrations in :mod:`flightlog.app.batch.schema`)::

    schema_version(version)                       one row
    logs(id, sha256, tool_version, path, name, directory, format, size_bytes, vehicle,
         firmware, firmware_version, param_hash, gains_hash, gains_json, label, n_flights,
         issues_json, report_path, evaluated_at, elapsed_s, replicate)
                                                  UNIQUE(sha256, tool_version); replicate names
                                                  what the log replicates (a simulated mission's
                                                  scenario and seed), NULL for a real log
    params(log_id, name, value)                   the log's final parameter values
    runs(id, log_id, name, tuning, robustness, gains_json, fidelity_json, document_json, role,
         vehicle_source)                          UNIQUE(log_id, name, tuning, robustness);
                                                  tuning / robustness are '' when not stated;
                                                  role: recorded, self_replay, counterfactual,
                                                  still_air (NULL: a replay run stored before
                                                  replay/2 said it)
    fidelity(id, run_id, flight_index, axis, unit, rmse, baseline_rmse, ratio, tracking_rmse, n,
             spread_low, spread_high, spread_variants)
                                                  a replay run's fidelity per flight and axis and
                                                  its tracking spread over the plant's ranges
    vehicle_estimates(run_id, name, value, low, high, unit, provenance, source, note)
                                                  the replay's identified vehicle
    metrics(id, run_id, flight_index, flight_start_s, flight_end_s, phase, phase_start_s,
            phase_end_s, phase_source, axis, quantity, unit, desired, actual, scale, n,
            coverage, excluded, mean_abs_error, std_error, percent_of_mean_actual, bias,
            rmse, max_abs_error, p95_abs_error)
    failures(id, path, run, sha256, tool_version, label, error_type, error, detail, failed_at)
                                                  UNIQUE(path, tool_version, run); run is ''
                                                  when the whole log failed, else the run name
    metric_rows                                   view: metrics joined with run and log
    fidelity_rows                                 view: fidelity joined with run and log

The database runs in WAL mode with a busy timeout, so several processes can write to it at
once; every write is one ``BEGIN IMMEDIATE`` transaction, so a killed run leaves whole logs only.
A database written by a newer flightlog (higher schema version) is refused, never altered.
"""

from __future__ import annotations

import json
import sqlite3
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterable, Mapping

import pandas as pd

from flightlog.app.batch import replayrows
from flightlog.app.batch.results import LogFailure, LogResult, RunResult
from flightlog.app.choices import STATISTICS  # noqa: F401 - re-exported
from flightlog.app.numfmt import finite
from flightlog.jsonout import dumps
from flightlog.app.batch.schema import SCHEMA_VERSION, StoreError, StoreVersionError, migrate, read_version

__all__ = ["ResultStore", "StoreError", "StoreVersionError", "SCHEMA_VERSION", "STATISTICS", "DEFAULT_TIMEOUT_S"]

#: seconds a writer waits for another writer's lock before giving up
DEFAULT_TIMEOUT_S = 60.0


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _text(value: Any) -> str | None:
    if value is None:
        return None
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, default=str)


def _json(value: Any) -> str:
    return dumps(value, indent=None)


def _while_locked(step, timeout_s: float) -> None:
    """Run ``step()``, again after a short pause while another connection holds the lock that
    it needs (``database is locked``), for up to ``timeout_s`` seconds."""
    deadline = time.monotonic() + timeout_s
    pause_s = 0.01
    while True:
        try:
            step()
            return
        except sqlite3.OperationalError as exc:
            if "locked" not in str(exc) or time.monotonic() + pause_s > deadline:
                raise
        time.sleep(pause_s)
        pause_s = min(pause_s * 2, 0.5)


class ResultStore:
    """Reads and writes one result database. Use as a context manager, or call :meth:`close`.

    Parameters
    ----------
    path : path-like or ":memory:"
        The SQLite file (created with the current schema when missing).
    timeout_s : float
        How long a write waits for another process's lock (SQLite busy timeout).
    """

    def __init__(self, path: str | Path, *, timeout_s: float = DEFAULT_TIMEOUT_S):
        self.path = str(path)
        try:
            self._con = sqlite3.connect(self.path, timeout=timeout_s, isolation_level=None)
            self._con.execute(f"PRAGMA busy_timeout = {int(timeout_s * 1000)}")
            _while_locked(self._open, timeout_s)
        except sqlite3.DatabaseError as exc:
            raise StoreError(f"{self.path}: cannot be used as a result database ({exc})") from exc

    def _open(self) -> None:
        if self.path != ":memory:":
            # switching a new file to WAL needs an exclusive lock that SQLite does not wait
            # for (no busy handler): two batches opening one new database race here
            self._con.execute("PRAGMA journal_mode = WAL")
        self._con.execute("PRAGMA synchronous = NORMAL")
        # foreign keys go on after the migrations: rebuilding a table (schema version 2) with
        # them on would cascade the old table's deletion to the rows that reference it
        self._migrate()
        self._con.execute("PRAGMA foreign_keys = ON")

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        self._con.close()

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    def _transaction(self) -> "_Transaction":
        return _Transaction(self._con)

    # ------------------------------------------------------------------ schema
    @property
    def schema_version(self) -> int:
        return read_version(self._con)

    def _migrate(self) -> None:
        with self._transaction() as con:
            migrate(con, self.path)

    # ------------------------------------------------------------------ writes
    def stored_runs(self, sha256: str, tool_version: str) -> set[str]:
        """Names of the runs already stored for the log with this hash and tool version."""
        rows = self._con.execute(
            "SELECT r.name FROM runs r JOIN logs l ON l.id = r.log_id WHERE l.sha256 = ? AND l.tool_version = ?",
            (sha256, tool_version),
        ).fetchall()
        return {r[0] for r in rows}

    def write_result(self, result: LogResult) -> int:
        """Store one evaluated log and its runs in one transaction; returns the log id.

        Runs already stored for the same (sha256, tool version) are left as they are, so two
        writers storing the same log never duplicate rows.
        """
        task = result.task
        path = Path(task.path)
        gains = result.runs[0].gains if result.runs else {}
        n_flights = max((len(run.document.get("flights", ())) for run in result.runs), default=0)
        with self._transaction() as con:
            row = con.execute(
                "SELECT id FROM logs WHERE sha256 = ? AND tool_version = ?", (task.sha256, task.tool_version)
            ).fetchone()
            if row is None:
                cur = con.execute(
                    "INSERT INTO logs (sha256, tool_version, path, name, directory, format, size_bytes, "
                    "vehicle, firmware, firmware_version, param_hash, gains_hash, gains_json, label, "
                    "n_flights, issues_json, report_path, evaluated_at, elapsed_s, replicate) "
                    "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
                    (task.sha256, task.tool_version, str(path), path.name, str(path.parent), result.format,
                     result.size_bytes, result.vehicle, result.firmware, result.firmware_version,
                     result.param_hash, result.gains_hash, _json(gains), task.label, n_flights,
                     _json(list(result.issues)), task.report_path, _now(), result.elapsed_s,
                     result.replicate or None),
                )
                log_id = int(cur.lastrowid)
                con.executemany(
                    "INSERT INTO params (log_id, name, value) VALUES (?,?,?)",
                    [(log_id, name, finite(value)) for name, value in sorted(result.params.items())],
                )
            else:
                log_id = int(row[0])
            have = set(con.execute("SELECT name, tuning, robustness FROM runs WHERE log_id = ?", (log_id,)))
            for run in result.runs:
                if (run.name, run.tuning, run.robustness) not in have:
                    self._insert_run(con, log_id, run)
            stored = {r[0] for r in con.execute("SELECT name FROM runs WHERE log_id = ?", (log_id,))}
            con.execute("DELETE FROM failures WHERE tool_version = ? AND (path = ? OR sha256 = ?) AND run = ''",
                        (task.tool_version, str(path), task.sha256))
            for name in stored:
                con.execute("DELETE FROM failures WHERE tool_version = ? AND (path = ? OR sha256 = ?) AND run = ?",
                            (task.tool_version, str(path), task.sha256, name))
            for run, error_type, error in result.run_failures:
                self._upsert_failure(con, LogFailure(task, error_type, error), run)
        return log_id

    @staticmethod
    def _insert_run(con: sqlite3.Connection, log_id: int, run: RunResult) -> None:
        cur = con.execute(
            "INSERT INTO runs (log_id, name, tuning, robustness, gains_json, fidelity_json, document_json) "
            "VALUES (?,?,?,?,?,?,?)",
            (log_id, run.name, run.tuning, run.robustness, _json(dict(run.gains)),
             None if run.fidelity is None else _json(run.fidelity), _json(run.document)),
        )
        run_id = int(cur.lastrowid)
        con.executemany(
            "INSERT INTO metrics (run_id, flight_index, flight_start_s, flight_end_s, phase, phase_start_s, "
            "phase_end_s, phase_source, axis, quantity, unit, desired, actual, scale, n, coverage, excluded, "
            "mean_abs_error, std_error, percent_of_mean_actual, bias, rmse, max_abs_error, p95_abs_error) "
            "VALUES (?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?,?)",
            list(_metric_tuples(run_id, run.document)),
        )
        replayrows.insert_rows(con, run_id, run.name, run.document)

    def write_failure(self, failure: LogFailure) -> None:
        """Record (or replace) the failure of one path for this tool version."""
        with self._transaction() as con:
            self._upsert_failure(con, failure, "")

    @staticmethod
    def _upsert_failure(con: sqlite3.Connection, failure: LogFailure, run: str) -> None:
        task = failure.task
        con.execute(
            "INSERT INTO failures (path, run, sha256, tool_version, label, error_type, error, detail, failed_at) "
            "VALUES (?,?,?,?,?,?,?,?,?) ON CONFLICT (path, tool_version, run) DO UPDATE SET "
            "sha256 = excluded.sha256, label = excluded.label, error_type = excluded.error_type, "
            "error = excluded.error, detail = excluded.detail, failed_at = excluded.failed_at",
            (task.path, run, task.sha256 or None, task.tool_version, task.label, failure.error_type,
             failure.error, failure.detail, _now()),
        )

    # ------------------------------------------------------------------ reads
    def counts(self) -> dict[str, int]:
        """Row counts of every table."""
        return {
            table: int(self._con.execute(f"SELECT COUNT(*) FROM {table}").fetchone()[0])
            for table in ("logs", "params", "runs", "metrics", "failures")
        }

    def logs(self) -> pd.DataFrame:
        """One row per stored log (without parameters)."""
        return pd.read_sql_query("SELECT * FROM logs ORDER BY path, id", self._con)

    def failures(self) -> pd.DataFrame:
        """One row per failure: path, run ('' = the whole log), error_type, error, detail, failed_at."""
        return pd.read_sql_query("SELECT * FROM failures ORDER BY path, run", self._con)

    def runs(self) -> pd.DataFrame:
        """One row per stored run (without its document)."""
        return pd.read_sql_query(
            "SELECT r.id, r.log_id, l.sha256, l.path, r.name, r.tuning, r.robustness, r.role, r.vehicle_source, "
            "r.gains_json, r.fidelity_json "
            "FROM runs r JOIN logs l ON l.id = r.log_id ORDER BY l.path, r.name", self._con
        )

    def metric_rows(self) -> pd.DataFrame:
        """Every stored metric with its log and run columns (the ``metric_rows`` view)."""
        return pd.read_sql_query(
            "SELECT * FROM metric_rows ORDER BY path, run, tuning, robustness, flight_index, phase, axis, quantity",
            self._con
        )

    def fidelity_rows(self) -> pd.DataFrame:
        """Every stored replay fidelity row (per run, flight and axis) with its log and run columns
        (the ``fidelity_rows`` view: phase ``replay``, quantity ``fidelity``)."""
        return pd.read_sql_query(
            "SELECT * FROM fidelity_rows ORDER BY path, run, tuning, robustness, flight_index, axis", self._con
        )

    def vehicle_estimates(self) -> pd.DataFrame:
        """The identified vehicle of every replay run: one row per estimate with its provenance."""
        return pd.read_sql_query(
            "SELECT l.path, r.name AS run, r.tuning, r.robustness, r.vehicle_source, e.* FROM vehicle_estimates e "
            "JOIN runs r ON r.id = e.run_id JOIN logs l ON l.id = r.log_id ORDER BY l.path, r.name, e.name", self._con
        )

    def params(self, log_ids: Iterable[int] | None = None) -> dict[int, dict[str, float]]:
        """log id -> {parameter name: value}."""
        rows = self._con.execute("SELECT log_id, name, value FROM params").fetchall()
        wanted = None if log_ids is None else {int(i) for i in log_ids}
        out: dict[int, dict[str, float]] = {}
        for log_id, name, value in rows:
            if wanted is None or log_id in wanted:
                out.setdefault(int(log_id), {})[name] = value
        return out

    def integrity_problems(self) -> list[str]:
        """Consistency checks of the stored data; an empty list when everything holds."""
        problems: list[str] = []
        check = self._con.execute("PRAGMA integrity_check").fetchone()[0]
        if check != "ok":
            problems.append(f"sqlite integrity_check: {check}")
        queries = {
            "runs without a log": "SELECT COUNT(*) FROM runs WHERE log_id NOT IN (SELECT id FROM logs)",
            "metrics without a run": "SELECT COUNT(*) FROM metrics WHERE run_id NOT IN (SELECT id FROM runs)",
            "logs without a run": "SELECT COUNT(*) FROM logs WHERE id NOT IN (SELECT log_id FROM runs)",
            "duplicate logs": "SELECT COUNT(*) - COUNT(DISTINCT sha256 || tool_version) FROM logs",
        }
        for what, sql in queries.items():
            n = int(self._con.execute(sql).fetchone()[0])
            if n:
                problems.append(f"{n} {what}")
        for run_id, document in self._con.execute("SELECT id, document_json FROM runs"):
            expected = sum(1 for _ in _metric_tuples(run_id, json.loads(document)))
            stored = int(self._con.execute("SELECT COUNT(*) FROM metrics WHERE run_id = ?", (run_id,)).fetchone()[0])
            if expected != stored:
                problems.append(f"run {run_id}: {stored} metric rows stored, its document has {expected}")
            expected = sum(1 for _ in replayrows.fidelity_tuples(run_id, json.loads(document)))
            stored = int(self._con.execute("SELECT COUNT(*) FROM fidelity WHERE run_id = ?", (run_id,)).fetchone()[0])
            if expected != stored:
                problems.append(f"run {run_id}: {stored} fidelity rows stored, its document has {expected}")
        return problems


def _metric_tuples(run_id: int, document: Mapping[str, Any]) -> Iterable[tuple]:
    for flight in document.get("flights", ()):
        for phase in flight.get("phases", ()):
            for metric in phase.get("metrics", ()):
                yield (
                    run_id, int(flight.get("index", 0)), finite(flight.get("start_s")), finite(flight.get("end_s")),
                    str(phase.get("name")), finite(phase.get("start_s")), finite(phase.get("end_s")),
                    _text(phase.get("source")), str(metric.get("axis")), str(metric.get("quantity", "")),
                    _text(metric.get("unit")), _text(metric.get("desired")), _text(metric.get("actual")),
                    finite(metric.get("scale")), finite(metric.get("n")), finite(metric.get("coverage")),
                    _text(metric.get("excluded")),
                    *(finite(metric.get(name)) for name in STATISTICS),
                )


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on any exception, which propagates)."""

    def __init__(self, con: sqlite3.Connection):
        self._con = con

    def __enter__(self) -> sqlite3.Connection:
        self._con.execute("BEGIN IMMEDIATE")
        return self._con

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self._con.execute("COMMIT")
        else:
            self._con.execute("ROLLBACK")
