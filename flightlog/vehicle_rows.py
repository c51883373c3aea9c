"""The vehicle's own rows in a MAVLink telemetry log: one rule for every stage.

A tlog records every packet the ground station received: the autopilot's, but also the GCS's
own (system id 255), a companion computer's, a gimbal's, and other vehicles'. The vehicle is
the system id with the most autopilot heartbeats (component 1, autopilot not
MAV_AUTOPILOT_INVALID); its data are that system's rows from component 1 (the autopilot),
except where a message comes only from other components of the same system (STATUSTEXT may
come from a companion), for which ``component=None`` keeps every component of the system.

Without any autopilot heartbeat the vehicle's rows are those not sent by system 255 (a ground
station's id) from component 1.

A vehicle that reboots during a tlog restarts its ``time_boot_ms``: ``time_s`` then starts again
and the boots overlap in time. The rows of a boot in which the vehicle never armed (a compass
calibration, a reboot on the bench) are then not the flight data: when at least one boot armed,
only the rows of boots that armed are kept (boots are told apart by the receive time at which
the heartbeat's ``time_s`` jumps back). DataFlash and text logs have no system ids: their frames are
the vehicle's as they are.

Every function takes DataFrames or :class:`~flightlog.table.Table` s alike and returns the same
kind: :func:`vehicle_rows` a log's DataFrame, :func:`vehicle_table` its numpy table.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

import numpy as np

from flightlog.table import Table

if TYPE_CHECKING:  # pragma: no cover
    import pandas as pd

    from flightlog.log import FlightLog

MAV_AUTOPILOT_INVALID = 8
AUTOPILOT_COMPONENT = 1
GCS_SYSTEM_ID = 255
MAV_MODE_FLAG_SAFETY_ARMED = 128
#: a backward step of the vehicle's heartbeat time larger than this is a reboot (s)
REBOOT_STEP_S = 5.0


def _subset(frame, mask: np.ndarray):
    """The rows of a DataFrame (``.loc``, index kept) or a Table where ``mask`` holds."""
    return frame.take(mask) if isinstance(frame, Table) else frame.loc[mask]


def vehicle_system_id(heartbeat) -> int | None:
    """System id of the vehicle: the one with most autopilot heartbeats (component 1,
    autopilot not INVALID); ``None`` without such heartbeats."""
    if heartbeat is None or not {"sysid", "compid", "autopilot"} <= set(heartbeat.columns):
        return None
    mask = (np.asarray(heartbeat["compid"]) == AUTOPILOT_COMPONENT) & \
           (np.asarray(heartbeat["autopilot"]) != MAV_AUTOPILOT_INVALID)
    sysids = np.asarray(heartbeat["sysid"])[mask]
    if sysids.size == 0:
        return None
    values, counts = np.unique(sysids, return_counts=True)
    return int(values[np.argmax(counts)])


def rows_of_system(frame, sysid: int | None, component: int | None = AUTOPILOT_COMPONENT):
    """The rows of ``frame`` sent by system ``sysid`` (and ``component`` unless None).

    Frames without a ``sysid`` column (DataFlash, text) and an unknown ``sysid`` return the
    frame unchanged; ``None`` when no row is the vehicle's.
    """
    if frame is None or sysid is None or "sysid" not in frame.columns:
        return frame
    mask = np.asarray(frame["sysid"]) == sysid
    if component is not None and "compid" in frame.columns:
        mask &= np.asarray(frame["compid"]) == component
    if mask.all():
        return frame
    subset = _subset(frame, mask)
    return subset if len(subset) else None


def vehicle_rows(frames: "FlightLog | Mapping[str, pd.DataFrame]", name: str,
                 component: int | None = AUTOPILOT_COMPONENT) -> "pd.DataFrame | None":
    """The vehicle's rows of message ``name`` in a log (or a mapping of frames or tables);
    ``None`` when the message is absent or none of its rows are the vehicle's."""
    return _vehicle(getattr(frames, "messages", frames), name, component)


def vehicle_table(tables: "FlightLog | Mapping[str, Table]", name: str,
                  component: int | None = AUTOPILOT_COMPONENT) -> Table | None:
    """:func:`vehicle_rows` as a :class:`~flightlog.table.Table` (no pandas): of a log's
    tables, or of a mapping of tables."""
    return _vehicle(getattr(tables, "tables", tables), name, component)


def _vehicle(messages: Mapping, name: str, component: int | None):
    frame = messages.get(name)
    if frame is None or "sysid" not in frame.columns:
        return frame
    heartbeat = messages.get("HEARTBEAT")
    sysid = vehicle_system_id(heartbeat)
    if sysid is None:  # no autopilot heartbeat: at least not the ground station's own packets
        keep = np.asarray(frame["sysid"]) != GCS_SYSTEM_ID
        if component is not None and "compid" in frame.columns:
            keep &= np.asarray(frame["compid"]) == component
        return frame if keep.all() or not keep.any() else _subset(frame, keep)
    rows = rows_of_system(frame, sysid, component)
    return _armed_boots_only(rows, rows_of_system(heartbeat, sysid, AUTOPILOT_COMPONENT))


def _boot_starts(heartbeat) -> tuple[np.ndarray, np.ndarray]:
    """(receive times at which a new boot starts, armed flag per boot) from the vehicle's heartbeats."""
    if heartbeat is None or not {"time_s", "timestamp", "base_mode"} <= set(heartbeat.columns) or len(heartbeat) < 2:
        return np.empty(0), np.zeros(1, dtype=bool)
    t = np.asarray(heartbeat["time_s"], dtype=np.float64)
    stamp = np.asarray(heartbeat["timestamp"], dtype=np.float64)
    new = np.flatnonzero(np.diff(t) < -REBOOT_STEP_S) + 1
    starts = stamp[new]
    boot = np.searchsorted(starts, stamp, side="right")
    armed = (np.asarray(heartbeat["base_mode"]).astype(np.int64) & MAV_MODE_FLAG_SAFETY_ARMED) != 0
    per_boot = np.zeros(starts.size + 1, dtype=bool)
    np.logical_or.at(per_boot, boot, armed)
    return starts, per_boot


def _armed_boots_only(frame, heartbeat):
    """Rows of boots in which the vehicle armed (see the module docstring)."""
    if frame is None or "timestamp" not in frame.columns:
        return frame
    starts, armed = _boot_starts(heartbeat)
    if starts.size == 0 or armed.all() or not armed.any():
        return frame
    boot = np.searchsorted(starts, np.asarray(frame["timestamp"], dtype=np.float64), side="right")
    keep = armed[boot]
    if keep.all():
        return frame
    subset = _subset(frame, keep)
    return subset if len(subset) else None
