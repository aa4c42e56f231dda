#!/usr/bin/env python3
"""Check a carvib MCAP recording with the independent `mcap` Python reader.

usage: check_mcap.py RECORDING.mcap EXPECTED.json

Scalar channels are fields of one protobuf message per subsystem and time step (group topic
`/accel` holds `/accel/...`; the channel metadata `carvib.channels` maps fields to topics),
with a min/max envelope topic `<group>/envelope` per group, checked here against the samples.
`/tf` is protobuf `foxglove.FrameTransforms`, decoded both from the file's own descriptor and
with Foxglove's published compiled schema (`foxglove-schemas-protobuf`).

EXPECTED.json (written by the Rust test that made the recording):
  {"scalars": [{"topic", "unit", "description", "times_ns": [...], "values": [...]}],
   "frames": ["id", ...], "frame_times_ns": [...], "first_poses": [[tx,ty,tz,qx,qy,qz,qw], ...],
   "shapes": [{"frame", "kind": "cube"|"cylinder", "size": [x,y,z]}],
   "scene_times_ns": [...], "metadata": {name: {k: v}}, "attachments": {name: media_type}}
Exits non-zero with a message on the first mismatch; prints "check_mcap: OK ..." otherwise.
"""
import json
import math
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms

ENVELOPE_WINDOW_NS = 100_000_000


def fail(msg):
    print(f"check_mcap: FAIL: {msg}", file=sys.stderr)
    sys.exit(1)


def check(cond, msg):
    if not cond:
        fail(msg)


def rotate(q, v):
    """Rotate vector v by unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    ux = (y * v[2] - z * v[1], z * v[0] - x * v[2], x * v[1] - y * v[0])
    uux = (y * ux[2] - z * ux[1], z * ux[0] - x * ux[2], x * ux[1] - y * ux[0])
    return [v[i] + 2 * w * ux[i] + 2 * uux[i] for i in range(3)]


def main(path, expected_path):
    exp = json.load(open(expected_path))
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        check(summary is not None, "no summary section")
        check(summary.statistics is not None, "no statistics record")
        check(len(summary.chunk_indexes) > 0, "no chunk indexes")
        for ci in summary.chunk_indexes:
            check(ci.compression == "zstd", f"chunk compression {ci.compression!r}, want zstd")
            check(len(ci.message_index_offsets) > 0, "chunk without message indexes (Foxglove needs them)")
            # A full-range plot of an envelope reads only envelope chunks.
            env = [summary.channels[c].topic.endswith("/envelope") for c in ci.message_index_offsets]
            check(all(env) or not any(env), f"chunk at {ci.chunk_start_offset}: envelopes mixed with other messages")
        check(any(summary.channels[c].topic.endswith("/envelope")
                  for ci in summary.chunk_indexes for c in ci.message_index_offsets), "no envelope chunk")
        topics = {c.topic: c for c in summary.channels.values()}

        # Channels and schemas: every scalar is a field of its group's channel.
        where = {}  # scalar topic -> (group topic, field name)
        groups = [c for c in summary.channels.values() if "carvib.channels" in c.metadata]
        for c in groups:
            schema = summary.schemas[c.schema_id]
            check((schema.encoding, c.message_encoding) == ("protobuf", "protobuf"), f"{c.topic}: {schema.encoding}")
            for k, e in enumerate(json.loads(c.metadata["carvib.channels"])):
                check(e["field"] == k + 1, f"{c.topic}: field numbers")
                where[e["topic"]] = (c.topic, e["name"], e)
            env = topics.get(c.topic + "/envelope")
            check(env is not None and env.metadata.get("carvib.envelope_of") == c.topic, f"{c.topic}: no envelope")
        for s in exp["scalars"]:
            check(s["topic"] in where, f"missing scalar {s['topic']}")
            e = where[s["topic"]][2]
            check(e["unit"] == s["unit"], f"{s['topic']}: unit {e['unit']!r}")
            check(e["description"] == s["description"], f"{s['topic']}: description")
        check(len(where) == len(exp["scalars"]), f"unexpected scalars: {sorted(where)}")
        want = {"/tf": ("foxglove.FrameTransforms", "protobuf", "protobuf"),
                "/vehicle/scene": ("foxglove.SceneUpdate", "jsonschema", "json")}
        for t, w in want.items():
            c = topics.get(t)
            check(c is not None, f"missing topic {t}")
            schema = summary.schemas[c.schema_id]
            check((schema.name, schema.encoding, c.message_encoding) == w, f"{t}: {schema.name}/{schema.encoding}")
            if schema.encoding == "jsonschema":
                json.loads(schema.data)  # the schema itself is valid JSON
        check(len(topics) == 2 * len(groups) + 2, f"unexpected topics: {sorted(topics)}")

        # Messages: counts, log times, decoded values.
        got = {t: ([], []) for t in topics}
        last = -1
        n = 0
        in_envelopes = False
        factory = DecoderFactory()
        decoders = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            n += 1
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    decoders[channel.id] = factory.decoder_for("protobuf", schema)
                decoded = decoders[channel.id](message.data)
            # The envelopes are written last, in chunks of their own: time order holds for
            # the other messages and, apart, for the envelopes.
            env = channel.topic.endswith("/envelope")
            if env and not in_envelopes:
                in_envelopes, last = True, -1
            check(env == in_envelopes, f"{channel.topic}: not after the samples, or among the envelopes")
            check(message.log_time >= last, f"log_time decreases in file order at message {n}")
            last = message.log_time
            if channel.message_encoding == "json":
                decoded = json.loads(message.data)
            if channel.topic == "/tf":
                # Foxglove's own compiled schema reads the same message.
                official = FrameTransforms()
                official.ParseFromString(message.data)
                check([(t.parent_frame_id, t.child_frame_id, t.translation.x, t.rotation.w) for t in official.transforms]
                      == [(t.parent_frame_id, t.child_frame_id, t.translation.x, t.rotation.w) for t in decoded.transforms],
                      "/tf: foxglove-schemas-protobuf decodes it differently")
            got[channel.topic][0].append(message.log_time)
            got[channel.topic][1].append(decoded)
        check(n == summary.statistics.message_count, f"statistics say {summary.statistics.message_count} messages, read {n}")
        for cid, cnt in summary.statistics.channel_message_counts.items():
            t = summary.channels[cid].topic
            check(len(got[t][0]) == cnt, f"{t}: statistics count {cnt}, read {len(got[t][0])}")
        for s in exp["scalars"]:
            group, field, _ = where[s["topic"]]
            times, msgs = got[group]
            check(times == s["times_ns"], f"{s['topic']}: log times differ")
            vals = [getattr(m, field) for m in msgs]
            check(len(vals) == len(s["values"]), f"{s['topic']}: {len(vals)} values, want {len(s['values'])}")
            for i, (a, b) in enumerate(zip(vals, s["values"])):
                check(a == b, f"{s['topic']}[{i}] = {a!r}, want {b!r}")
            # The envelope: min/max per window of simulation time, logged at the window's end.
            offset = int(exp["metadata"].get("carvib.time", {}).get("log_time_offset_ns", 0))
            windows = {}
            for t, v in zip(s["times_ns"], s["values"]):
                lo, hi = windows.get((t - offset) // ENVELOPE_WINDOW_NS, (math.inf, -math.inf))
                windows[(t - offset) // ENVELOPE_WINDOW_NS] = (min(lo, v), max(hi, v))
            etimes, emsgs = got[group + "/envelope"]
            env = [(getattr(m, field + "_min"), getattr(m, field + "_max")) for m in emsgs]
            check(env == [windows[w] for w in sorted(windows)], f"{s['topic']}: envelope differs from the samples' min/max")
            starts = [min(t for t in s["times_ns"] if (t - offset) // ENVELOPE_WINDOW_NS == w) for w in sorted(windows)]
            check(etimes == starts[1:] + [s["times_ns"][-1]], f"{s['topic']}: envelope log times")

        times, tfs = got["/tf"]
        check(times == exp["frame_times_ns"], "/tf log times differ")
        for tf, t in zip(tfs, times):
            tr = tf.transforms
            check([x.child_frame_id for x in tr] == exp["frames"], "/tf child frames differ")
            parents = exp.get("parents", ["world"] * len(exp["frames"]))
            check([x.parent_frame_id for x in tr] == parents, "/tf parent frames differ")
            ts = tr[0].timestamp
            check(ts.seconds * 10**9 + ts.nanos == t, "/tf header timestamp differs from log_time")
        for x, p in zip(tfs[0].transforms, exp["first_poses"]):
            got_p = [getattr(x.translation, k) for k in "xyz"] + [getattr(x.rotation, k) for k in "xyzw"]
            # Written on the 2^-30 grid (TF_RESOLUTION): a whole number of steps, within half a step.
            grid = 2.0 ** -30
            check(all((g / grid).is_integer() and abs(g - w) <= grid / 2 for g, w in zip(got_p, p)),
                  f"first pose of {x.child_frame_id}: {got_p} not {p} on the 2^-30 grid")

        times, scenes = got["/vehicle/scene"]
        check(times == exp["scene_times_ns"], f"/vehicle/scene log times {times}, want {exp['scene_times_ns']}")
        shapes = []
        for e in scenes[0]["entities"]:
            check(e["frame_locked"] is True, f"entity {e['id']} not frame_locked")
            check(e["lifetime"] == {"sec": 0, "nsec": 0}, "entity lifetime not 0 (forever)")
            for c in e["cubes"]:
                shapes.append({"frame": e["frame_id"], "kind": "cube", "size": [c["size"][k] for k in "xyz"]})
            for c in e["cylinders"]:
                q = [c["pose"]["orientation"][k] for k in "xyzw"]
                axis = rotate(q, [0, 0, 1])
                check(all(math.isclose(a, b, abs_tol=1e-9) for a, b in zip(axis, [0, 1, 0])),
                      f"cylinder on {e['frame_id']}: axis {axis}, want the frame's y")
                shapes.append({"frame": e["frame_id"], "kind": "cylinder", "size": [c["size"][k] for k in "xyz"]})
        check(shapes == exp["shapes"], f"scene shapes {shapes} != {exp['shapes']}")

        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        check(meta == exp["metadata"], f"metadata {meta} != {exp['metadata']}")
        att = {a.name: a.media_type for a in reader.iter_attachments()}
        check(att == exp["attachments"], f"attachments {att} != {exp['attachments']}")
    print(f"check_mcap: OK {path}: {n} messages, {len(topics)} topics")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
