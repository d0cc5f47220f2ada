#!/usr/bin/env python3
"""Work-precision plot of `baryon bench gravity`: p99 force error against time per
full force evaluation, one line per N, geometric and relative criteria.

Usage: plot_bench.py out/bench/gravity.csv out/bench/gravity.png
"""
import csv
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def plot(rows, png):
    fig, ax = plt.subplots(figsize=(7, 5))
    ns = sorted({int(r["n"]) for r in rows})
    for n in ns:
        for opening, marker in (("geometric", "o-"), ("relative", "s--")):
            sel = [r for r in rows if int(r["n"]) == n and r["opening"] == opening]
            if not sel:
                continue
            t = [float(r["build_s"]) + float(r["walk_s"]) for r in sel]
            e = [float(r["err_p99"]) for r in sel]
            ax.loglog(t, e, marker, label=f"N = {n:g}, {opening}")
            for r, x, y in zip(sel, t, e):
                tag = r["theta"] if opening == "geometric" else r["alpha"]
                ax.annotate(tag, (x, y), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axhline(0.01, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("build + walk time per full force evaluation [s]")
    ax.set_ylabel("p99 relative force error vs direct sum")
    ax.set_title("baryon tree gravity: error against run time (Plummer sphere)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(png, dpi=120)


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    plot(load(sys.argv[1]), sys.argv[2])


if __name__ == "__main__":
    main()
