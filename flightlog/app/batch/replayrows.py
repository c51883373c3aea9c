"""The replay fields the store keeps in their own rows (schema version 3): per flight and axis the
fidelity ``{rmse, baseline_rmse, ratio, tracking_rmse, n}`` and the tracking spread over the plant's
uncertainty ranges, the run's role, and the identified vehicle's estimates with provenance.

All of it is read from a stored run's document (the ``flightlog.replay/2`` run: ``flights[]`` with
``fidelity`` and ``spread``, ``role``, ``vehicle``), so new runs and runs stored before version 3
(:mod:`flightlog.app.batch.schema` fills the rows from their documents) get the same rows. A
document without these fields (the recorded run, a ``flightlog.replay/1`` run) gives none.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from flightlog.app.numfmt import finite

#: columns of the ``fidelity`` table after ``run_id``, in insert order
FIDELITY_COLUMNS = ("flight_index", "axis", "unit", "rmse", "baseline_rmse", "ratio", "tracking_rmse", "n",
                    "spread_low", "spread_high", "spread_variants")
#: columns of the ``vehicle_estimates`` table after ``run_id``
ESTIMATE_COLUMNS = ("name", "value", "low", "high", "unit", "provenance", "source", "note")


def _text(value: Any) -> str | None:
    return None if value is None else str(value)


def run_document(document: Mapping[str, Any], run: Mapping[str, Any]) -> dict[str, Any]:
    """The part of a ``flightlog.replay/2`` document (``document``) the store keeps for one of its
    runs (``run``): its flights (with per-flight fidelity, output fidelity and spread), its role,
    the simulated vehicle (identified estimates with provenance), mode and the replay's issues."""
    return {"schema": document.get("schema"), "mode": document.get("mode"), "role": run.get("role"),
            "vehicle": document.get("vehicle"), "flights": list(run.get("flights", ())),
            "issues": list(document.get("issues", ()))}


def role_of(name: str, document: Mapping[str, Any]) -> str | None:
    """``recorded`` for the recorded run, else the replay run's stated role (None: not stated,
    e.g. a run stored before replay/2)."""
    if name == "recorded":
        return "recorded"
    role = document.get("role")
    return str(role) if isinstance(role, str) else None


def vehicle_source(document: Mapping[str, Any]) -> str | None:
    """Where the replay's simulated vehicle came from (``identified``, ``file``, ``log ...``)."""
    vehicle = document.get("vehicle")
    source = vehicle.get("source") if isinstance(vehicle, Mapping) else None
    return str(source) if isinstance(source, str) else None


def fidelity_tuples(run_id: int, document: Mapping[str, Any]) -> Iterable[tuple]:
    """One row per flight and axis with fidelity (:data:`FIDELITY_COLUMNS`)."""
    for flight in document.get("flights", ()):
        fidelity = flight.get("fidelity") or {}
        spread = flight.get("spread") or {}
        if not isinstance(fidelity, Mapping):
            continue
        for axis, v in fidelity.items():
            if not isinstance(v, Mapping):
                continue
            s = spread.get(axis) if isinstance(spread, Mapping) else None
            s = s if isinstance(s, Mapping) else {}
            variants = finite(s.get("variants"))
            yield (run_id, int(flight.get("index", 0)), str(axis), _text(v.get("unit")), finite(v.get("rmse")),
                   finite(v.get("baseline_rmse")), finite(v.get("ratio")), finite(v.get("tracking_rmse")),
                   finite(v.get("n")), finite(s.get("low")) if variants else None,
                   finite(s.get("high")) if variants else None, int(variants or 0))


def estimate_tuples(run_id: int, document: Mapping[str, Any]) -> Iterable[tuple]:
    """One row per identified estimate (:data:`ESTIMATE_COLUMNS`); none for a known vehicle."""
    vehicle = document.get("vehicle")
    identified = vehicle.get("identified") if isinstance(vehicle, Mapping) else None
    estimates = identified.get("estimates") if isinstance(identified, Mapping) else None
    if not isinstance(estimates, Mapping):
        return
    for name, e in estimates.items():
        if isinstance(e, Mapping):
            yield (run_id, str(name), finite(e.get("value")), finite(e.get("low")), finite(e.get("high")),
                   _text(e.get("unit")), _text(e.get("provenance")), _text(e.get("source")), _text(e.get("note")))


def insert_rows(con, run_id: int, name: str, document: Mapping[str, Any]) -> None:
    """Write the run's role, vehicle source, fidelity rows and estimates (the run row exists)."""
    con.execute("UPDATE runs SET role = ?, vehicle_source = ? WHERE id = ?",
                (role_of(name, document), vehicle_source(document), run_id))
    con.executemany(f"INSERT INTO fidelity (run_id, {', '.join(FIDELITY_COLUMNS)}) "
                    f"VALUES ({', '.join('?' * (len(FIDELITY_COLUMNS) + 1))})",
                    list(fidelity_tuples(run_id, document)))
    con.executemany(f"INSERT INTO vehicle_estimates (run_id, {', '.join(ESTIMATE_COLUMNS)}) "
                    f"VALUES ({', '.join('?' * (len(ESTIMATE_COLUMNS) + 1))})",
                    list(estimate_tuples(run_id, document)))
