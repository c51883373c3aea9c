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
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Mapping

import numpy as np
import pandas as pd

if TYPE_CHECKING:  # pragma: no cover
    from flightlog.log import FlightLog

MAV_AUTOPILOT_INVALID = 8
AUTOPILOT_COMPONENT = 1
GCS_SYSTEM_ID = 255
MAV_MODE_FLAG_SAFETY_ARMED = 128
#: a backward step of the vehicle's heartbeat time larger than this is a reboot (s)
REBOOT_STEP_S = 5.0


def vehicle_system_id(heartbeat: pd.DataFrame | None) -> int | None:
    """System id of the vehicle: the one with most autopilot heartbeats (component 1,
    autopilot not INVALID); ``None`` without such heartbeats."""
    if heartbeat is None or not {"sysid", "compid", "autopilot"} <= set(heartbeat.columns):
        return None
    mask = (heartbeat["compid"].to_numpy() == AUTOPILOT_COMPONENT) & \
           (heartbeat["autopilot"].to_numpy() != MAV_AUTOPILOT_INVALID)
    sysids = heartbeat["sysid"].to_numpy()[mask]
    if sysids.size == 0:
        return None
    values, counts = np.unique(sysids, return_counts=True)
    return int(values[np.argmax(counts)])


def rows_of_system(frame: pd.DataFrame | None, sysid: int | None,
                   component: int | None = AUTOPILOT_COMPONENT) -> pd.DataFrame | None:
    """The rows of ``frame`` sent by system ``sysid`` (and ``component`` unless None).

    Frames without a ``sysid`` column (DataFlash, text) and an unknown ``sysid`` return the
    frame unchanged; ``None`` when no row is the vehicle's.
    """
    if frame is None or sysid is None or "sysid" not in frame.columns:
        return frame
    mask = frame["sysid"].to_numpy() == sysid
    if component is not None and "compid" in frame.columns:
        mask &= frame["compid"].to_numpy() == component
    if mask.all():
        return frame
    subset = frame.loc[mask]
    return subset if len(subset) else None


def vehicle_rows(frames: "FlightLog | Mapping[str, pd.DataFrame]", name: str,
                 component: int | None = AUTOPILOT_COMPONENT) -> pd.DataFrame | None:
    """The vehicle's rows of message ``name`` in a log (or a mapping of frames); ``None`` when
    the message is absent or none of its rows are the vehicle's."""
    messages = getattr(frames, "messages", frames)
    frame = messages.get(name)
    if frame is None or "sysid" not in frame.columns:
        return frame
    heartbeat = messages.get("HEARTBEAT")
    sysid = vehicle_system_id(heartbeat)
    if sysid is None:  # no autopilot heartbeat: at least not the ground station's own packets
        keep = frame["sysid"].to_numpy() != GCS_SYSTEM_ID
        if component is not None and "compid" in frame.columns:
            keep &= frame["compid"].to_numpy() == component
        return frame if keep.all() or not keep.any() else frame.loc[keep]
    rows = rows_of_system(frame, sysid, component)
    return _armed_boots_only(rows, rows_of_system(heartbeat, sysid, AUTOPILOT_COMPONENT))


def _boot_starts(heartbeat: pd.DataFrame | None) -> tuple[np.ndarray, np.ndarray]:
    """(receive times at which a new boot starts, armed flag per boot) from the vehicle's heartbeats."""
    if heartbeat is None or not {"time_s", "timestamp", "base_mode"} <= set(heartbeat.columns) or len(heartbeat) < 2:
        return np.empty(0), np.zeros(1, dtype=bool)
    t = heartbeat["time_s"].to_numpy(dtype=np.float64)
    stamp = heartbeat["timestamp"].to_numpy(dtype=np.float64)
    new = np.flatnonzero(np.diff(t) < -REBOOT_STEP_S) + 1
    starts = stamp[new]
    boot = np.searchsorted(starts, stamp, side="right")
    armed = (heartbeat["base_mode"].to_numpy().astype(np.int64) & MAV_MODE_FLAG_SAFETY_ARMED) != 0
    per_boot = np.zeros(starts.size + 1, dtype=bool)
    np.logical_or.at(per_boot, boot, armed)
    return starts, per_boot


def _armed_boots_only(frame: pd.DataFrame | None, heartbeat: pd.DataFrame | None) -> pd.DataFrame | None:
    """Rows of boots in which the vehicle armed (see the module docstring)."""
    if frame is None or "timestamp" not in frame.columns:
        return frame
    starts, armed = _boot_starts(heartbeat)
    if starts.size == 0 or armed.all() or not armed.any():
        return frame
    boot = np.searchsorted(starts, frame["timestamp"].to_numpy(dtype=np.float64), side="right")
    keep = armed[boot]
    if keep.all():
        return frame
    subset = frame.loc[keep]
    return subset if len(subset) else None
