"""Stuck share of each friction joint per step of a time-domain stepped sine.

    python3 docs/tools/td_stick_share.py RECORDING.mcap [MEASURE_CYCLES=8] [MEASURE_TIME=0.4]

For each step (a constant value of /excitation/frequency) the measure window is the last
max(MEASURE_TIME, MEASURE_CYCLES / f) seconds of the step (the scenario's measure_cycles
and measure_time); the share of its samples with /friction/<joint>/stuck = 1 (the
simulator's stick state) is printed per joint, one CSV row per step. This is the time
domain's counterpart of the harmonic balance's stuck share (hbm.json).
"""
import json
import sys
from collections import defaultdict

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def scalar(value):
    if isinstance(value, dict):
        for k in ("value", "v", "data"):
            if k in value:
                return float(value[k])
        return float(next(iter(value.values())))
    for k in ("value", "data"):
        if hasattr(value, k):
            return float(getattr(value, k))
    raise ValueError(f"not a scalar message: {value!r}")


def main(path, cycles=8.0, mtime=0.4):
    proto = DecoderFactory()
    dec = {}
    series = defaultdict(list)
    first = None
    with open(path, "rb") as f:
        for schema, ch, msg in make_reader(f).iter_messages():
            t = ch.topic
            # Recordings since session 4 group the signals (/excitation, /friction with a
            # field per joint); earlier ones had one topic per scalar.
            grouped = t in ("/excitation", "/friction")
            if not (grouped or t == "/excitation/frequency" or (t.startswith("/friction/") and t.endswith("/stuck"))):
                continue
            first = msg.log_time if first is None else first
            time = (msg.log_time - first) * 1e-9
            if ch.message_encoding == "json":
                v = json.loads(msg.data)
            else:
                if ch.id not in dec:
                    dec[ch.id] = proto.decoder_for("protobuf", schema)
                v = dec[ch.id](msg.data)
            if not grouped:
                series[t].append((time, scalar(v)))
            elif t == "/excitation":
                series["/excitation/frequency"].append((time, float(v.frequency)))
            else:
                for field in v.DESCRIPTOR.fields:  # every field: proto3 leaves zeros out
                    if field.name.endswith("_stuck"):
                        joint = field.name[: -len("_stuck")]
                        series[f"/friction/{joint}/stuck"].append((time, float(getattr(v, field.name))))
    freq = series.pop("/excitation/frequency")
    steps = []  # (f, t_start, t_end)
    for t, f in freq:
        if not steps or abs(steps[-1][0] - f) > 1e-9:
            steps.append([f, t, t])
        steps[-1][2] = t
    joints = sorted(series)
    print("frequency_hz," + ",".join(j.split("/")[2] for j in joints))
    for f, t0, t1 in steps:
        w0 = t1 - max(mtime, cycles / f)
        row = []
        for j in joints:
            v = [s for t, s in series[j] if w0 <= t <= t1]
            row.append(sum(1 for s in v if s > 0.5) / max(len(v), 1))
        print(f"{f:.3f}," + ",".join(f"{x:.3f}" for x in row))


if __name__ == "__main__":
    main(sys.argv[1], *(float(x) for x in sys.argv[2:]))
