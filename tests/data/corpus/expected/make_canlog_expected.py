#!/usr/bin/env python3
"""Expected CAN frames for rigscope's log readers, made by python-can's own.

Run from the repository root:  python3 tests/data/corpus/expected/make_canlog_expected.py
(python-can at commit 5d5cc168 of /work/.mirror/hardbyte+python-can, the
commit the corpus files come from: `pip install .` in a clone of it; PyPI's
4.6.1 ignores ASCWriter's `timestamps_format`).

1. Every ASC, BLF and TRC file of tests/data/corpus/python-can/ (python-can's
   test files) is read with python-can's reader for its extension (defaults:
   ASCReader(relative_timestamp=True), BLFReader, TRCReader) and its frames
   are written to expected/canlog/<file>.json.
2. tests/data/corpus/vehicle/: frames of a vehicle bus, written with
   python-can's writers (ASCWriter, ASCWriter(timestamps_format="relative"),
   BLFWriter, TRCWriter, CSVWriter, CanutilsLogWriter) and read back with the
   matching reader for their expected frames. No public real-car candump
   log with a licence was found in the mirrors available (the Tesla log of
   eclipse-kuksa/kuksa-can-provider is not stored; the Nissan Leaf log of
   jcblucero/rocketcan has no licence), so the frames are synthesised from
   the id set, lengths and cycle times of opendbc's toyota_2017_ref_pt.dbc
   (MIT): every message of that DBC at its own period, seeded payloads.
   With --write-vehicle the vehicle files are (re)written first; without,
   the committed ones are only read back.
"""

import base64
import json
import os
import random
import re
import sys
from datetime import timezone

import can
from can.io.asc import ASCReader, ASCWriter
from can.io.blf import BLFReader, BLFWriter
from can.io.canutils import CanutilsLogReader, CanutilsLogWriter
from can.io.csv import CSVReader, CSVWriter
from can.io.trc import TRCReader, TRCWriter

ROOT = "tests/data/corpus"
OUT = os.path.join(ROOT, "expected", "canlog")
VEHICLE = os.path.join(ROOT, "vehicle")


def frame(m):
    return {
        "timestamp": m.timestamp,
        "id": m.arbitration_id,
        "extended": bool(m.is_extended_id),
        "remote": bool(m.is_remote_frame),
        "error": bool(m.is_error_frame),
        "fd": bool(m.is_fd),
        "brs": bool(m.bitrate_switch),
        "esi": bool(m.error_state_indicator),
        "dlc": m.dlc,
        "data": bytes(m.data or b"").hex(),
        "channel": m.channel if isinstance(m.channel, int) else None,
    }


def dump(name, reader_name, frames, note=""):
    doc = {"file": name, "reader": reader_name, "note": note, "frames": frames}
    with open(os.path.join(OUT, os.path.basename(name) + ".json"), "w") as f:
        json.dump(doc, f, indent=0)
        f.write("\n")
    print(f"{name}: {len(frames)} frames ({reader_name})")


def corpus():
    folder = os.path.join(ROOT, "python-can")
    readers = {".asc": ASCReader, ".blf": BLFReader, ".trc": TRCReader}
    for name in sorted(os.listdir(folder)):
        ext = os.path.splitext(name)[1]
        if ext not in readers:
            continue
        path = os.path.join(folder, name)
        reader = readers[ext]
        with reader(path) as r:
            frames = [frame(m) for m in r]
        dump(path, reader.__name__, frames)


def vehicle_messages():
    dbc = open(os.path.join(ROOT, "opendbc", "toyota_2017_ref_pt.dbc"), encoding="latin-1").read()
    msgs = [(int(i), int(n)) for i, n in re.findall(r"^BO_ (\d+) \w+\s*: (\d+)", dbc, re.M)]
    # Keep what a bus can carry: standard ids, or extended ones (bit 31).
    msgs = [(i, n) for i, n in msgs if i <= 0x7FF or i & 0x80000000]
    # Cycle times: opendbc's Toyota DBCs carry none for most messages;
    # use 10, 20, 50, 100 ms by id rank, as a powertrain bus has.
    periods = [0.01, 0.02, 0.05, 0.1]
    rnd = random.Random(20261215)
    t0 = 1702640000.123456
    events = []
    for k, (id_, n) in enumerate(msgs):
        period = periods[k % 4]
        phase = rnd.random() * period
        ext = id_ & 0x80000000 != 0
        t = phase
        while t < 0.6:
            data = bytes(rnd.randrange(256) for _ in range(min(n, 8)))
            events.append((round(t0 + t, 6), id_ & 0x1FFFFFFF, ext, data))
            t += period
    events.sort()
    out = [
        can.Message(timestamp=t, arbitration_id=i, is_extended_id=e, data=d, channel=0)
        for t, i, e, d in events[:400]
    ]
    # A remote frame and an extended id, as buses have them too.
    out.append(can.Message(timestamp=out[-1].timestamp + 0.001, arbitration_id=0x7DF, is_remote_frame=True, dlc=8, channel=0))
    out.append(can.Message(timestamp=out[-1].timestamp + 0.001, arbitration_id=0x18DAF110, is_extended_id=True, data=b"\x02\x10\x03", channel=0))
    return out


WRITERS = [
    ("vehicle.asc", lambda p: ASCWriter(p, tz=timezone.utc), lambda p: ASCReader(p), ""),
    (
        "vehicle_relative.asc",
        lambda p: ASCWriter(p, tz=timezone.utc, timestamps_format="relative"),
        lambda p: ASCReader(p, relative_timestamp=False, tz=timezone.utc),
        "timestamps relative: python-can read with relative_timestamp=False (absolute from the date line); rigscope sums the steps from 0, one constant offset",
    ),
    ("vehicle.blf", lambda p: BLFWriter(p), lambda p: BLFReader(p), ""),
    ("vehicle.trc", lambda p: TRCWriter(p), lambda p: TRCReader(p), ""),
    ("vehicle.csv", lambda p: CSVWriter(p), lambda p: CSVReader(p), ""),
    ("vehicle.log", lambda p: CanutilsLogWriter(p, channel="can0"), lambda p: CanutilsLogReader(p), ""),
]


def vehicle(write):
    os.makedirs(VEHICLE, exist_ok=True)
    msgs = vehicle_messages() if write else None
    for name, writer, reader, note in WRITERS:
        path = os.path.join(VEHICLE, name)
        if write:
            with writer(path) as w:
                for m in msgs:
                    w.on_message_received(m)
        with reader(path) as r:
            frames = [frame(m) for m in r]
        dump(path, type(r).__name__, frames, note)


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    corpus()
    vehicle("--write-vehicle" in sys.argv)
