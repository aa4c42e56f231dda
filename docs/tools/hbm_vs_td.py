"""Harmonic balance against the time-domain stepped sine, line by line (issue 26).

    python3 docs/tools/hbm_vs_td.py HBM_LEVEL_DIR TD_LEVEL_DIR [--label TEXT] [--json OUT]

HBM_LEVEL_DIR: a `carvib frf --harmonic-balance` level directory (frf.json, hbm.json);
TD_LEVEL_DIR: a `carvib run` level directory of the same scenario and level (frf.json,
recording.mcap). Independent of carvib's own comparison code: it reads the files only.

Per step of the time domain, from its recording:
* **periodic or not**: the first harmonic of each accelerometer is fitted (least squares,
  sine + cosine at the step frequency) on the first and the second half of the step's
  measure window (the last max(0.4 s, 8 periods)); a step whose amplitude changes by more
  than 1 % between the halves on a channel that responds (> 5 % of its peak |H|) is not
  periodic and is left out of the comparison (the issue's "at every step where the time
  domain is periodic");
* **stick share** per strut: the share of the measure window's samples with the
  simulator's stick flag set (`/friction` `<joint>_stuck`), against the HBM's share of the
  period stuck (`hbm.json`).

|H1| is compared where the channel responds (> 5 % of its peak): max and median of
| |H_hbm| / |H_td| − 1 |, and the number of lines beyond 3 %.
"""
import argparse
import json
import math
import statistics
from collections import defaultdict

import numpy as np
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

MEASURE_TIME, MEASURE_CYCLES, DRIFT, RESPONDS = 0.4, 8.0, 0.01, 0.05


def read_recording(path):
    """Time series of /excitation frequency, /accel channels and /friction stick flags."""
    t_exc, freq = [], []
    accel = defaultdict(list)
    t_acc = []
    stuck = defaultdict(list)
    t_fr = []
    first = None  # log times are ns since the epoch: relative, in integers, before scaling
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, ch, msg, dec in reader.iter_decoded_messages(topics=["/excitation", "/accel", "/friction"]):
            first = msg.log_time if first is None else first
            t = (msg.log_time - first) * 1e-9
            if ch.topic == "/excitation":
                t_exc.append(t)
                freq.append(dec.frequency)
            elif ch.topic == "/accel":
                t_acc.append(t)
                for field in dec.DESCRIPTOR.fields:  # all fields: proto3 omits zeros
                    accel[field.name].append(getattr(dec, field.name))
            else:
                t_fr.append(t)
                for field in dec.DESCRIPTOR.fields:
                    if field.name.endswith("_stuck"):
                        stuck[field.name[: -len("_stuck")]].append(getattr(dec, field.name))
    return (np.array(t_exc), np.array(freq), np.array(t_acc), {k: np.array(v) for k, v in accel.items()},
            np.array(t_fr), {k: np.array(v, dtype=float) for k, v in stuck.items()})


def steps_of(t, freq):
    """(frequency, start, end) of each constant-frequency step."""
    out = []
    for ti, fi in zip(t, freq):
        if not out or abs(out[-1][0] - fi) > 1e-9:
            out.append([fi, ti, ti])
        out[-1][2] = ti
    return out


def amplitude(t, y, f):
    a = np.column_stack([np.sin(2 * math.pi * f * t), np.cos(2 * math.pi * f * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(a, y, rcond=None)
    return math.hypot(c[0], c[1])


def load_frf(path):
    d = json.load(open(path))
    return {c["name"]: {round(f, 6): complex(r, i) for f, r, i in zip(c["frequency_hz"], c["re"], c["im"])}
            for c in d["channels"]}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("hbm")
    ap.add_argument("td")
    ap.add_argument("--label", default="")
    ap.add_argument("--json")
    a = ap.parse_args()
    hbm, td = load_frf(f"{a.hbm}/frf.json"), load_frf(f"{a.td}/frf.json")
    hj = json.load(open(f"{a.hbm}/hbm.json"))
    names = hj["friction"]
    hstuck = {round(l["frequency_hz"], 6): dict(zip(names, l["stuck_fraction"])) for l in hj["level"]["lines"]}
    peak = {c: max(abs(v) for v in td[c].values()) for c in td}
    # A channel at a node of the forced shape in the HBM (the windscreen on out-of-phase
    # posts: < 1e-3 of the largest channel, as carvib-hbm NODE_SHARE) is not compared: the
    # values there (TD ~4e-5, HBM 1e-10 smooth / ~6e-6 exact of the largest)
    # are numerical asymmetry.
    hpeak = {c: max(abs(v) for v in hbm[c].values()) for c in hbm}
    node = {c for c in hbm if hpeak[c] < 1e-3 * max(hpeak.values())}
    t_exc, freq, t_acc, accel, t_fr, stuck = read_recording(f"{a.td}/recording.mcap")
    not_periodic, td_stuck, drift_of = set(), {}, {}
    for f, t0, t1 in steps_of(t_exc, freq):
        key = round(f, 6)
        w0 = t1 - max(MEASURE_TIME, MEASURE_CYCLES / f)
        sel = (t_acc >= w0) & (t_acc <= t1)
        mid = 0.5 * (w0 + t1)
        worst = 0.0
        for c, y in accel.items():
            if c not in td or c in node or key not in td[c] or abs(td[c][key]) < RESPONDS * peak[c]:
                continue
            s1, s2 = sel & (t_acc < mid), sel & (t_acc >= mid)
            a1, a2 = amplitude(t_acc[s1], y[s1], f), amplitude(t_acc[s2], y[s2], f)
            worst = max(worst, abs(a2 - a1) / max(a1, a2, 1e-300))
        drift_of[key] = worst
        if worst > DRIFT:
            not_periodic.add(key)
        fsel = (t_fr >= w0) & (t_fr <= t1)
        td_stuck[key] = {j: float(v[fsel].mean()) for j, v in stuck.items()}
    rows = {}
    print(f"## {a.label or a.hbm} vs {a.td}")
    print(f"time domain not periodic (drift > {DRIFT:.0%}) at {len(not_periodic)} steps: "
          + ", ".join(f"{f:.1f} Hz ({100 * drift_of[f]:.1f} %)" for f in sorted(not_periodic)))
    print("| channel | lines | max diff | at | median | lines > 3 % |")
    print("|---|---|---|---|---|---|")
    for c in hbm:
        if c not in td:
            continue
        if c in node:
            print(f"| {c} | 0 (a node of the forced shape: HBM peak {hpeak[c]:.1e}) | | | | |")
            continue
        d = []
        for f, h in hbm[c].items():
            if f in not_periodic or f not in td[c] or abs(td[c][f]) < RESPONDS * peak[c]:
                continue
            d.append((abs(h) / abs(td[c][f]) - 1.0, f))
        if not d:
            print(f"| {c} | 0 (does not respond) | | | | |")
            continue
        worst = max(d, key=lambda x: abs(x[0]))
        med = statistics.median(abs(x[0]) for x in d)
        over = sum(1 for x in d if abs(x[0]) > 0.03)
        rows[c] = {"lines": len(d), "max": worst[0], "at_hz": worst[1], "median": med, "over_3": over}
        print(f"| {c} | {len(d)} | {100 * worst[0]:+.2f} % | {worst[1]:.1f} Hz | {100 * med:.2f} % | {over} |")
    print("| strut | TD stuck, mean over steps | HBM stuck, mean over lines | max abs diff | at |")
    print("|---|---|---|---|---|")
    stick = {}
    for j in sorted(next(iter(td_stuck.values())).keys()):
        common = [f for f in td_stuck if f in hstuck and j in hstuck[f]]
        if not common:
            continue
        tdm = statistics.mean(td_stuck[f][j] for f in common)
        hm = statistics.mean(hstuck[f][j] for f in common)
        diff = max(common, key=lambda f: abs(td_stuck[f][j] - hstuck[f][j]))
        dmax = hstuck[diff][j] - td_stuck[diff][j]
        stick[j] = {"td_mean": tdm, "hbm_mean": hm, "max_diff": dmax, "at_hz": diff}
        print(f"| {j} | {tdm:.3f} | {hm:.3f} | {dmax:+.3f} | {diff:.1f} Hz |")
    if a.json:
        json.dump({"channels": rows, "stick": stick, "not_periodic_hz": sorted(not_periodic),
                   "td_stuck": {str(k): v for k, v in td_stuck.items()}}, open(a.json, "w"), indent=1)


if __name__ == "__main__":
    main()
