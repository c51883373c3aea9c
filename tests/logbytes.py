"""Hand-built log bytes for tests: DataFlash records made with ``struct`` (not by our writer),
text-log lines and tlog entries. Tests import these helpers from here, never from each other."""

from __future__ import annotations

import struct

#: format char -> struct code (little-endian, packed)
STRUCT = {"a": "32h", "b": "b", "B": "B", "g": "e", "h": "h", "H": "H", "i": "i", "I": "I", "f": "f",
          "d": "d", "n": "4s", "N": "16s", "Z": "64s", "c": "h", "C": "H", "e": "i", "E": "I", "L": "i",
          "M": "B", "q": "q", "Q": "Q"}


def struct_of(fmt: str) -> str:
    return "<" + "".join(STRUCT[c] for c in fmt)


def fmt_record(type_id: int, name: str, fmt: str, columns: str, length: int | None = None) -> bytes:
    """An FMT record defining ``type_id``; ``length`` defaults to the one ``fmt`` needs."""
    if length is None:
        length = 3 + struct.calcsize(struct_of(fmt))
    return b"\xa3\x95\x80" + struct.pack("<BB4s16s64s", type_id, length, name.encode(), fmt.encode(),
                                         columns.encode())


def record(type_id: int, fmt: str, *values) -> bytes:
    """One record of ``type_id`` with ``values`` packed as ``fmt`` says (``a``: 32 ints)."""
    flat = []
    for c, v in zip(fmt, values):
        if c == "a":
            flat.extend(v)
        else:
            flat.append(v)
    return bytes((0xA3, 0x95, type_id)) + struct.pack(struct_of(fmt), *flat)


FMT_FMT = fmt_record(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns")


def text_log(lines, delim: str = ", ", newline: str = "\r\n") -> bytes:
    """A text log from lines written with ``", "``; ``delim`` replaces that delimiter."""
    return (newline.join(line.replace(", ", delim) for line in lines) + newline).encode()


def tiny_tlog(n: int = 30, t0_us: int = 1_700_000_000_000_000) -> bytes:
    """A small tlog (HEARTBEAT, ATTITUDE, STATUSTEXT, PARAM_VALUE, GLOBAL_POSITION_INT from the
    vehicle, a GCS heartbeat), encoded with pymavlink; the vehicle booted 100 s before ``t0_us``."""
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    ap = mav2.MAVLink(None, srcSystem=1, srcComponent=1)
    gcs = mav2.MAVLink(None, srcSystem=255, srcComponent=190)
    out = []
    for k in range(n):
        boot_ms = 100_000 + 200 * k
        stamp = t0_us + 200_000 * k
        armed = 209 if 5 <= k < n - 5 else 81
        msgs = [ap.heartbeat_encode(2, 3, armed, 5, 4, 3), ap.attitude_encode(boot_ms, 0.01 * k, -0.02 * k, 1.0, 0, 0, 0),
                ap.global_position_int_encode(boot_ms, 0, 0, 0, 1000 * k, 0, 0, 0, 0), gcs.heartbeat_encode(6, 8, 0, 0, 0, 3)]
        if k % 10 == 0:
            msgs += [ap.statustext_encode(6, b"ArduCopter V4.5.7 (2a3dc4b7)"),
                     ap.param_value_encode(f"ATC_P_{k}".encode(), 0.1 * k, 9, 30, k)]
        for j, msg in enumerate(msgs):
            mav = gcs if msg.get_srcSystem() == 255 else ap
            out.append(struct.pack(">Q", stamp + 1000 * j) + msg.pack(mav))
    return b"".join(out)


TINY_TEXT = [
    "FMT, 128, 89, FMT, BBnNZ, Type,Length,Name,Format,Columns",
    "FMT, 129, 31, PARM, QNf, TimeUS,Name,Value",
    "FMT, 130, 18, ATT, QccCB, TimeUS,Roll,Pitch,Yaw,AEKF",
    "FMT, 131, 14, MODE, QMBB, TimeUS,Mode,ModeNum,Rsn",
    "FMT, 132, 12, EV, QB, TimeUS,Id",
    "FMT, 133, 75, MSG, QZ, TimeUS,Message",
    "MSG, 900000, ArduCopter V4.5.7 (2a3dc4b7)",
    "PARM, 1000000, ATC_RAT_RLL_P, 0.135",
    "MODE, 1000000, STABILIZE, 0, 1",
]


def tiny_text_log(n: int = 40) -> bytes:
    """A small text log: FMT lines, PARM, MSG, MODE, arming EVs and ``n`` ATT lines at 10 Hz."""
    lines = list(TINY_TEXT)
    for k in range(n):
        t = 1_100_000 + 100_000 * k
        if k == 5:
            lines.append(f"EV, {t}, 10")
        if k == n - 5:
            lines.append(f"EV, {t}, 11")
        lines.append(f"ATT, {t}, {0.01 * k:.2f}, {-0.02 * k:.2f}, {(3 * k) % 360:.2f}, 3")
    return text_log(lines)


def x25(data: bytes, extra: int) -> int:
    """MAVLink's x25 CRC of ``data`` then the CRC-extra byte, one byte at a time (the definition)."""
    crc = 0xFFFF
    for byte in bytes(data) + bytes([extra]):
        tmp = (byte ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc
