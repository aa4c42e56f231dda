"""Convergence order of the time-domain stepped-sine FRF with the step size dt.

    python3 docs/tools/td_dt_order.py LINEAR_FRF_JSON DIR_1ms DIR_0.5ms DIR_0.25ms DIR_0.125ms \
        [--channels a,b] [--lines 19.6,21.8,29.0]

Each DIR holds the frf.json of `carvib run` at one dt (halving from one to the next).
With LINEAR_FRF_JSON (the exact linear FRF, `carvib frf --linear`) the error of each dt
against it is printed, and the order p = log2(e(h)/e(h/2)); with `-` instead, the
Richardson estimate from successive differences, p = log2(|H_h − H_h/2| / |H_h/2 − H_h/4|)
(complex H, so phase errors count too).
"""
import json
import math
import sys


def load(path):
    with open(path) as f:
        s = json.load(f)
    return {c["name"]: {round(fr, 6): complex(r, i) for fr, r, i in zip(c["frequency_hz"], c["re"], c["im"])}
            for c in s["channels"]}


def main(argv):
    args = [a for a in argv if not a.startswith("--")]
    opts = dict(a[2:].split("=", 1) for a in argv if a.startswith("--"))
    lin = None if args[0] == "-" else load(args[0])
    runs = [load(d + "/frf.json") for d in args[1:]]
    chans = opts.get("channels", "body_front_left,body_rear_left,engine_front_left").split(",")
    lines = [round(float(x), 6) for x in opts.get("lines", "19.6,21.8,29.0").split(",")]
    for ch in chans:
        for f in lines:
            hs = [r[ch][f] for r in runs]
            if lin is not None:
                ref = lin[ch][f]
                err = [abs(h - ref) / abs(ref) for h in hs]
                mag = [(abs(h) - abs(ref)) / abs(ref) for h in hs]
                p = [math.log2(err[i] / err[i + 1]) for i in range(len(err) - 1)]
                print(f"{ch:18s} {f:6.2f} Hz  |H| error " + " ".join(f"{100*m:+7.3f}%" for m in mag)
                      + "  complex error " + " ".join(f"{100*e:7.3f}%" for e in err)
                      + "  order " + " ".join(f"{x:5.2f}" for x in p))
            else:
                d = [abs(hs[i] - hs[i + 1]) / abs(hs[-1]) for i in range(len(hs) - 1)]
                p = [math.log2(d[i] / d[i + 1]) for i in range(len(d) - 1)]
                print(f"{ch:18s} {f:6.2f} Hz  |H| " + " ".join(f"{abs(h):.5f}" for h in hs)
                      + "  successive diff " + " ".join(f"{100*x:7.3f}%" for x in d)
                      + "  order " + " ".join(f"{x:5.2f}" for x in p))


if __name__ == "__main__":
    main(sys.argv[1:])
