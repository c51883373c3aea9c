"""MAVLink tlog reader on synthetic logs built with pymavlink's encoder and our own stamps."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from flightlog.formats import ALWAYS_READ
from flightlog.formats.tlog import parse_tlog, read_tlog
from flightlog.log import ISSUE_BAD_PACKET, ISSUE_CORRUPT, ISSUE_TRUNCATED

m2 = pytest.importorskip("pymavlink.dialects.v20.ardupilotmega")

T0_US = 1_700_000_000_000_000  # receive time of the first packet, µs since the epoch
BOOT_S = 1_700_000_000.0 - 100.0  # the vehicle booted 100 s before the first packet


def _mav(sysid=1, compid=1):
    return m2.MAVLink(None, srcSystem=sysid, srcComponent=compid)


def _entry(stamp_us: int, packet: bytes) -> bytes:
    return struct.pack(">Q", stamp_us) + packet


def _flight(v1: bool = False):
    """(bytes, list of (stamp_us, message)) for a small clean flight."""
    ap = _mav(1, 1)
    gcs = _mav(255, 190)
    entries = []
    for k in range(20):
        boot_ms = 100_000 + 100 * k
        stamp = int(round((BOOT_S + boot_ms / 1e3) * 1e6))
        msgs = [
            (ap, ap.attitude_encode(boot_ms, 0.01 * k, -0.02 * k, 3.0, 0.0, 0.0, 0.0)),
            (ap, ap.heartbeat_encode(2, 3, 209 if k > 5 else 81, 5, 4, 3)),
            (gcs, gcs.heartbeat_encode(6, 8, 0, 0, 0, 3)),
        ]
        if k % 5 == 0:
            msgs.append((ap, ap.statustext_encode(6, f"step {k} ok".encode())))
            msgs.append((ap, ap.param_value_encode(f"RATE_P_{k}".encode(), 0.5 + k, 9, 20, k)))
            msgs.append((ap, ap.gps_status_encode(3, bytes(range(20)), bytes(20), bytes(20), bytes(20), bytes(20))))
            msgs.append((ap, ap.sys_status_encode(1, 2, 3, 400, 12000, -1, 80, 0, 0, 0, 0, 0, 0)))
        for j, (mav, msg) in enumerate(msgs):
            packet = msg.pack(mav, force_mavlink1=v1)
            entries.append((stamp + 1000 * j, packet))
    data = b"".join(_entry(s, p) for s, p in entries)
    return data, entries


def _pymavlink_messages(path):
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path))
    out = []
    try:
        while True:
            m = conn.recv_msg()
            if m is None:
                break
            if m.get_type() != "BAD_DATA":
                out.append(m)
    finally:
        conn.close()
    return out


def _values_equal(want, got):
    if isinstance(got, np.ndarray):
        got = got.tolist()
    if isinstance(want, float) and math.isnan(want):
        return math.isnan(got)
    return want == got


@pytest.mark.parametrize("v1", [False, True], ids=["mavlink2", "mavlink1"])
def test_clean_log_matches_pymavlink(tmp_path, v1):
    data, entries = _flight(v1)
    path = tmp_path / "clean.tlog"
    path.write_bytes(data)
    parsed = read_tlog(path)
    assert parsed.format == "tlog"
    assert parsed.issues == []
    expected = _pymavlink_messages(path)
    assert len(expected) == len(entries)
    by_type: dict[str, list] = {}
    for m in expected:
        by_type.setdefault(m.get_type(), []).append(m)
    assert set(parsed.messages) == set(by_type)
    for name, msgs in by_type.items():
        frame = parsed.messages[name]
        assert len(frame) == len(msgs)
        assert list(frame.columns[: len(m2.mavlink_map[msgs[0].get_msgId()].fieldnames)]) == list(
            m2.mavlink_map[msgs[0].get_msgId()].fieldnames)
        for field in msgs[0]._fieldnames:
            column = frame[field].tolist()
            for k, m in enumerate(msgs):
                assert _values_equal(getattr(m, field), column[k]), (name, field, k)
        np.testing.assert_array_equal(frame["timestamp"], [m._timestamp for m in msgs])
        np.testing.assert_array_equal(frame["sysid"], [m.get_srcSystem() for m in msgs])
        np.testing.assert_array_equal(frame["compid"], [m.get_srcComponent() for m in msgs])
    assert parsed.messages["STATUSTEXT"]["text"].tolist()[1] == "step 5 ok"
    assert parsed.messages["PARAM_VALUE"]["param_id"].tolist()[2] == "RATE_P_10"
    assert parsed.messages["GPS_STATUS"]["satellite_prn"].iloc[0].tolist() == list(range(20))
    assert parsed.formats["ATTITUDE"].units[1] == "rad"
    assert parsed.formats["ATTITUDE"].type_id == 30


def test_mavlink2_truncated_payload_is_zero_padded():
    mav = _mav()
    msg = mav.attitude_encode(5000, 0.25, 0.0, 0.0, 0.0, 0.0, 0.0)
    packet = msg.pack(mav)
    assert packet[1] < 28  # the encoder cut the trailing zero bytes
    parsed = parse_tlog(_entry(T0_US, packet))
    row = parsed.messages["ATTITUDE"].iloc[0]
    assert row["time_boot_ms"] == 5000 and row["roll"] == 0.25
    assert row[["pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"]].tolist() == [0.0] * 5
    # a MAVLink 1 packet from a sender without the extension fields: they read as zero
    from pymavlink.generator.mavcrc import x25crc

    sys_status = mav.sys_status_encode(1, 2, 3, 400, 12000, -1, 80, 0, 0, 0, 0, 0, 0, 7, 8, 9)
    full = sys_status.pack(mav, force_mavlink1=True)
    base = full[6:6 + 31]  # payload without the 12 extension bytes
    head = bytes([0xFE, len(base)]) + full[2:6]
    crc = x25crc(head[1:] + base)
    crc.accumulate(bytes([m2.MAVLink_sys_status_message.crc_extra]))
    packet = head + base + struct.pack("<H", crc.crc)
    frame = parse_tlog(_entry(T0_US, packet)).messages["SYS_STATUS"]
    assert frame["battery_remaining"].tolist() == [80]
    assert frame["load"].tolist() == [400]
    assert frame["onboard_control_sensors_present_extended"].tolist() == [0]
    decoded = m2.MAVLink(None).decode(bytearray(packet))  # pymavlink agrees
    assert decoded.onboard_control_sensors_present_extended == 0 and decoded.battery_remaining == 80


def test_garbage_between_packets_is_skipped_and_reported():
    data, entries = _flight()
    cut = sum(8 + len(p) for _, p in entries[:10])
    junk = bytes([0xFE, 0x09, 0x00]) + bytes(range(7, 90))
    damaged = data[:cut] + junk + data[cut:]
    parsed = parse_tlog(damaged)
    assert sum(len(f) for f in parsed.messages.values()) == len(entries)
    assert [(i.kind, i.offset, i.length) for i in parsed.issues] == [(ISSUE_CORRUPT, cut, len(junk))]
    clean = parse_tlog(data)
    for name, frame in clean.messages.items():
        np.testing.assert_array_equal(frame["timestamp"], parsed.messages[name]["timestamp"])


def test_bad_crc_drops_only_that_packet():
    data, entries = _flight()
    k = 7
    start = sum(8 + len(p) for _, p in entries[:k])
    damaged = bytearray(data)
    damaged[start + 8 + 12] ^= 0x55  # a payload byte of packet k
    parsed = parse_tlog(bytes(damaged))
    assert sum(len(f) for f in parsed.messages.values()) == len(entries) - 1
    assert [(i.kind, i.offset, i.length) for i in parsed.issues] == [
        (ISSUE_BAD_PACKET, start, 8 + len(entries[k][1]))]


def test_truncated_tail():
    data, entries = _flight()
    last = len(data) - (8 + len(entries[-1][1]))
    for cut in (last + 3, last + 8 + 5, len(data) - 1):
        parsed = parse_tlog(data[:cut])
        assert sum(len(f) for f in parsed.messages.values()) == len(entries) - 1
        assert [(i.kind, i.offset, i.length) for i in parsed.issues] == [(ISSUE_TRUNCATED, last, cut - last)]


def test_unknown_message_id_is_reported_and_framing_kept():
    mav = _mav()
    good = mav.attitude_encode(1000, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0).pack(mav)
    payload = b"\x01\x02\x03\x04"
    header = bytes([0xFD, len(payload), 0, 0, 9, 1, 1]) + (60_000).to_bytes(3, "little")
    unknown = header + payload + b"\x00\x00"  # id 60000 is in no dialect: CRC cannot be checked
    data = _entry(T0_US, good) + _entry(T0_US + 10, unknown) + _entry(T0_US + 20, good)
    parsed = parse_tlog(data)
    assert len(parsed.messages["ATTITUDE"]) == 2
    issue = [i for i in parsed.issues if i.kind == ISSUE_BAD_PACKET]
    assert len(issue) == 1 and "60000" in issue[0].message and issue[0].offset == 8 + len(good)


def test_messages_filter_keeps_metadata():
    data, _ = _flight()
    parsed = parse_tlog(data, messages={"ATTITUDE"})
    assert set(parsed.messages) == {"ATTITUDE", "HEARTBEAT", "STATUSTEXT", "PARAM_VALUE"}
    assert {"HEARTBEAT", "STATUSTEXT", "PARAM_VALUE"} <= ALWAYS_READ["tlog"]
    assert set(parse_tlog(data).messages) >= {"GPS_STATUS", "SYS_STATUS"}


def test_time_s_from_time_boot_ms_or_mapped_receive_time():
    data, _ = _flight()
    parsed = parse_tlog(data)
    att = parsed.messages["ATTITUDE"]
    np.testing.assert_array_equal(att["time_s"], att["time_boot_ms"] / 1e3)
    # ATTITUDE is the first packet at each step: stamp - boot time is exactly BOOT_S (to µs)
    hb = parsed.messages["HEARTBEAT"]
    offset = float(np.median(att["timestamp"] - att["time_boot_ms"] / 1e3))
    np.testing.assert_allclose(offset, BOOT_S, atol=1e-6)
    np.testing.assert_allclose(hb["time_s"], hb["timestamp"] - offset, rtol=0, atol=1e-9)
    # the vehicle heartbeat comes 1 ms after the ATTITUDE of the same step
    vehicle = hb[hb["sysid"] == 1]
    np.testing.assert_allclose(vehicle["time_s"], att["time_s"].to_numpy() + 0.001, atol=1e-6)
    # the GCS (sysid 255) has no boot clock: it is mapped onto the only vehicle's
    gcs = hb[hb["sysid"] == 255]
    np.testing.assert_allclose(gcs["time_s"], att["time_s"].to_numpy() + 0.002, atol=1e-6)
    assert hb["time_s"].dtype == np.float64


def test_no_autopilot_clock_gives_nan_time():
    gcs = _mav(255, 190)
    data = b"".join(_entry(T0_US + k, gcs.heartbeat_encode(6, 8, 0, 0, 0, 3).pack(gcs)) for k in range(3))
    parsed = parse_tlog(data)
    assert parsed.messages["HEARTBEAT"]["time_s"].isna().all()
    assert any(i.kind == "time" for i in parsed.issues)


def test_empty_and_garbage_never_raise():
    assert parse_tlog(b"").messages == {}
    rng = np.random.default_rng(1)
    noise = rng.integers(0, 256, 20_000, dtype=np.uint8).tobytes()
    parsed = parse_tlog(noise)
    assert sum(len(f) for f in parsed.messages.values()) == 0
    assert sum(i.length for i in parsed.issues if i.kind in (ISSUE_CORRUPT, ISSUE_BAD_PACKET, ISSUE_TRUNCATED)) == len(
        noise)
    data, entries = _flight()
    parsed = parse_tlog(noise[:999] + data)
    assert sum(len(f) for f in parsed.messages.values()) == len(entries)


def test_random_damage_loses_at_most_the_damaged_packets():
    data, entries = _flight()
    rng = np.random.default_rng(7)
    for _ in range(40):
        damaged = bytearray(data)
        flips = int(rng.integers(1, 6))
        for pos in rng.integers(0, len(data), flips).tolist():
            damaged[pos] ^= int(rng.integers(1, 256))
        cut = int(rng.integers(len(data) - 200, len(data) + 1))
        parsed = parse_tlog(bytes(damaged[:cut]))
        kept = sum(len(f) for f in parsed.messages.values())
        # each flipped byte spoils at most one entry; the cut at most one more
        assert len(entries) - flips - 1 - (len(data) - cut) // 16 <= kept <= len(entries)
        damage = [i for i in parsed.issues if i.kind in (ISSUE_CORRUPT, ISSUE_BAD_PACKET, ISSUE_TRUNCATED)]
        assert kept == len(entries) or damage


def test_reboot_gives_each_boot_its_own_offset():
    ap = _mav(1, 1)
    entries = []
    for k in range(10):  # first boot: booted at BOOT_S
        boot_ms = 50_000 + 200 * k
        stamp = int(round((BOOT_S + boot_ms / 1e3) * 1e6))
        entries.append((stamp, ap.attitude_encode(boot_ms, 0, 0, 0, 0, 0, 0).pack(ap)))
        entries.append((stamp + 500, ap.heartbeat_encode(2, 3, 81, 5, 4, 3).pack(ap)))
    second_boot_s = BOOT_S + 300.0
    for k in range(10):  # rebooted: time_boot_ms starts again
        boot_ms = 2_000 + 200 * k
        stamp = int(round((second_boot_s + boot_ms / 1e3) * 1e6))
        entries.append((stamp, ap.attitude_encode(boot_ms, 0, 0, 0, 0, 0, 0).pack(ap)))
        entries.append((stamp + 500, ap.heartbeat_encode(2, 3, 81, 5, 4, 3).pack(ap)))
    parsed = parse_tlog(b"".join(_entry(s, p) for s, p in entries))
    hb = parsed.messages["HEARTBEAT"]["time_s"].to_numpy()
    expected = np.concatenate((50.0 + 0.2 * np.arange(10), 2.0 + 0.2 * np.arange(10))) + 0.0005
    np.testing.assert_allclose(hb, expected, atol=1e-6)
    assert any(i.kind == "time" and "rebooted 1 time" in i.message for i in parsed.issues)


def test_signed_mavlink2_packets(tmp_path):
    mav = _mav()
    mav.signing.secret_key = bytes(range(32))
    mav.signing.sign_outgoing = True
    mav.signing.link_id = 1
    mav.signing.timestamp = 1234
    packets = [mav.attitude_encode(1000 + k, 0.5, 0.25, 0.0, 0.0, 0.0, 0.1).pack(mav) for k in range(3)]
    assert all(p[2] & 0x01 for p in packets)  # incompat flag: signed (13 more bytes)
    data = b"".join(_entry(T0_US + 1000 * k, p) for k, p in enumerate(packets))
    path = tmp_path / "signed.tlog"
    path.write_bytes(data)
    parsed = read_tlog(path)
    assert parsed.issues == []
    assert parsed.messages["ATTITUDE"]["time_boot_ms"].tolist() == [1000, 1001, 1002]
    assert [m.time_boot_ms for m in _pymavlink_messages(path)] == [1000, 1001, 1002]


def test_wild_stamp_does_not_break_later_resync():
    data, entries = _flight()
    damaged = bytearray(data)
    k = 30
    start = sum(8 + len(p) for _, p in entries[:k])
    previous = start - (8 + len(entries[k - 1][1]))
    damaged[previous] ^= 0x40  # that stamp jumps ~146 years: its packet is still good
    damaged[start + 9] ^= 0xFF  # the next packet's length byte: the walk must resynchronise
    parsed = parse_tlog(bytes(damaged))
    assert sum(len(f) for f in parsed.messages.values()) == len(entries) - 1
    assert [i.offset for i in parsed.issues if i.kind in (ISSUE_CORRUPT, ISSUE_BAD_PACKET)] == [start]
