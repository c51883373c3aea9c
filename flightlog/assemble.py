"""Turn a reader's :class:`~flightlog.log.ParsedLog` into a :class:`~flightlog.log.FlightLog`.

The frames are not changed, except that untimed records that restart logging after a logging
gap take the time logging resumed (:mod:`flightlog.timegaps`; each gap is a ``logging_gap``
issue); otherwise this module only derives ArduPilot meaning from them:

* DataFlash ``.bin`` and text ``.log``: PARM (params, param_changes), MODE (modes), EV
  (events; arming from EV 10/11 when there is no ARM), ARM (arming), MSG (texts, firmware),
  VER (firmware, vehicle).
* tlog: PARAM_VALUE, HEARTBEAT (custom_mode -> modes, base_mode bit 128 -> arming, type ->
  vehicle) and STATUSTEXT, all only from the vehicle: the system id with the most
  autopilot heartbeats (component 1, autopilot not MAV_AUTOPILOT_INVALID).

Modes are mode *changes*: a MODE record (or heartbeat) repeating the mode already in force
(ArduPilot writes MODE at log start and at every arming) is dropped. Arming changes likewise
keep only real transitions. Everything is vectorised over the messages' numpy columns
(:class:`~flightlog.table.Table`; no pandas: the DataFrames of ``FlightLog.messages`` are built
only when a user asks for one); the per-record Python objects are built only for the (short)
lists of changes.
"""

from __future__ import annotations

from typing import Iterable, Mapping

import numpy as np

from flightlog import ardupilot
from flightlog.timegaps import TimeGap, find_gaps, resume_untimed
from flightlog.vehicle_rows import (AUTOPILOT_COMPONENT, MAV_AUTOPILOT_INVALID, rows_of_system,
                                    vehicle_system_id)
from flightlog.table import Messages, Table, coerce_float
from flightlog.log import (
    ISSUE_LOGGING_GAP,
    ISSUE_NOTE,
    ArmingChange,
    Event,
    Firmware,
    FlightLog,
    ModeChange,
    ParamChange,
    ParsedLog,
    ParseIssue,
    SourceInfo,
    TextMessage,
)

MAV_MODE_FLAG_SAFETY_ARMED = 128


def assemble(parsed: ParsedLog, source: SourceInfo, *, messages: Iterable[str] | None = None,
             time_range: tuple[float, float] | None = None) -> FlightLog:
    """Build the FlightLog model from parsed frames.

    Parameters
    ----------
    parsed : ParsedLog
        What a reader returned (frames are never modified).
    source : SourceInfo
        The file the frames came from.
    messages : iterable of str, optional
        Only these names are kept in ``FlightLog.messages``; metadata frames are still used
        for params, modes, events, arming, texts, vehicle and firmware. Default: all.
    time_range : (float, float), optional
        ``(start_s, end_s)`` in seconds since boot: frames keep rows with
        ``start_s <= time_s < end_s``; events, texts, param changes and arming/mode changes
        are limited to the window, except that the mode and the arming state in force at
        ``start_s`` (the last change before it) are kept. ``params`` stay the log's final values.

    Returns
    -------
    FlightLog
    """
    frames = Messages.of(parsed.messages)
    issues = list(parsed.issues)
    gaps, interval = find_gaps(frames, parsed.formats, every_record_timed=parsed.format == "tlog")
    moved: dict = {}
    if parsed.format != "tlog":
        frames, moved = resume_untimed(frames, parsed.formats, gaps)
    tables = frames.tables
    for gap in gaps:
        text = gap.message(interval)
        if moved.get(gap):
            text += (f"; {moved[gap]} untimed record(s) written when logging resumed (EV ARMED, MODE) "
                     f"take its time, {gap.end_s:.2f} s")
        issues.append(ParseIssue(ISSUE_LOGGING_GAP, None, 0, text))
    if parsed.format == "tlog":
        meta = _tlog_meta(tables)
    else:
        meta = _dataflash_meta(tables, gaps)
        if meta["firmware"] is None and parsed.preamble:  # a text log's banner before its first FMT
            banner = [TextMessage(time_s=float("nan"), text=line) for line in parsed.preamble]
            meta["firmware"] = _firmware_from_texts(banner)
            if meta["firmware"] is not None and meta["vehicle"] == "unknown":
                meta["vehicle"] = meta["firmware"].vehicle
    if not meta["arming"]:
        issues.append(ParseIssue(ISSUE_NOTE, None, 0,
                                 "no arming records (ARM, EV 10/11 or HEARTBEAT armed bit): "
                                 "flights cannot be told apart by arming"))
    if meta["firmware"] is None:
        issues.append(ParseIssue(ISSUE_NOTE, None, 0,
                                 "no firmware version found (no VER record or version text)"))

    kept = frames if messages is None else frames.select(messages)
    if time_range is not None:
        start_s, end_s = float(time_range[0]), float(time_range[1])
        kept = _rows_in(kept, start_s, end_s)
        meta = _meta_in(meta, start_s, end_s)

    log = FlightLog(
        messages=kept,
        formats=dict(parsed.formats),
        source=source,
        issues=tuple(issues),
        params=meta["params"],
        param_changes=tuple(meta["param_changes"]),
        modes=tuple(meta["modes"]),
        events=tuple(meta["events"]),
        arming=tuple(meta["arming"]),
        texts=tuple(meta["texts"]),
        vehicle=meta["vehicle"],
        firmware=meta["firmware"],
    )
    if messages is None and time_range is None:
        # the log's own logging gaps are these: moving untimed records (resume_untimed) changes
        # no stamp find_gaps counts, so timegaps.logging_gaps(log) need not find them again
        object.__setattr__(log, "_logging_gaps", gaps)
    return log


# --------------------------------------------------------------------------- selection
def _rows_in(messages: Messages, start_s: float, end_s: float) -> Messages:
    """Every message's rows with ``start_s <= time_s < end_s`` (frames: renumbered from 0)."""
    changes = {}
    for name, table in messages.tables.items():
        if "time_s" not in table:
            continue
        t = table["time_s"]
        inside = (t >= start_s) & (t < end_s)
        if not inside.all():
            changes[name] = (table.take(inside), (lambda m: lambda f: f.loc[m].reset_index(drop=True))(inside))
    return messages.replaced(changes) if changes else messages


def _meta_in(meta: dict, start_s: float, end_s: float) -> dict:
    def window(items, keep_state: bool = False):
        inside = [x for x in items if start_s <= x.time_s < end_s]
        if keep_state:
            before = [x for x in items if x.time_s < start_s]
            if before:
                inside.insert(0, before[-1])
        return inside

    out = dict(meta)
    out["modes"] = window(meta["modes"], keep_state=True)
    out["arming"] = [a for a in window(meta["arming"], keep_state=True)
                     if a.time_s >= start_s or a.armed]
    out["events"] = window(meta["events"])
    out["texts"] = window(meta["texts"])
    out["param_changes"] = window(meta["param_changes"])
    return out


def _frame(tables: Mapping[str, Table], name: str, *columns: str) -> Table | None:
    table = tables.get(name)
    if table is None or len(table) == 0 or any(c not in table for c in columns):
        return None
    return table


def _times(table: Table) -> np.ndarray:
    if "time_s" in table:
        return table.numbers("time_s")
    return np.full(len(table), np.nan)


def _numbers(table: Table, column: str) -> np.ndarray:
    """``table[column]`` as float64, NaN where a row holds no finite number.

    A name read with two layouts (logs joined end to end, a redefined FMT) has rows without
    some columns, or with text where a number belongs: those rows carry no value here.
    """
    if column not in table:
        return np.full(len(table), np.nan)
    values = table[column]
    out = values.astype(np.float64) if values.dtype.kind in "iuf" else coerce_float(values)
    return np.where(np.isfinite(out), out, np.nan)


def _factorize(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(codes, distinct values in order of first occurrence) of a column; missing (None, NaN):
    code -1 (as ``pd.factorize``)."""
    index: dict = {}
    get = index.get
    codes = [0] * len(values)
    for i, value in enumerate(values.tolist()):
        code = get(value)
        if code is None:
            if value is None or value != value:  # missing (NaN is never found: it equals nothing)
                code = -1
            else:
                code = index[value] = len(index)
        codes[i] = code
    distinct = np.empty(len(index), dtype=object)
    distinct[:] = list(index)
    return np.array(codes, dtype=np.int64), distinct


def _finite_items(table: Table, row: int) -> dict:
    """Row ``row`` as a dict without missing values (NaN, None)."""
    out = {}
    for column in table.columns:
        value = table[column][row]
        if value is None or (isinstance(value, (float, np.floating)) and not np.isfinite(value)):
            continue
        out[column] = value
    return out


# --------------------------------------------------------------------------- DataFlash / text
def _dataflash_meta(frames: Mapping[str, Table], gaps: tuple[TimeGap, ...] = ()) -> dict:
    texts = _texts(_frame(frames, "MSG", "Message"), "Message", None)
    firmware = _firmware_dataflash(frames, texts)
    vehicle = _vehicle_dataflash(frames, firmware, texts)
    parm = _frame(frames, "PARM", "Name", "Value")
    params, changes = _params(parm, "Name", "Value") if parm is not None else ({}, [])
    return {
        "params": params,
        "param_changes": changes,
        "modes": _modes_dataflash(_frame(frames, "MODE"), vehicle),
        "events": _events(_frame(frames, "EV", "Id")),
        "arming": _arming_dataflash(frames, gaps),
        "texts": texts,
        "vehicle": vehicle,
        "firmware": firmware,
    }


def _firmware_dataflash(frames: Mapping[str, Table], texts: list[TextMessage]) -> Firmware | None:
    ver = _frame(frames, "VER", "Maj", "Min")
    if ver is not None:
        usable = np.flatnonzero(np.isfinite(_numbers(ver, "Maj")) & np.isfinite(_numbers(ver, "Min")))
        if usable.size:
            try:
                firmware = ardupilot.firmware_from_ver(_finite_items(ver, int(usable[0])))
            except (TypeError, ValueError, OverflowError):  # a damaged VER record: use the texts
                firmware = None
            if firmware is not None:
                return firmware
    return _firmware_from_texts(texts)


def _firmware_from_texts(texts: list[TextMessage]) -> Firmware | None:
    for text in texts:
        firmware = ardupilot.parse_firmware(text.text)
        if firmware is not None:
            return firmware
    return None


def _vehicle_dataflash(frames: Mapping[str, Table], firmware: Firmware | None,
                       texts: list[TextMessage]) -> str:
    ver = _frame(frames, "VER", "BU")
    builds = _numbers(ver, "BU") if ver is not None else np.zeros(0)
    builds = builds[np.isfinite(builds)]
    if builds.size:
        vehicle = ardupilot.vehicle_from(build=int(builds[-1]))
        if vehicle != "unknown":
            return vehicle
    if firmware is not None and firmware.vehicle != "unknown":
        return firmware.vehicle
    for text in texts:  # like pymavlink: any MSG naming a vehicle
        vehicle = ardupilot.vehicle_from(text=text.text)
        if vehicle != "unknown":
            return vehicle
    return "unknown"


def _params(frame: Table, name_col: str, value_col: str) -> tuple[dict[str, float], list[ParamChange]]:
    all_codes, distinct = _factorize(frame[name_col])
    valid = all_codes >= 0
    for empty in np.flatnonzero(distinct == "").tolist():
        valid &= all_codes != empty
    codes = all_codes[valid]
    values = _numbers(frame, value_col)[valid]
    times = _times(frame)[valid]
    if codes.size == 0:
        return {}, []
    names = distinct[codes]
    order = np.argsort(codes, kind="stable")  # by name, file order inside
    c, v = codes[order], values[order]
    first = np.r_[True, c[1:] != c[:-1]]
    prev = np.r_[np.nan, v[:-1]]
    same = (v == prev) | (np.isnan(v) & np.isnan(prev))
    change_sorted = first | ~same
    keep = np.zeros(len(order), dtype=bool)
    keep[order] = change_sorted
    old = np.full(len(order), np.nan)
    old[order] = np.where(first, np.nan, prev)
    is_first = np.zeros(len(order), dtype=bool)
    is_first[order] = first
    idx = np.flatnonzero(keep)
    old_or_none = np.where(is_first[idx], None, old[idx].astype(object))
    changes = [ParamChange(time_s=t, name=str(n), old=o, new=x)
               for t, n, o, x in zip(times[idx].tolist(), names[idx].tolist(), old_or_none.tolist(),
                                     values[idx].tolist())]
    last = np.r_[c[1:] != c[:-1], True]
    params = dict(zip(map(str, distinct[c[last]].tolist()), v[last].tolist()))
    return params, changes


def _modes_dataflash(frame: Table | None, vehicle: str) -> list[ModeChange]:
    """Mode changes from MODE rows: ModeNum where the row has it, else Mode (a number, or in text
    logs the mode's name). Rows with neither (another layout of the name) are passed over."""
    if frame is None or not {"ModeNum", "Mode"} & set(frame.columns):
        return []
    times = _times(frame)
    reasons = _numbers(frame, "Rsn") if "Rsn" in frame.columns else None
    mode_nums = _numbers(frame, "ModeNum")
    raw = np.asarray(frame["Mode"], dtype=object) if "Mode" in frame.columns else np.full(len(frame), None)
    modes: list[ModeChange] = []
    for k in range(len(frame)):
        number: int | None
        if np.isfinite(mode_nums[k]):
            number = int(mode_nums[k])
            name = ardupilot.mode_name(vehicle, number)
        elif isinstance(raw[k], str):  # text logs may log the name
            name = raw[k].strip().upper()
            number = ardupilot.mode_number(vehicle, name)
        elif isinstance(raw[k], (int, float, np.integer, np.floating)) and np.isfinite(raw[k]):
            number = int(raw[k]) & 0xFF  # 'M' is read as signed int8
            name = ardupilot.mode_name(vehicle, number)
        else:
            continue
        if modes and modes[-1].name == name and modes[-1].number == number:
            continue
        reason = int(reasons[k]) if reasons is not None and np.isfinite(reasons[k]) else None
        modes.append(ModeChange(time_s=float(times[k]), number=number, name=name, reason=reason,
                                reason_name=ardupilot.mode_reason_name(reason)))
    return modes


def _events(frame: Table | None) -> list[Event]:
    if frame is None:
        return []
    ids = _numbers(frame, "Id")
    times = _times(frame)
    return [Event(time_s=float(t), id=int(i), name=ardupilot.event_name(int(i)))
            for t, i in zip(times, ids) if np.isfinite(i)]


def _arming_dataflash(frames: Mapping[str, Table], gaps: tuple[TimeGap, ...] = ()) -> list[ArmingChange]:
    arm = _frame(frames, "ARM", "ArmState")
    if arm is not None:
        state = _numbers(arm, "ArmState")
        rows = np.isfinite(state)  # rows of another layout of the name carry no state
        if rows.any():
            methods = _numbers(arm, "Method")[rows] if "Method" in arm.columns else None
            return _transitions(_times(arm)[rows], state[rows] != 0, "ARM", methods, gaps=gaps)
    ev = _frame(frames, "EV", "Id")
    if ev is not None:
        ids = _numbers(ev, "Id")
        mask = (ids == ardupilot.EV_ARMED) | (ids == ardupilot.EV_DISARMED)
        if mask.any():
            return _transitions(_times(ev)[mask], ids[mask] == ardupilot.EV_ARMED, "EV", None, gaps=gaps)
    return []


#: an arm record this long after the previous one, with no disarm between, starts a new flight
REARM_MIN_GAP_S = 5.0


def _transitions(times: np.ndarray, armed: np.ndarray, source: str, methods: np.ndarray | None,
                 initial_armed_only: bool = False, gaps: tuple[TimeGap, ...] = ()) -> list[ArmingChange]:
    """ArmingChange for each row whose state differs from the row before it.

    The disarm implied by a re-arm is placed at the start of the logging gap that ends at the
    re-arm, when there is one (logging stopped at the unlogged disarm), else at the re-arm.
    """
    if armed.size == 0:
        return []
    change = np.r_[True, armed[1:] != armed[:-1]]
    # An arm record while already armed means the disarm between was not logged (logging
    # pauses while disarmed): imply a disarm at the re-arm so the two flights stay apart.
    # Duplicates closer than REARM_MIN_GAP_S are one arming logged twice.
    rearm = np.zeros_like(armed)
    if source != "HEARTBEAT" and armed.size > 1:
        armed_times = np.where(armed, times, np.nan)
        last_arm = np.r_[np.nan, _ffill(armed_times)[:-1]]
        rearm[1:] = armed[1:] & armed[:-1] & (times[1:] - last_arm[1:] >= REARM_MIN_GAP_S)
    if initial_armed_only and not armed[0]:
        change[0] = False
    out: list[ArmingChange] = []
    for i in np.flatnonzero(change | rearm):
        method = int(methods[i]) if methods is not None and np.isfinite(methods[i]) else None
        if rearm[i]:
            gap = next((g for g in gaps if g.start_s < times[i] <= g.end_s + 1.0), None)
            implied = gap.start_s if gap is not None else float(times[i])
            out.append(ArmingChange(time_s=implied, armed=False, source=f"{source} (implied by re-arm)"))
        out.append(ArmingChange(time_s=float(times[i]), armed=bool(armed[i]), source=source, method=method))
    return out


def _ffill(values: np.ndarray) -> np.ndarray:
    """Each NaN replaced by the last non-NaN value before it (leading NaNs stay)."""
    at = np.where(np.isnan(values), 0, np.arange(values.size))
    np.maximum.accumulate(at, out=at)
    return values[at]


def _texts(frame: Table | None, column: str, severity_column: str | None) -> list[TextMessage]:
    if frame is None:
        return []
    texts = np.asarray(frame[column], dtype=object)
    times = _times(frame)
    severities = frame[severity_column] if severity_column else None
    out = []
    for k, text in enumerate(texts):
        if not isinstance(text, str):
            continue
        severity = int(severities[k]) if severities is not None else None
        out.append(TextMessage(time_s=float(times[k]), text=text, severity=severity))
    return out


# --------------------------------------------------------------------------- tlog
def _tlog_meta(frames: Mapping[str, Table]) -> dict:
    heartbeat_all = _frame(frames, "HEARTBEAT", "custom_mode", "base_mode")
    sysid = vehicle_system_id(heartbeat_all)
    heartbeat = rows_of_system(heartbeat_all, sysid, AUTOPILOT_COMPONENT)
    if heartbeat is not None and "autopilot" in heartbeat.columns:
        heartbeat = heartbeat.take(heartbeat["autopilot"] != MAV_AUTOPILOT_INVALID)
        heartbeat = heartbeat if len(heartbeat) else None

    status = rows_of_system(_frame(frames, "STATUSTEXT", "text"), sysid, None)
    texts = _statustexts(status)
    firmware = _firmware_from_texts(texts)

    mav_type = None
    if heartbeat is not None and "type" in heartbeat.columns:
        types, counts = np.unique(heartbeat["type"], return_counts=True)
        mav_type = int(types[np.argmax(counts)])
    vehicle = ardupilot.vehicle_from(mav_type=mav_type)
    if vehicle == "unknown" and firmware is not None:
        vehicle = firmware.vehicle

    param_frame = rows_of_system(_frame(frames, "PARAM_VALUE", "param_id", "param_value"), sysid,
                               AUTOPILOT_COMPONENT)
    params, changes = _params(param_frame, "param_id", "param_value") if param_frame is not None else ({}, [])

    modes: list[ModeChange] = []
    arming: list[ArmingChange] = []
    if heartbeat is not None:
        times = _times(heartbeat)
        custom = heartbeat["custom_mode"].astype(np.int64)
        change = np.r_[True, custom[1:] != custom[:-1]]
        modes = [ModeChange(time_s=float(times[i]), number=int(custom[i]),
                            name=ardupilot.mode_name(vehicle, int(custom[i])))
                 for i in np.flatnonzero(change)]
        armed = (heartbeat["base_mode"].astype(np.int64) & MAV_MODE_FLAG_SAFETY_ARMED) != 0
        arming = _transitions(times, armed, "HEARTBEAT", None, initial_armed_only=True)
    return {
        "params": params,
        "param_changes": changes,
        "modes": modes,
        "events": [],
        "arming": arming,
        "texts": texts,
        "vehicle": vehicle,
        "firmware": firmware,
    }


def _statustexts(frame: Table | None) -> list[TextMessage]:
    """STATUSTEXT rows as texts; chunks of one long text (same non-zero ``id``) are joined."""
    texts = _texts(frame, "text", "severity" if frame is not None and "severity" in frame.columns else None)
    if frame is None or "id" not in frame.columns or not np.any(frame["id"] != 0):
        return texts
    ids = [int(i) for i, t in zip(frame["id"], np.asarray(frame["text"], dtype=object))
           if isinstance(t, str)]
    joined: list[tuple[TextMessage, int]] = []
    for text, ident in zip(texts, ids):
        if ident != 0 and joined and joined[-1][1] == ident:
            head = joined[-1][0]
            joined[-1] = (TextMessage(time_s=head.time_s, text=head.text + text.text, severity=head.severity), ident)
        else:
            joined.append((text, ident))
    return [t for t, _ in joined]
