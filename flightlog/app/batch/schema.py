"""The result database's schema: DDL per version, migrations, and the version check.

The current version is described in :mod:`flightlog.app.batch.store`; version 2 added the log's
``replicate`` and the run dimensions ``tuning`` and ``robustness`` (a log may then hold several
runs of one controller: one per tuning and plant variant); version 3 the replay fields of
``flightlog.replay/2`` in rows of their own (:mod:`flightlog.app.batch.replayrows`): the run's
``role`` and ``vehicle_source``, per flight and axis the ``fidelity`` (rmse, baseline_rmse, ratio,
tracking_rmse, n, the tracking spread) and the identified ``vehicle_estimates``, filled from the
stored documents of the runs already there. A migration ``MIGRATIONS[v]`` brings a
database from version ``v - 1`` to ``v`` inside the caller's transaction; :func:`migrate` applies
the missing ones in order and refuses a database whose version is newer than this code knows.
"""

from __future__ import annotations

import json
import sqlite3
from typing import Callable

from flightlog.app.batch.replayrows import insert_rows
from flightlog.errors import StoreError, StoreVersionError

SCHEMA_VERSION = 3


_SCHEMA_V1 = """
CREATE TABLE logs (
    id INTEGER PRIMARY KEY,
    sha256 TEXT NOT NULL,
    tool_version TEXT NOT NULL,
    path TEXT NOT NULL,
    name TEXT NOT NULL,
    directory TEXT NOT NULL,
    format TEXT,
    size_bytes INTEGER,
    vehicle TEXT,
    firmware TEXT,
    firmware_version TEXT,
    param_hash TEXT,
    gains_hash TEXT,
    gains_json TEXT,
    label TEXT,
    n_flights INTEGER NOT NULL DEFAULT 0,
    issues_json TEXT,
    report_path TEXT,
    evaluated_at TEXT NOT NULL,
    elapsed_s REAL,
    UNIQUE (sha256, tool_version)
);
CREATE TABLE params (
    log_id INTEGER NOT NULL REFERENCES logs(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    value REAL,
    PRIMARY KEY (log_id, name)
) WITHOUT ROWID;
CREATE TABLE runs (
    id INTEGER PRIMARY KEY,
    log_id INTEGER NOT NULL REFERENCES logs(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    gains_json TEXT,
    fidelity_json TEXT,
    document_json TEXT NOT NULL,
    UNIQUE (log_id, name)
);
CREATE TABLE metrics (
    id INTEGER PRIMARY KEY,
    run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    flight_index INTEGER NOT NULL,
    flight_start_s REAL,
    flight_end_s REAL,
    phase TEXT NOT NULL,
    phase_start_s REAL,
    phase_end_s REAL,
    phase_source TEXT,
    axis TEXT NOT NULL,
    quantity TEXT NOT NULL,
    unit TEXT,
    desired TEXT,
    actual TEXT,
    scale REAL,
    n INTEGER,
    coverage REAL,
    excluded TEXT,
    mean_abs_error REAL,
    std_error REAL,
    percent_of_mean_actual REAL,
    bias REAL,
    rmse REAL,
    max_abs_error REAL,
    p95_abs_error REAL
);
CREATE INDEX metrics_run ON metrics(run_id);
CREATE TABLE failures (
    id INTEGER PRIMARY KEY,
    path TEXT NOT NULL,
    run TEXT NOT NULL DEFAULT '',
    sha256 TEXT,
    tool_version TEXT NOT NULL,
    label TEXT,
    error_type TEXT NOT NULL,
    error TEXT NOT NULL,
    detail TEXT,
    failed_at TEXT NOT NULL,
    UNIQUE (path, tool_version, run)
);
CREATE VIEW metric_rows AS
    SELECT l.id AS log_id, l.sha256, l.path, l.name AS log_name, l.directory, l.format,
           l.vehicle, l.firmware, l.firmware_version, l.param_hash, l.gains_hash, l.label,
           l.tool_version, l.report_path, r.id AS run_id, r.name AS run, r.gains_json,
           m.flight_index, m.flight_start_s, m.flight_end_s, m.phase, m.phase_start_s,
           m.phase_end_s, m.phase_source, m.axis, m.quantity, m.unit, m.desired, m.actual,
           m.scale, m.n, m.coverage, m.excluded, m.mean_abs_error, m.std_error,
           m.percent_of_mean_actual, m.bias, m.rmse, m.max_abs_error, m.p95_abs_error
    FROM metrics m JOIN runs r ON r.id = m.run_id JOIN logs l ON l.id = r.log_id;
"""

_RUNS_V2 = """
CREATE TABLE runs_v2 (
    id INTEGER PRIMARY KEY,
    log_id INTEGER NOT NULL REFERENCES logs(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    tuning TEXT NOT NULL DEFAULT '',
    robustness TEXT NOT NULL DEFAULT '',
    gains_json TEXT,
    fidelity_json TEXT,
    document_json TEXT NOT NULL,
    UNIQUE (log_id, name, tuning, robustness)
);
INSERT INTO runs_v2 (id, log_id, name, gains_json, fidelity_json, document_json)
    SELECT id, log_id, name, gains_json, fidelity_json, document_json FROM runs;
DROP VIEW metric_rows;
DROP TABLE runs;
ALTER TABLE runs_v2 RENAME TO runs;
ALTER TABLE logs ADD COLUMN replicate TEXT;
CREATE VIEW metric_rows AS
    SELECT l.id AS log_id, l.sha256, l.path, l.name AS log_name, l.directory, l.format,
           l.vehicle, l.firmware, l.firmware_version, l.param_hash, l.gains_hash, l.label,
           l.replicate, l.tool_version, l.report_path, r.id AS run_id, r.name AS run,
           r.tuning, r.robustness, r.gains_json,
           m.flight_index, m.flight_start_s, m.flight_end_s, m.phase, m.phase_start_s,
           m.phase_end_s, m.phase_source, m.axis, m.quantity, m.unit, m.desired, m.actual,
           m.scale, m.n, m.coverage, m.excluded, m.mean_abs_error, m.std_error,
           m.percent_of_mean_actual, m.bias, m.rmse, m.max_abs_error, m.p95_abs_error
    FROM metrics m JOIN runs r ON r.id = m.run_id JOIN logs l ON l.id = r.log_id;
"""


def _to_v2(con: sqlite3.Connection) -> None:
    """Rebuild ``runs`` with the tuning / robustness dimensions in its unique key (SQLite cannot
    alter a constraint). Runs with foreign keys off (see :meth:`ResultStore._open`) so dropping
    the old table does not cascade to the metrics; the ids are kept, and checked afterwards."""
    if con.execute("PRAGMA foreign_keys").fetchone()[0]:
        raise StoreError("internal error: the schema migration to version 2 needs foreign keys off")
    _executescript_in_transaction(con, _RUNS_V2)
    broken = con.execute("PRAGMA foreign_key_check").fetchall()
    if broken:
        raise StoreError(f"migration to schema version 2 left {len(broken)} dangling reference(s); nothing was changed")


_REPLAY_V3 = """
ALTER TABLE runs ADD COLUMN role TEXT;
ALTER TABLE runs ADD COLUMN vehicle_source TEXT;
CREATE TABLE fidelity (
    id INTEGER PRIMARY KEY,
    run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    flight_index INTEGER NOT NULL,
    axis TEXT NOT NULL,
    unit TEXT,
    rmse REAL,
    baseline_rmse REAL,
    ratio REAL,
    tracking_rmse REAL,
    n INTEGER,
    spread_low REAL,
    spread_high REAL,
    spread_variants INTEGER NOT NULL DEFAULT 0
);
CREATE INDEX fidelity_run ON fidelity(run_id);
CREATE TABLE vehicle_estimates (
    run_id INTEGER NOT NULL REFERENCES runs(id) ON DELETE CASCADE,
    name TEXT NOT NULL,
    value REAL,
    low REAL,
    high REAL,
    unit TEXT,
    provenance TEXT,
    source TEXT,
    note TEXT,
    PRIMARY KEY (run_id, name)
) WITHOUT ROWID;
CREATE VIEW fidelity_rows AS
    SELECT l.id AS log_id, l.sha256, l.path, l.name AS log_name, l.directory, l.format,
           l.vehicle, l.firmware, l.firmware_version, l.param_hash, l.gains_hash, l.label,
           l.replicate, l.tool_version, l.report_path, r.id AS run_id, r.name AS run, r.role,
           r.tuning, r.robustness, r.gains_json, r.vehicle_source,
           f.flight_index, 'replay' AS phase, f.axis, 'fidelity' AS quantity, f.unit, f.rmse,
           f.baseline_rmse, f.ratio, f.tracking_rmse, f.n, f.spread_low, f.spread_high, f.spread_variants
    FROM fidelity f JOIN runs r ON r.id = f.run_id JOIN logs l ON l.id = r.log_id;
"""


def _to_v3(con: sqlite3.Connection) -> None:
    """Add the replay rows and fill them from every stored run's document (a replay/2 run stored
    under version 2 already holds its per-flight fidelity and spread there; its role and vehicle
    were not stored then and stay NULL / absent)."""
    _executescript_in_transaction(con, _REPLAY_V3)
    for run_id, name, document in con.execute("SELECT id, name, document_json FROM runs").fetchall():
        try:
            doc = json.loads(document)
        except ValueError:
            raise StoreError(f"migration to schema version 3: run {run_id} has an unreadable document; "
                             "nothing was changed") from None
        insert_rows(con, int(run_id), str(name), doc if isinstance(doc, dict) else {})


#: version -> function(connection) bringing the schema from version-1 to version
MIGRATIONS: dict[int, Callable[[sqlite3.Connection], None]] = {
    1: lambda con: _executescript_in_transaction(con, _SCHEMA_V1),
    2: _to_v2,
    3: _to_v3,
}


def _executescript_in_transaction(con: sqlite3.Connection, script: str) -> None:
    # executescript() would COMMIT first; run statement by statement inside our transaction
    for statement in script.split(";"):
        if statement.strip():
            con.execute(statement)


def read_version(con: sqlite3.Connection) -> int:
    """The schema version of the database (0 for an empty one)."""
    has_table = con.execute(
        "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'schema_version'"
    ).fetchone()
    if not has_table:
        if con.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()[0]:
            raise StoreError("database has tables but no schema_version table: not a flightlog result database")
        return 0
    row = con.execute("SELECT MAX(version) FROM schema_version").fetchone()
    return int(row[0] or 0)


def migrate(con: sqlite3.Connection, path: str) -> None:
    """Bring the database on ``con`` (inside a write transaction) to :data:`SCHEMA_VERSION`.

    Raises :class:`StoreVersionError` for a database written by a newer flightlog, without
    touching it, and :class:`StoreError` for a database that is not a result database.
    """
    version = read_version(con)
    if version > SCHEMA_VERSION:
        raise StoreVersionError(
            f"{path}: result database has schema version {version}, written by a newer flightlog; "
            f"this flightlog knows versions up to {SCHEMA_VERSION} (upgrade flightlog or use another --db)"
        )
    if version == SCHEMA_VERSION:
        return
    if version == 0:
        con.execute("CREATE TABLE IF NOT EXISTS schema_version (version INTEGER NOT NULL)")
    for target in range(version + 1, SCHEMA_VERSION + 1):
        MIGRATIONS[target](con)
    con.execute("DELETE FROM schema_version")
    con.execute("INSERT INTO schema_version (version) VALUES (?)", (SCHEMA_VERSION,))
