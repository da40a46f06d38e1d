#!/usr/bin/env python3
"""Writes the MAVLink seed inputs of mavlink_fuzz (committed; rerun only to change them). Frames
are built from the published framing rules (MAVLink 2: magic 0xFD, len, incompat, compat, seq,
sysid, compid, msgid 24-bit LE, payload, CRC-16/MCRF4XX over everything after the magic plus the
message's CRC_EXTRA). The first byte of each seed is the target's option byte (bit 0: accept
unverified signed frames; bits 2-7: chunk size - 1)."""
import pathlib
import struct

here = pathlib.Path(__file__).resolve().parent / "mavlink"


def crc16(data, crc=0xFFFF):
    for b in data:
        tmp = (b ^ crc) & 0xFF
        tmp = (tmp ^ (tmp << 4)) & 0xFF
        crc = ((crc >> 8) ^ (tmp << 8) ^ (tmp << 3) ^ (tmp >> 4)) & 0xFFFF
    return crc


def v2(msgid, extra, payload, seq=0, sysid=1, compid=1, incompat=0, signature=b""):
    payload = payload.rstrip(b"\0") or b"\0"  # MAVLink 2 trims trailing zero bytes
    head = bytes([len(payload), incompat, 0, seq, sysid, compid]) + struct.pack("<I", msgid)[:3]
    c = crc16(bytes([extra]), crc16(head + payload))
    return b"\xfd" + head + payload + struct.pack("<H", c) + signature


def v1(msgid, extra, payload, seq=0, sysid=1, compid=1):
    head = bytes([len(payload), seq, sysid, compid, msgid])
    c = crc16(bytes([extra]), crc16(head + payload))
    return b"\xfe" + head + payload + struct.pack("<H", c)


heartbeat = struct.pack("<IBBBBB", 0, 2, 3, 0x51, 4, 3)  # custom_mode, type, autopilot, base_mode, status, version
attitude = struct.pack("<Iffffff", 1000, 0.1, -0.2, 1.5, 0.0, 0.0, 0.01)
distance = struct.pack("<IHHHBBBB", 2000, 20, 4000, 1234, 0, 1, 25, 255)  # extensions omitted
seeds = {
    "heartbeat_v2": b"\x00" + v2(0, 50, heartbeat),
    "heartbeat_v1": b"\x04" + v1(0, 50, heartbeat),
    "attitude_seq_gap": b"\x08" + v2(30, 39, attitude, seq=5) + v2(30, 39, attitude, seq=9),
    "distance_sensor_truncated": b"\x00" + v2(132, 85, distance),
    "signed_accepted": b"\x01" + v2(0, 50, heartbeat, incompat=1, signature=bytes(range(13))),
    "garbage_between": b"\xfc" + b"\xfd\xfe\x00garbage\xfd" + v2(0, 50, heartbeat, seq=1) + b"\xfe\x09" + v1(0, 50, heartbeat, seq=2),
    "bad_crc_then_good": b"\x00" + v2(0, 50, heartbeat)[:-1] + b"\x00" + v2(0, 50, heartbeat, seq=3),
    "unknown_msgid_cut": b"\x10" + v2(0x123456, 0, b"\x01\x02\x03") + v2(30, 39, attitude)[:20],
}
here.mkdir(exist_ok=True)
for name, data in seeds.items():
    (here / name).write_bytes(data)
print(f"wrote {len(seeds)} seeds to {here}")
