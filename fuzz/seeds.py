#!/usr/bin/env python3
"""Writes the seed inputs of every fuzz target into fuzz/corpus/<target>/seed-*.

Seeds come from real data: the shared golden files (/work/shared/data/*.bin, or $DRIFT_SHARED_DATA),
the example packets of protocols.md §1.12 and §2.6, frames laid out like the ones drift-hw's
tests build, and example car config TOML (config/*.toml and hand-written [car] tables). Run from anywhere: `python3 fuzz/seeds.py`.
"""

import os
import struct
from pathlib import Path

FUZZ = Path(__file__).resolve().parent
SHARED = Path(os.environ.get("DRIFT_SHARED_DATA", FUZZ.parent.parent / "shared" / "data"))


def crc16(data: bytes) -> int:
    crc = 0
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def vesc_frame(payload: bytes, long: bool = False) -> bytes:
    n = len(payload)
    head = bytes([3]) + struct.pack(">H", n) if long or n > 255 else bytes([2, n])
    return head + payload + struct.pack(">H", crc16(payload)) + b"\x03"


def hexb(s: str) -> bytes:
    return bytes.fromhex(s.replace("|", " "))


# protocols.md §1.12: (payload, full frame).
VESC_EXAMPLES = [
    ("00", "02 01 00 00 00 03"),
    ("04", "02 01 04 40 84 03"),
    ("1E", "02 01 1E F3 FF 03"),
    ("08 00 00 27 10", "02 05 08 00 00 27 10 8F 6D 03"),
    ("08 FF FF ED FA", "02 05 08 FF FF ED FA AE 56 03"),
    ("0C 02 12", "02 03 0C 02 12 21 70 03"),
    ("0C 01 F4", "02 03 0C 01 F4 E9 CB 03"),
    ("06 00 00 13 88", "02 05 06 00 00 13 88 8B 25 03"),
    ("07 00 00 27 10", "02 05 07 00 00 27 10 EA 94 03"),
    ("05 00 00 27 10", "02 05 05 00 00 27 10 AE 17 03"),
    ("41 FF FF", "02 03 41 FF FF 37 92 03"),
]


def vesc_payloads(getvalues_frame: bytes) -> dict[str, bytes]:
    """Reply payloads (ID first) of every kind Reply::decode knows."""
    current = getvalues_frame[2:-3]  # 74-byte current-firmware GET_VALUES payload
    assert len(current) == 74 and crc16(current) == 0xE83D
    imu_all = bytes([0x41, 0xFF, 0xFF]) + b"".join(
        struct.pack(">f", x) for x in [0.1, -0.2, 1.5, 0.0, 0.0, 1.0, 10.0, -20.0, 90.0,
                                         30.0, 0.5, -40.0, 1.0, 0.0, 0.0, 0.0]
    ) + b"\x07"
    imu_gyro = bytes([0x41, 0x01, 0xC0]) + b"".join(struct.pack(">f", x) for x in [1.0, 2.0, -45.0])
    fw2 = bytes([4]) + bytes(range(1, 56))  # FW 2.x layout: 56 bytes with the ID
    return {
        "values-current": current,
        "values-fw3-base": current[:54],
        "values-fw3-pidpos": current[:58],
        "values-fw2": fw2,
        "fw-version-short": bytes([0, 6, 5]),
        "fw-version-full": bytes([0, 5, 3]) + b"60_MK5\x00" + bytes(range(12)) + bytes([0, 1, 3]),
        "fw-version-2x": bytes([0, 2, 18]),
        "imu-all": imu_all,
        "imu-gyro": imu_gyro,
        "print": b"\x15hello\x00",
        "alive": bytes([0x1E]),
    }


def natnet_build(version: tuple[int, int], bodies, clutter: bool, precision: bool, params: int = 0) -> bytes:
    """NAT_FRAMEOFDATA laid out as drift-hw's tests/natnet.rs `build` does."""
    sized = version >= (4, 1)

    def lst(d: bytearray, count: int, items: bytes) -> None:
        d += struct.pack("<i", count)
        if sized:
            d += struct.pack("<i", len(items))
        d += items

    def body(b) -> bytes:
        i, pos, q, err, par = b
        return struct.pack("<i3f4ffh", i, *pos, *q, err, par)

    f32s = lambda vals: b"".join(struct.pack("<f", v) for v in vals)
    d = bytearray(struct.pack("<i", 1234))
    lst(d, 1, b"car\x00" + struct.pack("<i", 3) + f32s([0.1] * 9)) if clutter else lst(d, 0, b"")
    lst(d, 2, f32s([0.2] * 6)) if clutter else lst(d, 0, b"")
    lst(d, len(bodies), b"".join(body(b) for b in bodies))
    if clutter:
        lst(d, 1, struct.pack("<ii", 9, 1) + body((42, [9.0] * 3, [0, 0, 0, 1], 0.0, 1)))
    else:
        lst(d, 0, b"")
    if sized:
        if clutter:
            a = struct.pack("<iii", 5, 1, 3) + f32s([0.0] * 8) + struct.pack("<hii", 0, 1, 4)
            a += f32s([0.0] * 4) + struct.pack("<h", 0) + f32s([0.0])
            lst(d, 1, a)
        else:
            lst(d, 0, b"")
    if clutter:
        m = b"".join(struct.pack("<i", i) + f32s([0.3] * 4) + struct.pack("<h", 0) + f32s([0.0]) for i in range(3))
        lst(d, 3, m)
    else:
        lst(d, 0, b"")
    for _ in range(2):
        if clutter:
            p = struct.pack("<ii", 11, 2) + (struct.pack("<i", 3) + f32s([1.0] * 3)) * 2
            lst(d, 1, p)
        else:
            lst(d, 0, b"")
    d += struct.pack("<IId", 0, 0, 12.345678) + struct.pack("<QQQ", 1000, 2000, 3000)
    if precision:
        d += struct.pack("<II", 0, 0)
    d += struct.pack("<h", params)
    return struct.pack("<HH", 7, len(d)) + bytes(d)


def natnet_server_info() -> bytes:
    name = b"Motive".ljust(256, b"\x00")
    p = struct.pack("<HH", 1, 279) + name + bytes([3, 1, 0, 0, 4, 1, 0, 0])
    return p + struct.pack("<QHB", 1_000_000_000, 1511, 1) + bytes([239, 255, 42, 99])


def vicon_object(name: bytes, vals) -> bytes:
    return struct.pack("<BH", 0, 72) + name.ljust(24, b"\x00") + struct.pack("<6d", *vals)


CAR_CONFIGS = {
    "default": """pole_pairs = 2
gear_ratio = 12.08
invert_motor = false
max_erpm = 23250.0
steering_gain = -1.2135
steering_offset = 0.5304
servo_min = 0.15
servo_max = 0.85
invert_imu_yaw_rate = false
""",
    "partial": "pole_pairs = 4\ngear_ratio = 10.5\n",
    "inverted": "# upside-down VESC, reversed motor\ninvert_motor = true\ninvert_imu_yaw_rate = true\nsteering_gain = 1.1\n",
    "limits": "max_erpm = 2147483647.0\nservo_min = 0.0\nservo_max = 1.0\nsteering_offset = 1.0\n",
    "unknown-key": "gear = 3.0\n",
    "bad-range": "pole_pairs = 0\nsteering_gain = 0.0\n",
    "inline": "pole_pairs = 7 ; gear_ratio = 1e3\n",
    "floats": "gear_ratio = inf\nmax_erpm = nan\nsteering_gain = -0.0\nservo_min = 1e-320\n",
    "empty": "",
}


def main() -> None:
    getvalues = (SHARED / "getvalues_reply.bin").read_bytes()
    natnet41 = (SHARED / "natnet41_frame.bin").read_bytes()
    seeds: dict[str, dict[str, bytes]] = {t: {} for t in
                                          ["vesc_decoder", "vesc_reply", "natnet_frame", "vicon_packet", "car_config"]}

    # vesc_decoder: byte 0 = number of chunk-length bytes (see drift_hw::fuzzing::vesc_decoder_split).
    dec = seeds["vesc_decoder"]
    frames = [hexb(f) for _, f in VESC_EXAMPLES]
    for (payload, frame), f in zip(VESC_EXAMPLES, frames):
        assert vesc_frame(hexb(payload)) == f, payload
    dec["getvalues-reply"] = b"\x00" + getvalues
    dec["getvalues-reply-chunked"] = bytes([4, 2, 0, 6, 30]) + getvalues
    dec["examples-stream"] = b"\x00" + b"".join(frames)
    dec["examples-with-garbage"] = bytes([3, 0, 4, 9]) + b"\xff\x02".join(frames) + b"\x02\xc8"
    dec["long-300"] = b"\x00" + vesc_frame(bytes([7] * 300))
    dec["long-512"] = bytes([1, 99]) + vesc_frame(bytes([0x55] * 512))
    dec["long-255"] = b"\x00" + vesc_frame(bytes([4] * 255), long=True)
    bad = bytearray(vesc_frame(hexb("08 00 00 27 10")))
    bad[4] ^= 0x40
    dec["bad-crc-then-good"] = b"\x00" + bytes(bad) + frames[1]
    dec["false-start"] = b"\x00" + bytes([2, 200]) + vesc_frame(bytes([0x1E]))
    dec["long-short-length"] = b"\x00" + bytes([3, 0, 10]) + bytes(10) + b"\x00\x00\x03"

    rep = seeds["vesc_reply"]
    rep.update(vesc_payloads(getvalues))
    for payload, _ in VESC_EXAMPLES:
        rep["cmd-" + payload.replace(" ", "")] = hexb(payload)

    nat = seeds["natnet_frame"]
    nat["natnet41-golden"] = natnet41
    golden = [(1, [1.0, 0.25, -2.5], [0.0, 0.0, 0.38268343, 0.9238795], 0.0005, 1),
              (7, [-0.5, 0.1, 0.75], [0.0, 0.70710677, 0.0, 0.70710677], 0.0012, 0)]
    for v in [(3, 0), (3, 1), (4, 0), (4, 1)]:
        for clutter in [False, True]:
            precision = v >= (4, 1)
            tag = f"{v[0]}{v[1]}-{'clutter' if clutter else 'plain'}"
            nat[f"frame{tag}"] = natnet_build(v, golden, clutter, precision, params=3 if clutter else 0)
    nat["frame40-precision"] = natnet_build((4, 0), golden[:1], True, True)
    nat["frame41-nan"] = natnet_build((4, 1), [(3, [float("nan"), 0, 1e38], [0, 0, 0, 0], 0.0, 1)], False, True)
    nat["server-info"] = natnet_server_info()
    nat["server-info-short"] = natnet_server_info()[:268]
    nat["keepalive"] = bytes([10, 0, 0, 0])

    vic = seeds["vicon_packet"]
    # protocols.md §2.6: one object "racecar".
    example = struct.pack("<IB", 987654, 1) + vicon_object(b"racecar", [1234.5, -250.0, 80.25, 0.01, -0.02, 1.5708])
    assert example[:5] == hexb("06 12 0f 00 01") and len(example) == 80
    vic["protocols-example"] = example
    vic["two-objects"] = struct.pack("<IB", 1, 2) + vicon_object(b"car", [0.0] * 6) + vicon_object(
        b"obstacle_with_a_long_nam", [1.0, 2.0, 3.0, 3.14, -3.14, 0.5])
    vic["unknown-item"] = struct.pack("<IB", 2, 2) + struct.pack("<BH", 5, 4) + b"abcd" + vicon_object(b"car", [1.0] * 6)
    vic["padded"] = example + bytes(20)
    vic["nan"] = struct.pack("<IB", 3, 1) + vicon_object(b"car", [float("nan"), float("inf"), 0, 0, 0, 1e308])

    for name, text in CAR_CONFIGS.items():
        seeds["car_config"][name] = text.encode()
    # drift-onboard's example configs (OnboardConfig::from_toml_str).
    for path in sorted((FUZZ.parent / "config").glob("*.toml")):
        seeds["car_config"]["onboard-" + path.stem] = path.read_bytes()

    for target, files in seeds.items():
        out = FUZZ / "corpus" / target
        out.mkdir(parents=True, exist_ok=True)
        for name, data in files.items():
            (out / f"seed-{name}").write_bytes(data)
        print(f"{target}: {len(files)} seeds")


if __name__ == "__main__":
    main()
