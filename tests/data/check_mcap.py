#!/usr/bin/env python3
"""Cross-check a rigscope recording with third-party tools only.

Opens an MCAP file with the PyPI `mcap` package and decodes every message
with `mcap-protobuf-support`, which builds its decoders from the
FileDescriptorSet embedded in each schema: nothing from rigscope is used.
Prints a per-topic summary and exits non-zero if anything fails to decode.

    pip install mcap mcap-protobuf-support
    python3 tests/data/check_mcap.py tests/data/sample.mcap

tests/data/sample.mcap was made by the ignored test `write_fixture` in
src/recording/mcap_read.rs.
"""
import json
import struct
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        rec = meta["rigscope.recording"]
        groups = json.loads(meta["rigscope.channels"]["groups"])
        print(f"rig {rec['rig_name']}, rigscope {rec['rigscope_version']}, "
              f"{summary.statistics.message_count} messages, {summary.statistics.chunk_count} chunks")
        attachments = list(reader.iter_attachments())
        toml = [a for a in attachments if a.name == "rig.toml"]
        assert toml and toml[0].media_type == "application/toml", "rig.toml attachment"
        # The committed fixture carries a -0.0 to check; other files don't.
        fixture = rec["rigscope_version"].endswith("-test")
        rows = {}
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            if schema.name == "rigscope.SampleBlock":
                n = len(decoded.t_ns)
                assert len(decoded.values) == n * decoded.n_channels, channel.topic
                assert int(channel.metadata["n_channels"]) == decoded.n_channels
                assert message.log_time == max(decoded.t_ns[0], 0)
                rows[channel.topic] = rows.get(channel.topic, 0) + n
                if fixture and decoded.first_seq == 0 and channel.topic == "/rigscope/sim":
                    # -0.0 survives: check the sign bit, not equality.
                    assert struct.pack("<d", decoded.values[1]) == struct.pack("<d", -0.0)
            elif schema.name == "rigscope.Event":
                print(f"  event {decoded.t_ns} ns kind={decoded.kind} "
                      f"group={decoded.group if decoded.HasField('group') else None} "
                      f"count={decoded.count} {decoded.message!r}")
            else:
                raise SystemExit(f"unexpected schema {schema.name}")
        for g in groups:
            topic = "/rigscope/" + g["name"]
            names = ", ".join(f"{c['name']} [{c['unit']}]" for c in g["channels"])
            print(f"  {topic}: {rows.get(topic, 0)} rows of {names}")
    print("OK: every message decoded from the file alone")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "tests/data/sample.mcap")
