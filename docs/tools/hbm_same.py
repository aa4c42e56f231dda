#!/usr/bin/env python3
"""Compare two `carvib frf --harmonic-balance --levels ...` output folders (before/after a
change that must not move the results beyond round-off).

    python3 docs/tools/hbm_same.py BEFORE_DIR AFTER_DIR [--tol 1e-9]

Per level folder (level_*/hbm.json): every line's first-harmonic |H1| of every channel
(frf.json) within `tol` of that channel's peak |H1|; the same stick fractions (to 1e-9),
methods, stability verdicts, neutral multiplier counts, the same lines checked; the 2H
change and max |mu| reported with their largest differences. Exit status 1 when anything
differs beyond the tolerances, so it can gate a merge.
"""
import json
import math
import pathlib
import sys


def load(d):
    hbm = json.loads((d / "hbm.json").read_text())["level"]
    frf = json.loads((d / "frf.json").read_text())
    return hbm, frf


def mag(ch):
    # frf.json stores re/im per line (carvib's FRF format); fall back to "magnitude".
    if "re" in ch and "im" in ch:
        return [math.hypot(a, b) for a, b in zip(ch["re"], ch["im"])]
    return ch["magnitude"]


def compare(a, b, tol):
    (ha, fa), (hb, fb) = load(a), load(b)
    bad = []
    worst_h1 = 0.0
    top = max(max(mag(c)) for c in fa["channels"])
    for ca, cb in zip(fa["channels"], fb["channels"]):
        ma, mb = mag(ca), mag(cb)
        peak = max(ma)
        if peak < 1e-6 * top:
            # A channel that is zero by symmetry (e.g. the windscreen's centre under the
            # out-of-phase front excitation: |H1| ~ 1e-10 against ~1): its values are
            # round-off, so it is measured against the largest channel's peak.
            d = max(abs(x - y) for x, y in zip(ma, mb)) / top
            print(f"   {ca['name']}: peak {peak:.1e} (zero by symmetry), "
                  f"differs by {d:.1e} of the largest peak")
        else:
            d = max(abs(x - y) for x, y in zip(ma, mb)) / peak
        worst_h1 = max(worst_h1, d)
        if d > tol or len(ma) != len(mb):
            bad.append(f"{ca['name']}: |H1| differs by {d:.2e} of the peak")
    la, lb = ha["lines"], hb["lines"]
    if len(la) != len(lb):
        bad.append(f"{len(la)} against {len(lb)} lines")
    stuck = mu = 0.0
    for x, y in zip(la, lb):
        f = x["frequency_hz"]
        for key in ("method", "stable", "neutral_multipliers", "friction"):
            if x.get(key) != y.get(key):
                bad.append(f"{f} Hz: {key} {x.get(key)} against {y.get(key)}")
        s = max(abs(p - q) for p, q in zip(x["stuck_fraction"], y["stuck_fraction"]))
        stuck = max(stuck, s)
        if s > 1e-9:
            bad.append(f"{f} Hz: stuck fractions differ by {s}")
        if (x.get("max_multiplier") is None) != (y.get("max_multiplier") is None):
            bad.append(f"{f} Hz: Floquet checked on one side only")
        elif x.get("max_multiplier") is not None:
            mu = max(mu, abs(x["max_multiplier"] - y["max_multiplier"]))
    for key in ("harmonics_check_at_hz", "harmonics_checked_lines", "stability_checked_lines"):
        if ha.get(key) != hb.get(key):
            bad.append(f"{key} {ha.get(key)} against {hb.get(key)}")
    c2h = abs((ha.get("harmonics_check") or 0.0) - (hb.get("harmonics_check") or 0.0))
    print(
        f"{a.name}: {len(la)} lines, max |H1| diff {worst_h1:.2e} of the peak, "
        f"stuck {stuck:.1e}, max|mu| {mu:.1e}, 2H change {ha.get('harmonics_check'):.6e} "
        f"vs {hb.get('harmonics_check'):.6e} (diff {c2h:.1e}), "
        f"{'same' if not bad else 'DIFFERENT'}"
    )
    for m in bad[:20]:
        print("   ", m)
    return not bad


def main():
    args = sys.argv[1:]
    tol = 1e-9
    if "--tol" in args:
        i = args.index("--tol")
        tol = float(args[i + 1])
        del args[i : i + 2]
    if len(args) != 2:
        sys.exit(__doc__)
    before, after = map(pathlib.Path, args)
    levels = sorted(p.name for p in before.glob("level_*"))
    if not levels:
        sys.exit(f"{before}: no level_* folders (expected the output of --levels)")
    ok = True
    for name in levels:
        if not (after / name).is_dir():
            print(f"{after / name}: missing")
            ok = False
            continue
        ok &= compare(before / name, after / name, tol)
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
