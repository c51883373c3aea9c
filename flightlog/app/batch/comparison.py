"""From stored results to a comparison document (schema flightlog.compare/2).

The document is the single source of every number shown: ``--json`` prints it, and the
terminal tables (:mod:`flightlog.app.batch.compare_text`) and the HTML page
(:mod:`flightlog.app.batch.compare_html`) are views of it.

Schema 2 (not backward compatible with flightlog.compare/1): values are summarised per replicate
(``n_units`` beside ``n_flights``; medians and their intervals are over replicates, with
``ci_coverage`` / ``ci_note``), each test states its ``design`` (paired / unpaired) and ``test``,
``effect`` is the rank-biserial correlation or Cliff's delta in [-1, 1] (was U / (n m) in [0, 1]),
``u_statistic`` became ``test_statistic``, the Hodges-Lehmann ``difference`` with its interval is
new, ``p_adjusted`` covers the whole family, and ``method`` says all of it. ``excluded_logs``
lists the logs that are in no group, with the reason.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any, Sequence

import pandas as pd

from flightlog.evaluation.compare import Comparison, cell_order, compare_groups
from flightlog.app.batch.grouping import (assign_groups, group_details, group_logs, group_params, replay_gains,
                                          set_names)
from flightlog.app.batch.params import GAIN_PATTERN, VOLATILE_PATTERN
from flightlog.app.batch.results import RECORDED
from flightlog.app.batch.store import STATISTICS, ResultStore
from flightlog.app.choices import FIDELITY_STATISTICS, RATIO_GOAL
from flightlog.errors import UsageError

SCHEMA = "flightlog.compare/2"
#: the replay run that says whether the model explains a flight
SELF_REPLAY = "as_flown"
#: parameter differences shown in tables / HTML before "... and N more" (JSON has them all)
MAX_PARAM_ROWS = 40
#: log names listed in one note before "and N more" (``excluded_logs`` in the JSON has them all)
MAX_NAMED_LOGS = 20


def compare_store(store: ResultStore, *, by: str = "firmware", statistic: str = "mean_abs_error",
                  baseline: str | None = None, alpha: float = 0.05, confidence: float = 0.95,
                  adjustment: str = "holm", axes: Sequence[str] | None = None,
                  phases: Sequence[str] | None = None, runs: Sequence[str] | None = None) -> dict[str, Any]:
    """Group the stored flights ``by`` a key and compare them; returns the comparison document.

    ``statistic`` is a tracking statistic of the stored metrics (:data:`STATISTICS`) or a replay
    fidelity statistic (:data:`~flightlog.app.choices.FIDELITY_STATISTICS`: ``ratio`` per
    replayed flight and axis, phase ``replay``; not paired with the recorded run, which has none).
    ``axes`` / ``phases`` / ``runs`` restrict the comparison to those axes (``roll``, ``alt``,
    ...), phases (``takeoff``, ``flight``, ``land``) and runs (``recorded``, ``hybrid``,
    ``cascade_pid``); the multiple-test adjustment then covers only the cells compared. Raises
    :class:`~flightlog.errors.UsageError` for an unknown statistic, baseline, axis, phase or run,
    or an option out of range.
    """
    fidelity = statistic in FIDELITY_STATISTICS
    if statistic not in STATISTICS and not fidelity:
        raise UsageError(f"--metric must be one of {', '.join(STATISTICS + FIDELITY_STATISTICS)}, not {statistic!r}")
    all_rows = fidelity_metric_rows(store) if fidelity else store.metric_rows()
    rows = all_rows
    for column, wanted, option in (("axis", axes, "--axes"), ("phase", phases, "--phases"), ("run", runs, "--runs")):
        if wanted:
            unknown = sorted(set(wanted) - set(rows[column]))
            if unknown and not rows.empty:
                raise UsageError(f"{option}: no stored metrics for {', '.join(unknown)}; "
                                 f"stored: {', '.join(sorted(set(rows[column])))}")
            rows = rows[rows[column].isin(list(wanted))]
    failures = store.failures().to_dict("records")
    selected = rows
    rows, unpaired = (rows, 0) if fidelity else paired_with_recorded(rows)
    excluded = excluded_logs(store.logs(), all_rows, selected, rows,
                             NO_FIDELITY if fidelity else "flights without a tracking metric (no desired/actual "
                                                          "pair in them)")
    if rows.empty:
        document = _empty_document(by, statistic, store, failures)
        document["excluded_logs"] = excluded
        document["notes"] += excluded_notes(excluded)
        return document
    params_by_log = store.params(rows["log_id"].unique())
    grouped, order = assign_groups(rows, by, set_names(rows, by, params_by_log))
    if baseline is not None and baseline not in order:
        raise UsageError(f"--baseline {baseline!r} is not a group; groups are: {'; '.join(order)}")
    try:
        comparison = compare_groups(grouped, statistic=statistic, baseline=baseline, group_order=order,
                                    alpha=alpha, confidence=confidence, adjustment=adjustment,
                                    group_params=group_params(grouped, params_by_log))
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    document = comparison_document(comparison, by=by, logs=group_logs(grouped), failures=failures,
                                   database=None if store.path == ":memory:" else store.path,
                                   details=group_details(grouped, by))
    document["replay_gains"] = replay_gains(grouped)
    document["excluded_logs"] = excluded
    if unpaired:
        document["notes"].append(f"{unpaired} replay metric(s) without a recorded counterpart (same log, flight, "
                                 "phase and axis) were left out, so every run covers the same flights")
    document["notes"] += excluded_notes(excluded)
    if not fidelity:
        document["notes"] += unsupported_notes(rows, fidelity_metric_rows(store))
    return document


def unsupported_notes(rows: pd.DataFrame, fidelity: pd.DataFrame) -> list[str]:
    """A note on the compared counterfactual metrics (replay runs other than the self-replay)
    whose flight and axis the stored self-replay does not explain (its ratio above
    :data:`~flightlog.app.choices.RATIO_GOAL`, or no ``as_flown`` run stored for the log): they
    describe the controller on the identified plant, not what it would have done on that flight."""
    counter = rows[(rows["run"] != RECORDED) & (rows["run"] != SELF_REPLAY)] if not rows.empty else rows
    if counter.empty:
        return []
    explained: dict[tuple, bool] = {}
    if not fidelity.empty:
        own = fidelity[fidelity["run"] == SELF_REPLAY]
        for key, ratio in zip(zip(own["log_id"], own["flight_index"], own["axis"]), own["ratio"]):
            explained[key] = explained.get(key, True) and bool(pd.notna(ratio) and ratio <= RATIO_GOAL)
    keys = zip(counter["log_id"], counter["flight_index"], counter["axis"])
    unsupported = sum(1 for key in keys if not explained.get(key, False))
    if not unsupported:
        return []
    return [f"{unsupported} of {len(counter)} counterfactual metric(s) ({', '.join(sorted(set(counter['run'])))}) "
            f"are on flights and axes the stored self-replay does not explain (as_flown ratio > {RATIO_GOAL:g}, or no "
            "as_flown run stored: batch --replay as-flown,...): they describe the controller on the identified "
            "plant, not what it would have done on those flights"]


#: why a log is in no group of a fidelity comparison when it has no fidelity row
NO_FIDELITY = ("no replay fidelity stored (replay it: flightlog batch --replay as-flown,...; a log without RATE "
               "outputs has no self-replay)")


def fidelity_metric_rows(store: ResultStore) -> pd.DataFrame:
    """The stored replay fidelity as metric rows (phase ``replay``, quantity ``fidelity``): one per
    run, flight and axis; the ratio is dimensionless (unit ``1``)."""
    rows = store.fidelity_rows()
    return rows.assign(unit="1") if not rows.empty else rows


def paired_with_recorded(rows: pd.DataFrame) -> tuple[pd.DataFrame, int]:
    """Keep a replay run's metric only where the recorded run of the same log has the same
    (flight, phase, axis, quantity); returns (rows, number left out)."""
    if rows.empty or (rows["run"] == RECORDED).all():
        return rows, 0
    keys = ["log_id", "flight_index", "phase", "axis", "quantity"]
    recorded = rows.loc[rows["run"] == RECORDED, keys].drop_duplicates()
    marked = rows.merge(recorded.assign(_has_recorded=True), on=keys, how="left")
    keep = (marked["run"] == RECORDED) | marked["_has_recorded"].fillna(False).astype(bool)
    return rows[keep.to_numpy()].reset_index(drop=True), int((~keep).sum())


def excluded_logs(logs: pd.DataFrame, all_rows: pd.DataFrame, selected: pd.DataFrame,
                  compared: pd.DataFrame,
                  no_metric: str = "flights without a tracking metric (no desired/actual pair in them)") -> list[dict]:
    """The stored logs that are in no group, each with its path, name and the reason
    (``all_rows``: every stored metric; ``selected``: those of the chosen runs, phases and axes;
    ``compared``: those left after keeping replays only where the recorded flight has a metric;
    ``no_metric``: the reason of a log with flights but none of ``all_rows``)."""
    if logs.empty:
        return []

    def ids(frame: pd.DataFrame) -> set:
        return set(frame["log_id"]) if not frame.empty else set()

    with_metrics, in_selection, in_groups = ids(all_rows), ids(selected), ids(compared)
    out = []
    for log in logs.to_dict("records"):
        if log["id"] in in_groups:
            continue
        if not log["n_flights"]:
            reason = "no flight (no armed interval with lift-off)"
        elif log["id"] not in with_metrics:
            reason = no_metric
        elif log["id"] not in in_selection:
            reason = "no metric in the selected runs, phases and axes"
        else:
            reason = "replay metrics only: the recorded flights have no metric for the same phases and axes"
        out.append({"path": log["path"], "name": log["name"], "sha256": log["sha256"], "reason": reason})
    return out


def excluded_notes(excluded: list[dict]) -> list[str]:
    """One note per reason, naming the logs."""
    by_reason: dict[str, list[str]] = {}
    for log in excluded:
        by_reason.setdefault(log["reason"], []).append(log["name"])
    notes = []
    for reason, names in by_reason.items():
        shown = ", ".join(names[:MAX_NAMED_LOGS]) + (f" and {len(names) - MAX_NAMED_LOGS} more"
                                                     if len(names) > MAX_NAMED_LOGS else "")
        notes.append(f"{len(names)} log(s) in no group: {reason}: {shown}")
    return notes


def _empty_document(by: str, statistic: str, store: ResultStore, failures: list) -> dict[str, Any]:
    return {"schema": SCHEMA, "database": None if store.path == ":memory:" else store.path, "by": by,
            "statistic": statistic, "baseline": None, "baseline_rule": None, "method": {}, "groups": [], "tests": [],
            "significant": [], "param_differences": [], "replay_gains": {}, "failures": _failures(failures),
            "excluded_logs": [], "notes": []}


def _failures(records: list[dict]) -> list[dict]:
    return [{"path": f["path"], "run": f.get("run") or None, "error_type": f["error_type"], "error": f["error"]}
            for f in records]


def _metric(c) -> dict[str, Any]:
    d = asdict(c)
    d["min"], d["max"] = d.pop("minimum"), d.pop("maximum")
    d["outliers"], d["unit_values"], d["values"] = list(c.outliers), list(c.unit_values), list(c.values)
    return d


def comparison_document(comparison: Comparison, *, by: str, logs: dict[str, list[dict]],
                        failures: list[dict], database: str | None = None,
                        details: dict[str, list[str]] | None = None) -> dict[str, Any]:
    """The comparison as plain JSON types (schema flightlog.compare/2)."""
    details = details or {}
    groups = [{
        "key": g.key,
        "baseline": g.key == comparison.baseline,
        "n_logs": g.n_logs,
        "n_units": g.n_units,
        "flights": g.n_flights,
        "detail": details.get(g.key, []),
        "logs": logs.get(g.key, []),
        "metrics": [_metric(c) for c in g.cells],
    } for g in comparison.groups]
    tests = [asdict(t) for t in comparison.tests]
    diffs = [{"name": d.name, "values": {key: list(values) for key, values in d.values}}
             for d in comparison.param_differences]
    return {
        "schema": SCHEMA,
        "database": database,
        "by": by,
        "statistic": comparison.statistic,
        "baseline": comparison.baseline,
        "baseline_rule": comparison.baseline_rule,
        "method": dict(comparison.method),
        "groups": groups,
        "tests": tests,
        "significant": [t for t in tests if t["significant"]],
        "param_differences": diffs,
        "failures": _failures(failures),
        "excluded_logs": [],
        "notes": list(comparison.notes),
    }


def cells_of(document: dict) -> list[tuple[str, str, str, str]]:
    """(phase, axis, quantity, unit) of every compared cell, in the document's order."""
    seen: dict[tuple[str, str, str], str] = {}
    for metric in [m for g in document["groups"] for m in g["metrics"]]:
        seen.setdefault((metric["phase"], metric["axis"], metric["quantity"]), metric["unit"])
    return [(*cell, seen[cell]) for cell in sorted(seen, key=cell_order)]


def gains_first(diffs: list[dict]) -> list[dict]:
    """Controller gains (and replay-run gains ``run.name``) first, then the other tuning
    parameters, then the volatile ones (statistics, calibration), each by name."""
    def rank(d: dict) -> tuple:
        name = d["name"]
        gain = "." in name or bool(GAIN_PATTERN.match(name))
        return (0 if gain else 2 if VOLATILE_PATTERN.search(name) else 1, name)

    return sorted(diffs, key=rank)


def shown_param_differences(diffs: list[dict]) -> list[dict]:
    """The parameter differences worth showing to people: values that really differ between
    groups (not only present in some), no statistics or calibration values, gains first,
    at most MAX_PARAM_ROWS."""
    def values_differ(d: dict) -> bool:
        found = {v for values in d["values"].values() for v in values if v is not None}
        return len(found) > 1

    shown = [d for d in gains_first(diffs) if not VOLATILE_PATTERN.search(d["name"]) and values_differ(d)]
    return shown[:MAX_PARAM_ROWS]
