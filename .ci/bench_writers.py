#!/usr/bin/env python3
"""The python `mcap` writer on the same samples as rigscope's writers.

Reads every SampleBlock of a rigscope recording into numpy arrays (not
timed), then times writing them again, block for block (same rows per
block, same topic, same protobuf wire bytes, encoded here with numpy), with
`mcap.writer.Writer` at its defaults (zstd, 1 MiB chunks) and with lz4.
Prints one markdown row per compression: samples, wall seconds of the
write loop (file open to finish) and million samples per wall second, then
the same for CPU seconds (the fair figure on a shared machine).

    bench_writers.py IN.mcap OUT_DIR [RUNS]

Each row is the median of RUNS (default 1) writes, by CPU time.
"""
import os
import struct
import sys
import time

import numpy as np
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer


def varint(v):
    out = bytearray()
    while v >= 0x80:
        out.append((v & 0x7F) | 0x80)
        v >>= 7
    out.append(v)
    return bytes(out)


def read_blocks(path):
    """(channel topic, schema, [(log_time, first_seq, t_host, t_ns, values)])"""
    blocks = []
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema.name != "rigscope.SampleBlock":
                continue
            d = message.data
            pos, fields = 0, {}
            while pos < len(d):
                key, pos = _varint_at(d, pos)
                num, wire = key >> 3, key & 7
                if wire == 0:
                    fields[num], pos = _varint_at(d, pos)
                elif wire == 1:
                    fields[num] = d[pos:pos + 8]
                    pos += 8
                elif wire == 2:
                    n, pos = _varint_at(d, pos)
                    fields[num] = d[pos:pos + n]
                    pos += n
            t_ns = np.frombuffer(fields[4], dtype="<i8").copy()
            values = np.frombuffer(fields[6], dtype="<f8").copy()
            blocks.append((message.log_time, fields[2], struct.unpack("<q", fields[3])[0],
                           t_ns, values, fields[5], fields[1].decode()))
            topic, sch = channel.topic, schema
    return topic, sch, blocks


def _varint_at(d, pos):
    v, shift = 0, 0
    while True:
        b = d[pos]
        pos += 1
        v |= (b & 0x7F) << shift
        if b < 0x80:
            return v, pos
        shift += 7


def encode(first_seq, t_host, t_ns, values, n_channels, group):
    g = group.encode()
    t = t_ns.astype("<i8").tobytes()
    v = values.astype("<f8").tobytes()
    return b"".join([
        b"\x0a", varint(len(g)), g,
        b"\x10", varint(first_seq),
        b"\x19", struct.pack("<q", t_host),
        b"\x22", varint(len(t)), t,
        b"\x28", varint(n_channels),
        b"\x32", varint(len(v)), v,
    ])


def write(path, topic, schema, blocks, compression):
    start, cpu = time.perf_counter(), time.process_time()
    with open(path, "wb") as f:
        w = Writer(f, compression=compression)
        w.start()
        sid = w.register_schema(schema.name, schema.encoding, schema.data)
        cid = w.register_channel(topic, "protobuf", sid)
        for seq, (log_time, first_seq, t_host, t_ns, values, nch, group) in enumerate(blocks):
            data = encode(first_seq, t_host, t_ns, values, nch, group)
            w.add_message(cid, log_time=log_time, data=data,
                          publish_time=max(t_host, 0), sequence=seq)
        w.finish()
    return time.perf_counter() - start, time.process_time() - cpu


def main():
    src, out_dir = sys.argv[1], sys.argv[2]
    runs = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    topic, schema, blocks = read_blocks(src)
    samples = sum(len(b[4]) for b in blocks)
    out = f"{out_dir}/bench-writers-py.mcap"
    for name, c in [("zstd (default)", CompressionType.ZSTD), ("lz4", CompressionType.LZ4)]:
        times = sorted(write(out, topic, schema, blocks, c)[::-1] for _ in range(runs))
        cpu, wall = times[len(times) // 2]
        print(f"| python mcap writer, {name} | {samples} | {wall:.3f} | {samples / wall / 1e6:.1f}"
              f" | {cpu:.3f} | {samples / cpu / 1e6:.1f} | {os.path.getsize(out)} |")


if __name__ == "__main__":
    main()
