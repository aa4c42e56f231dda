#!/usr/bin/env python3
"""Decode every message of every topic of a carvib recording with the independent `mcap`
reader (protobuf through mcap-protobuf-support, JSON with json.loads) and check the timeline
topics.

usage: decode_topics.py RECORDING.mcap EXPECTED.json

EXPECTED.json: {"topics": [topic, ...] that must be present (an MCAP topic, or a scalar channel
recorded as a field of its group's protobuf message, e.g. `/accel/body_rear_left` in `/accel`,
per the group channel's `carvib.channels` metadata), "blocks": number of blocks,
"jumps": [block index, ...] that start from rest (a warning in /run/log),
"once": [metadata record names that must be written exactly once]}.
Prints the sizes (bytes per topic, message-index share) and "decode_topics: OK".
"""
import json
import os
import sys
from collections import Counter

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def fail(msg):
    print(f"decode_topics: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def main(path, expected_path):
    exp = json.load(open(expected_path))
    proto = DecoderFactory()
    decoders = {}
    counts, sizes = Counter(), Counter()
    last, span = {}, [2**64, 0]
    blocks, logs = [], []
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        for schema, channel, msg in reader.iter_messages(log_time_order=False):
            t = channel.topic
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    decoders[channel.id] = proto.decoder_for("protobuf", schema)
                    check(decoders[channel.id] is not None, f"{t}: no protobuf decoder for {schema.name}")
                value = decoders[channel.id](msg.data)
            elif channel.message_encoding == "json":
                value = json.loads(msg.data)
            else:
                fail(f"{t}: message encoding {channel.message_encoding!r}")
            counts[t] += 1
            sizes[t] += len(msg.data)
            last[t] = value
            span[0] = min(span[0], msg.log_time)
            span[1] = max(span[1], msg.log_time)
            if t == "/run/block":
                blocks.append((msg.log_time, value))
            elif t == "/run/log":
                logs.append((msg.log_time, value))
        stats = summary.statistics.channel_message_counts
        for cid, c in summary.channels.items():
            check(counts[c.topic] == stats.get(cid, 0),
                  f"{c.topic}: decoded {counts[c.topic]} messages, statistics say {stats.get(cid, 0)}")
        fields = {}
        for c in summary.channels.values():
            if "carvib.channels" in c.metadata:
                for e in json.loads(c.metadata["carvib.channels"]):
                    fields[e["topic"]] = (c.topic, e["name"])
                check(counts[c.topic + "/envelope"] > 0, f"no envelope of {c.topic}")
        for t in exp["topics"]:
            if t in fields:
                g, name = fields[t]
                check(counts[g] > 0 and hasattr(last[g], name), f"no field {name} of {g} for {t}")
            else:
                check(counts[t] > 0, f"no messages on {t}")
        names = Counter(m.name for m in reader.iter_metadata())
        for n in exp["once"]:
            check(names[n] == 1, f"metadata {n!r} written {names[n]} times")
        index = sum(ci.message_index_length for ci in summary.chunk_indexes)
        # The envelopes in chunks of their own: a full-range plot reads only those.
        for ci in summary.chunk_indexes:
            env = [summary.channels[c].topic.endswith("/envelope") for c in ci.message_index_offsets]
            check(all(env) or not any(env), f"chunk at {ci.chunk_start_offset} mixes envelopes with other messages")
    # Block markers: a start and an end per block, in order, each start announced in the log.
    n = exp["blocks"]
    edges = [(v["block"], v["edge"]) for _, v in blocks]
    want = [(b, e) for b in range(n) for e in ("start", "end")]
    check(edges == want, f"/run/block edges {edges}, want {want}")
    check(len(logs) == n, f"{len(logs)} /run/log lines for {n} blocks")
    for (tb, b), (tl, l) in zip([x for x in blocks if x[1]["edge"] == "start"], logs):
        check(tb == tl, f"log line at {tl}, block start at {tb}")
        jump = b["block"] in exp["jumps"]
        check((l["level"] == 3) == jump, f"block {b['block']}: log level {l['level']}, jump {jump}: {l['message']}")
        check(b["start"] == ("from rest" if jump or b["block"] == 0 else "warmed up"), f"block {b['block']}: {b['start']}")
    for i in range(1, len(blocks)):
        check(blocks[i][0] >= blocks[i - 1][0], "block markers out of time order")
    size = os.path.getsize(path)
    seconds = (span[1] - span[0]) * 1e-9
    print(f"decode_topics: {sum(counts.values())} messages on {len(counts)} topics, {size} bytes, "
          f"message indexes {index} bytes ({100 * index / size:.1f} % of the file), "
          f"{seconds:.3f} s simulated: {size / max(seconds, 1e-9) / 1e6:.3f} MB per simulated second")
    for t in sorted(counts):
        print(f"  {t}: {counts[t]} messages, {sizes[t]} payload bytes")
    print("decode_topics: OK")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
