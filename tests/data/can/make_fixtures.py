#!/usr/bin/env python3
"""Makes the CAN fixtures next to this script, with a peer implementation.

Writes:
  rig.dbc        the DBC (text format) the Rust tests load
  rig.log        a candump log written by python-can's CanutilsLogWriter,
                 with a few hand-appended lines (garbage, a truncated frame,
                 a too-short frame, a bus-off error frame)
  expected.json  every signal value cantools decodes from each data frame:
                 message, signal, t (float s), t_ns (exact, from the log's
                 text) and value; plus the counts the Rust decoder must find

Requires: pip install python-can cantools  (made with python-can 4.6.1,
cantools 45.1.0). Deterministic: a fixed seed; rerun and commit all three.
"""

import json
import math
import random
from decimal import Decimal
from pathlib import Path

import can
import cantools

HERE = Path(__file__).resolve().parent

# Extended id 0x18FF1010: DBC numbers extended messages with bit 31 set.
FORCE_ID = 0x18FF1010
DBC = f"""VERSION ""


NS_ :
	CM_
	BA_DEF_
	BA_
	BA_DEF_DEF_

BS_:

BU_: RIG LOGGER

BO_ 256 Shaker: 8 RIG
 SG_ Voltage : 0|16@1+ (0.001,-5) [-5|20] "V" LOGGER
 SG_ TopAccel : 23|16@0- (0.01,0) [-200|200] "m/s^2" LOGGER
 SG_ Armed : 39|1@1+ (1,0) [0|1] "" LOGGER
 SG_ Counter : 40|4@1+ (1,0) [0|15] "" LOGGER

BO_ {FORCE_ID | 0x80000000} StrutForce: 8 RIG
 SG_ Force : 0|32@1- (0.001,0) [-5000|5000] "N" LOGGER
 SG_ Temperature : 47|12@0+ (0.1,-40) [-40|125] "degC" LOGGER

BO_ 512 Displacement: 8 RIG
 SG_ Page M : 0|8@1+ (1,0) [0|1] "" LOGGER
 SG_ TopDisp m0 : 8|24@1- (1e-06,0) [-0.05|0.05] "m" LOGGER
 SG_ BottomDisp m1 : 8|24@1- (1e-06,0) [-0.05|0.05] "m" LOGGER
 SG_ Relative m1 : 39|16@0- (1e-05,0) [-0.1|0.1] "m" LOGGER

BO_ 768 HarvesterBlock: 64 RIG
 SG_ Sample0 : 0|16@1- (0.0001,0) [-3|3] "V" LOGGER
 SG_ Energy : 391|64@0+ (1e-09,0) [0|0] "J" LOGGER
 SG_ Current : 448|32@1- (1e-06,0) [-10|10] "A" LOGGER
 SG_ Sample31 : 496|16@1- (0.0001,0) [-3|3] "V" LOGGER

CM_ BO_ 768 "One CAN FD frame carries a block of harvester samples.";
BA_DEF_ BO_ "VFrameFormat" ENUM "StandardCAN","ExtendedCAN","StandardCAN_FD","ExtendedCAN_FD";
BA_DEF_DEF_ "VFrameFormat" "StandardCAN";
BA_ "VFrameFormat" BO_ {FORCE_ID | 0x80000000} 1;
BA_ "VFrameFormat" BO_ 768 2;
"""

T0_US = 1_700_000_000_000_000  # 2023-11-14, in microseconds


def signals_of(db, rng, k):
    """Physical values for frame k of each message (a few out of range)."""
    t = k * 0.01
    shaker = {
        "Voltage": round(7.5 + 6 * math.sin(2 * math.pi * 3 * t), 3),
        "TopAccel": round(150 * math.sin(2 * math.pi * 5 * t) + rng.uniform(-5, 5), 2),
        "Armed": k % 2,
        "Counter": k % 16,
    }
    if k in (7, 13):
        shaker["Voltage"] = 25.0 + k  # above the DBC max of 20: out of range
    force = {
        "Force": round(rng.uniform(-4000, 4000), 3),
        "Temperature": round(20 + k * 0.3, 1),
    }
    page = k % 2
    disp = {"Page": page}
    if page == 0:
        disp["TopDisp"] = round(0.04 * math.sin(2 * math.pi * 2 * t), 6)
    else:
        disp["BottomDisp"] = round(-0.03 * math.cos(2 * math.pi * 2 * t), 6)
        disp["Relative"] = round(0.09 * math.sin(2 * math.pi * 7 * t), 5)
    block = {
        "Sample0": round(rng.uniform(-2.9, 2.9), 4),
        "Energy": (2**63 + 12345 * k) * 1e-9,
        "Current": round(rng.uniform(-9, 9), 6),
        "Sample31": round(-2.5 + 0.1 * k, 4),
    }
    return [
        ("Shaker", shaker),
        ("StrutForce", force),
        ("Displacement", disp),
        ("HarvesterBlock", block),
    ]


def main():
    (HERE / "rig.dbc").write_text(DBC)
    db = cantools.database.load_file(str(HERE / "rig.dbc"))
    rng = random.Random(20240611)
    messages = []
    t_us = T0_US
    for k in range(24):
        for name, values in signals_of(db, rng, k):
            m = db.get_message_by_name(name)
            data = m.encode(values, strict=False, padding=False)
            t_us += 250 + rng.randrange(0, 100)
            messages.append(
                can.Message(
                    timestamp=t_us / 1e6,
                    arbitration_id=m.frame_id,
                    is_extended_id=m.is_extended_frame,
                    is_fd=m.is_fd,
                    bitrate_switch=m.is_fd,
                    data=data,
                    channel="vcan0",
                )
            )
        if k % 6 == 2:  # an id no channel maps, standard and extended
            t_us += 100
            messages.append(
                can.Message(timestamp=t_us / 1e6, arbitration_id=0x7DF, is_extended_id=False, data=[2, 1, 0], channel="vcan0")
            )
            t_us += 100
            messages.append(
                can.Message(timestamp=t_us / 1e6, arbitration_id=0x1234567, is_extended_id=True, data=[9], channel="vcan0")
            )
    t_us += 500
    messages.append(can.Message(timestamp=t_us / 1e6, arbitration_id=0x100, is_extended_id=False, is_remote_frame=True, dlc=8, channel="vcan0"))
    t_us += 500
    messages.append(can.Message(timestamp=t_us / 1e6, is_error_frame=True, data=bytes(8), channel="vcan0"))

    log = HERE / "rig.log"
    with can.CanutilsLogWriter(str(log), channel="vcan0") as w:
        for m in messages:
            w.on_message_received(m)

    # The peer read: python-can parses what it wrote; cantools decodes.
    lines = log.read_text().splitlines()
    read_back = list(can.CanutilsLogReader(str(log)))
    assert len(read_back) == len(messages) == len(lines)
    expected = []
    unknown = 0
    for line, m in zip(lines, read_back):
        t_ns = int(Decimal(line[1 : line.index(")")]) * 1_000_000_000)
        if m.is_error_frame or m.is_remote_frame:
            continue
        try:
            msg = db.get_message_by_frame_id(m.arbitration_id)
        except KeyError:
            unknown += 1
            continue
        for sig, value in msg.decode(m.data, decode_choices=False, scaling=True).items():
            expected.append({"message": msg.name, "signal": sig, "t": m.timestamp, "t_ns": t_ns, "value": float(value)})

    out_of_range = {}
    for e in expected:
        s = db.get_message_by_name(e["message"]).get_signal_by_name(e["signal"])
        if (s.minimum or s.maximum) and not (s.minimum <= e["value"] <= s.maximum):
            key = f"{e['message']}.{e['signal']}"
            out_of_range[key] = out_of_range.get(key, 0) + 1

    # Lines written by hand, as a damaged or odd log has them.
    t = (t_us + 1000) / 1e6
    with log.open("a") as f:
        f.write("this is not a candump line\n")
        f.write(f"({t + 0.001:f}) vcan0 100#0102\n")  # Shaker, but 2 of 6 bytes: too short
        f.write(f"({t + 0.002:f}) vcan0 20000040#0000000000000000\n")  # bus-off
        f.write(f"({t + 0.003:f}) vcan0 2\n")  # truncated mid-line

    summary = {
        "data_frames": sum(1 for m in messages if not (m.is_error_frame or m.is_remote_frame)) + 1,
        "unknown_id_frames": unknown,
        "remote_frames": 1,
        "error_frames": 2,
        "bus_off": 1,
        "too_short": 1,
        "bad_lines": [len(lines) + 1, len(lines) + 4],
        "out_of_range": out_of_range,
    }
    (HERE / "expected.json").write_text(json.dumps({"summary": summary, "values": expected}, indent=1) + "\n")
    print(f"{len(messages)} frames, {len(expected)} values, summary {summary}")


if __name__ == "__main__":
    main()
