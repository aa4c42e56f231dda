#!/usr/bin/env python3
"""Bytes of a carvib recording: file, per simulated second, message-index share, and per
topic (its payloads compressed alone with zstd level 3 in 1 MiB pieces, as the writer
chunks). usage: mcap_sizes.py RECORDING.mcap"""
import sys, os, json, zstandard
from collections import defaultdict
from mcap.reader import make_reader
path = sys.argv[1]
recs = defaultdict(list); counts = defaultdict(int)
with open(path, "rb") as f:
    r = make_reader(f); s = r.get_summary()
    t0, t1 = 2**64, 0
    for sch, ch, m in r.iter_messages(log_time_order=False):
        recs[ch.topic].append(m.data); counts[ch.topic]+=1
        t0 = min(t0, m.log_time); t1 = max(t1, m.log_time)
    idx = sum(ci.message_index_length for ci in s.chunk_indexes)
size = os.path.getsize(path); secs = (t1-t0)*1e-9
print(f"{path}: {size/1e6:.3f} MB, {secs:.3f} s, {size/secs/1e6:.3f} MB/s, index {idx/1e6:.3f} MB ({100*idx/size:.1f} %)")
c = zstandard.ZstdCompressor(level=3)
for t in sorted(recs):
    raw = b"".join(recs[t])
    # compress in ~1 MiB pieces like the chunks
    comp = 0
    for i in range(0, len(raw), 1<<20):
        comp += len(c.compress(raw[i:i+(1<<20)]))
    print(f"  {t:32s} {counts[t]:7d} msgs  raw {len(raw)/1e6:8.3f} MB  zstd {comp/1e6:7.3f} MB  {comp/secs/1e3:7.1f} kB/s")
