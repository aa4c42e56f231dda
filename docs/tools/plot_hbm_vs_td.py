"""Plot the harmonic balance against the time-domain stepped sine at three levels.

    python3 docs/tools/plot_hbm_vs_td.py HBM_DIR TD_DIR CHANNEL OUT.png [TITLE]

HBM_DIR / TD_DIR: the `--levels 0.5,1,2` output directories of `carvib frf
--harmonic-balance` and `carvib run` (each with level_0.5, level_1, level_2). Top: |H1| of
CHANNEL per level (lines: HBM, markers: time domain); bottom: |H_hbm| / |H_td| − 1 where
the channel responds (> 5 % of its peak), with the ±3 % band of issue 26.
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def channel(path, name):
    for c in json.load(open(path))["channels"]:
        if c["name"] == name:
            return c["frequency_hz"], [abs(complex(r, i)) for r, i in zip(c["re"], c["im"])]
    raise SystemExit(f"{path}: no channel {name!r}")


def main(hbm, td, name, out, title=""):
    fig, (top, bot) = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for level, colour in (("0.5", "tab:blue"), ("1", "tab:orange"), ("2", "tab:green")):
        fh, hh = channel(f"{hbm}/level_{level}/frf.json", name)
        ft, ht = channel(f"{td}/level_{level}/frf.json", name)
        top.plot(fh, hh, color=colour, lw=1.2, label=f"HBM ×{level}")
        top.plot(ft, ht, "o", ms=2.5, color=colour, label=f"time domain ×{level}")
        td_of = {round(f, 6): h for f, h in zip(ft, ht)}
        peak = max(ht)
        pts = [(f, 100 * (h / td_of[round(f, 6)] - 1)) for f, h in zip(fh, hh)
               if round(f, 6) in td_of and td_of[round(f, 6)] > 0.05 * peak]
        bot.plot([p[0] for p in pts], [p[1] for p in pts], ".-", ms=3, lw=0.8, color=colour)
    top.set_yscale("log")
    top.set_ylabel(f"|H1| {name} [-]")
    top.legend(fontsize=7, ncol=3)
    top.grid(True, which="both", alpha=0.3)
    top.set_title(title or f"{name}: harmonic balance vs time-domain stepped sine")
    bot.axhspan(-3, 3, color="0.9")
    bot.set_ylabel("HBM / TD − 1 [%]")
    bot.set_xlabel("frequency [Hz]")
    bot.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(out, dpi=110)


if __name__ == "__main__":
    main(*sys.argv[1:])
