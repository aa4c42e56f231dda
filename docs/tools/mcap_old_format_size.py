"""Estimate of a recording's size in the format before issue 28 (one carvib.Scalar message per
channel and sample, JSON /tf of the world-parented drawn frames at 200 Hz, JSON scene): the
recording's own samples and drawn poses re-encoded with the Python mcap writer (zstd, 1 MiB
chunks, message indexes), poses at 200 Hz by linear interpolation between the 100 Hz ones."""
import sys, os, json, struct
from mcap.reader import make_reader
from mcap.writer import Writer, CompressionType
from mcap_protobuf.decoder import DecoderFactory
from foxglove_schemas_protobuf.FrameTransforms_pb2 import FrameTransforms
src, out = sys.argv[1], sys.argv[2]
def ts(t): return {"sec": t // 10**9, "nsec": t % 10**9}
with open(src, "rb") as f, open(out, "wb") as o:
    r = make_reader(f); s = r.get_summary()
    w = Writer(o, chunk_size=1 << 20, compression=CompressionType.ZSTD); w.start()
    ssc = w.register_schema("carvib.Scalar", "protobuf", b"x")
    stf = w.register_schema("foxglove.FrameTransforms", "jsonschema", b"{}")
    ssn = w.register_schema("foxglove.SceneUpdate", "jsonschema", b"{}")
    groups = {}
    for c in s.channels.values():
        if "carvib.channels" in c.metadata:
            groups[c.id] = [(e["name"], w.register_channel(e["topic"], "protobuf", ssc)) for e in json.loads(c.metadata["carvib.channels"])]
    tf = w.register_channel("/tf", "json", stf)
    scene = w.register_channel("/vehicle/scene", "json", ssn)
    dec = DecoderFactory(); decs = {}
    prev = None; seq = 0
    def write_tf(t, poses):
        tr = [{"timestamp": ts(t), "parent_frame_id": "world", "child_frame_id": n,
               "translation": {"x": p[0], "y": p[1], "z": p[2]},
               "rotation": {"x": p[3], "y": p[4], "z": p[5], "w": p[6]}} for n, p in poses]
        w.add_message(tf, t, json.dumps({"transforms": tr}, separators=(",", ":")).encode(), t, 0)
    for sch, ch, m in r.iter_messages(log_time_order=False):
        if ch.id in groups:
            if ch.id not in decs: decs[ch.id] = dec.decoder_for("protobuf", sch)
            v = decs[ch.id](m.data)
            for name, cid in groups[ch.id]:
                w.add_message(cid, m.log_time, b"\x09" + struct.pack("<d", getattr(v, name)), m.log_time, seq); seq += 1
        elif ch.topic == "/tf":
            x = FrameTransforms(); x.ParseFromString(m.data)
            poses = [(t.child_frame_id.split("/", 1)[1] if t.child_frame_id.startswith("magnified/") else t.child_frame_id,
                      [t.translation.x, t.translation.y, t.translation.z, t.rotation.x, t.rotation.y, t.rotation.z, t.rotation.w])
                     for t in x.transforms if t.child_frame_id.startswith("magnified/") or t.child_frame_id == "view"]
            if prev is not None:
                tp, pp = prev
                mid = [(n, [(a + b) / 2 for a, b in zip(p0, p1)]) for (n, p0), (_, p1) in zip(pp, poses)]
                write_tf((tp + m.log_time) // 2, mid)
            write_tf(m.log_time, poses); prev = (m.log_time, poses)
        elif ch.topic == "/vehicle/scene":
            w.add_message(scene, m.log_time, m.data, m.log_time, 0)
    w.finish()
r = make_reader(open(out, "rb")); s = r.get_summary()
idx = sum(ci.message_index_length for ci in s.chunk_indexes)
secs = (s.statistics.message_end_time - s.statistics.message_start_time) * 1e-9
size = os.path.getsize(out)
print(f"old-format estimate of {src}: {size/1e6:.3f} MB, {size/secs/1e6:.3f} MB/s, index {100*idx/size:.1f} %, frames {len(prev[1])}")
