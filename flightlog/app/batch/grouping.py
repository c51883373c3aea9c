"""Turn stored metric rows into comparison groups (by firmware, gains, parameters, label,
directory, run, tuning or robustness variant).

Replay runs form their own groups: a log's ``hybrid`` run lands in group ``"<key> / hybrid"``
beside the recorded flights of ``"<key>"``, so recorded vs hybrid vs cascade PID is one
comparison; a run's tuning and robustness variant, when stated, follow its name
(``"<key> / hybrid (matched, mass+20%)"``). ``by="run"`` groups by run alone.

Firmware groups are versions (``"Copter 3.2.1-rc1"``; the firmware strings with their git hashes
are the group's detail); gain and parameter groups are named by the values that differ between
them (:mod:`flightlog.app.batch.group_names`).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Mapping

import pandas as pd

from flightlog.app.batch.discover import report_beside
from flightlog.app.batch.group_names import firmware_group, name_sort_key, names_by_difference
from flightlog.app.batch.params import controller_gains, tuning_params
from flightlog.app.batch.results import RECORDED
from flightlog.app.choices import GROUP_BY  # noqa: F401 - re-exported
from flightlog.errors import UsageError

RUN_ORDER = (RECORDED, "hybrid", "cascade_pid")
#: the tuning a recorded flight states when it flew its own gains
DEFAULT_TUNING = "as_logged"


def _natural_key(text: str) -> tuple:
    """Natural order ("V3.10" after "V3.9")."""
    return tuple((0, int(part)) if part.isdigit() else (1, part) for part in re.split(r"(\d+)", text) if part)


def _text(value: object) -> str:
    return "" if value is None or (isinstance(value, float) and pd.isna(value)) else str(value)


def _base_key(row: Mapping, by: str, names: Mapping[str, str]) -> tuple[str, tuple]:
    """(base group name, sort key) of a row."""
    if by == "firmware":
        return firmware_group(_text(row.get("firmware")), _text(row.get("vehicle")))
    if by in ("gains", "params"):
        digest = _text(row.get("gains_hash" if by == "gains" else "param_hash"))
        name = names.get(digest) or f"{by} {digest or 'unknown'}"
        return name, (0, name_sort_key(name))
    if by == "label":
        label = _text(row.get("label"))
        return (label, (0, _natural_key(label))) if label else ("(no label)", (1,))
    if by == "dir":
        directory = _text(row.get("directory"))
        return directory, (0, _natural_key(directory))
    if by == "run":
        return "", ()
    if by == "tuning":
        tuning = _text(row.get("tuning"))
        if tuning:
            return tuning, (1, tuning)
        return ("as flown", (0,)) if _text(row.get("run")) in ("", RECORDED) else ("tuning not stated", (2,))
    if by == "robustness":
        variant = _text(row.get("robustness"))
        return (variant, (1, variant)) if variant else ("nominal", (0,))
    raise UsageError(f"--by must be one of {', '.join(GROUP_BY)}, not {by!r}")


def _run_part(row: Mapping, by: str) -> str:
    """The run's name with its stated tuning / robustness variant ("" for the recorded flight
    without either, or with only the default tuning ``as_logged``: a simulated flight flown on its
    own gains groups with recorded flights), leaving out the dimension the groups are made by."""
    run = _text(row.get("run")) or RECORDED
    dims = [_text(row.get(d)) for d in ("tuning", "robustness") if d != by]
    dims = [d for d in dims if d and not (run == RECORDED and d == DEFAULT_TUNING)]
    if run == RECORDED and not dims:
        return "" if by != "run" else RECORDED
    return run + (f" ({', '.join(dims)})" if dims else "")


def group_key(row: Mapping, by: str, names: Mapping[str, str] | None = None) -> str:
    """The group a stored metric row belongs to (``names``: hash -> name for gains / params)."""
    base, _ = _base_key(row, by, names or {})
    run = _run_part(row, by)
    if by == "run":
        return run
    return f"{base} / {run}" if run else base


def _run_rank(run: str) -> int:
    return RUN_ORDER.index(run) if run in RUN_ORDER else len(RUN_ORDER)


def set_names(rows: pd.DataFrame, by: str, params_by_log: Mapping[int, Mapping[str, float]]) -> dict[str, str]:
    """hash -> readable name of every gain set (``by="gains"``) or parameter set (``"params"``)
    among ``rows``; other ``by`` need none."""
    if by not in ("gains", "params") or rows.empty:
        return {}
    column = "gains_hash" if by == "gains" else "param_hash"
    select = controller_gains if by == "gains" else tuning_params
    sets: dict[str, dict[str, float]] = {}
    for r in rows[[column, "log_id"]].drop_duplicates(column).to_dict("records"):
        digest = _text(r[column])
        if digest:
            sets[digest] = select(params_by_log.get(int(r["log_id"]), {}))
    return names_by_difference(sets, prefix=by)


def assign_groups(rows: pd.DataFrame, by: str, names: Mapping[str, str] | None = None
                  ) -> tuple[pd.DataFrame, list[str]]:
    """``rows`` with a ``group`` column (and ``log`` = sha256, ``flight`` = flight index,
    ``replicate`` = the stored replicate or the sha256), plus the groups in display order (base
    key in natural / version order, recorded before replay runs)."""
    if by not in GROUP_BY:
        raise UsageError(f"--by must be one of {', '.join(GROUP_BY)}, not {by!r}")
    names = names or {}
    out = rows.copy()
    records = out.to_dict("records")
    out["group"] = [group_key(r, by, names) for r in records]
    out["log"] = out["sha256"]
    out["flight"] = out["flight_index"]
    replicate = out["replicate"] if "replicate" in out.columns else pd.Series("", index=out.index)
    out["replicate"] = [_text(rep) or sha for rep, sha in zip(replicate, out["sha256"])]
    order_keys: dict[str, tuple] = {}
    for r, key in zip(records, out["group"]):
        _, base_order = _base_key(r, by, names)
        run = _text(r.get("run")) or RECORDED
        order_keys.setdefault(key, (base_order, _run_rank(run), run, key))
    order = sorted(order_keys, key=lambda k: order_keys[k])
    return out, order


def group_details(rows: pd.DataFrame, by: str) -> dict[str, list[str]]:
    """group key -> what the group name summarises: the firmware strings (with git hashes) of
    a firmware group, the hash of a gain or parameter group."""
    column = {"firmware": "firmware", "gains": "gains_hash", "params": "param_hash"}.get(by)
    if column is None or rows.empty:
        return {}
    out: dict[str, set[str]] = {}
    for group, value in rows[["group", column]].drop_duplicates().itertuples(index=False):
        text = _text(value)
        if text and text != "unknown":
            out.setdefault(group, set()).add(text if by == "firmware" else f"{by} hash {text}")
    return {group: sorted(values) for group, values in out.items()}


def group_logs(rows: pd.DataFrame) -> dict[str, list[dict]]:
    """group key -> its logs (sha256, path, name, firmware, label, run, replicate, report path)."""
    out: dict[str, list[dict]] = {}
    columns = ["group", "sha256", "path", "log_name", "firmware", "label", "run", "replicate", "report_path"]
    for r in rows[columns].drop_duplicates(["group", "sha256"]).to_dict("records"):
        out.setdefault(r["group"], []).append({
            "sha256": r["sha256"],
            "path": r["path"],
            "name": r["log_name"],
            "firmware": r["firmware"],
            "label": _text(r["label"]) or None,
            "run": r["run"],
            "replicate": None if r["replicate"] == r["sha256"] else r["replicate"],
            "report": find_report(r["path"], r["report_path"]),
        })
    return out


def find_report(path: str, known: object = None) -> str | None:
    """The per-log HTML report: the one recorded at batch time if it still exists, else one
    beside the log (``LOG.html`` or ``LOG.bin.html``)."""
    if isinstance(known, str) and known and Path(known).is_file():
        return known
    return report_beside(path)


def group_params(rows: pd.DataFrame, params_by_log: Mapping[int, Mapping[str, float]]) -> dict[str, list[dict]]:
    """Group key -> the parameter sets of its logs, for the groups of recorded flights (a replay
    run's group flies the same logs; its controller gains are in :func:`replay_gains`)."""
    out: dict[str, list[dict]] = {}
    recorded = rows[rows["run"] == RECORDED]
    for r in recorded[["group", "log_id"]].drop_duplicates().to_dict("records"):
        out.setdefault(r["group"], []).append(dict(params_by_log.get(int(r["log_id"]), {})))
    return out


def replay_gains(rows: pd.DataFrame) -> dict[str, dict[str, list[float]]]:
    """Replay group key -> {gain name: its distinct values over the group's logs}."""
    out: dict[str, dict[str, set]] = {}
    replays = rows[rows["run"] != RECORDED]
    for r in replays[["group", "log_id", "gains_json"]].drop_duplicates(["group", "log_id"]).to_dict("records"):
        gains = json.loads(r["gains_json"]) if isinstance(r["gains_json"], str) else {}
        target = out.setdefault(r["group"], {})
        for name, value in gains.items():
            target.setdefault(name, set()).add(value)
    return {group: {name: sorted(values) for name, values in sorted(gains.items())} for group, gains in out.items()}
