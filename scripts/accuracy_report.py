#!/usr/bin/env python3
"""Writes the accuracy report from the tables of `baryon bench all` (or of the
single suites): every table as markdown and a work-precision plot per suite,
error against run time, so that a user can choose the accuracy knobs.

Usage: accuracy_report.py BENCH_DIR out/report/accuracy.md
"""
import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def load(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def table(rows, cols=None):
    if not rows:
        return "(no rows)\n"
    cols = cols or list(rows[0].keys())
    out = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for r in rows:
        out.append("| " + " | ".join(r[c] for c in cols) + " |")
    return "\n".join(out) + "\n"


def f(x):
    try:
        return float(x)
    except ValueError:
        return float("nan")


def plot_gravity(rows, png):
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for n in sorted({int(r["n"]) for r in rows}):
        for opening, m in (("geometric", "o-"), ("relative", "s--")):
            sel = [r for r in rows if int(r["n"]) == n and r["opening"] == opening]
            if sel:
                ax.loglog([f(r["build_s"]) + f(r["walk_s"]) for r in sel], [f(r["err_p99"]) for r in sel], m,
                          label=f"N = {n}, {opening}")
    ax.set(xlabel="time per full force evaluation [s]", ylabel="99th percentile |da|/|a|",
           title="gravity: opening angle")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def plot_grouped(rows, png, x, y, group, title, xlabel, ylabel):
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for g in sorted({tuple(r[k] for k in group) for r in rows}):
        sel = [r for r in rows if tuple(r[k] for k in group) == g and f(r[y]) > 0]
        if sel:
            ax.loglog([f(r[x]) for r in sel], [f(r[y]) for r in sel], "o-", label=" ".join(g))
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(png, dpi=90)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bench", type=Path, help="the folder of `baryon bench all`'s tables")
    ap.add_argument("md", type=Path, help="the report to write, e.g. out/report/accuracy.md")
    a = ap.parse_args()
    bench, md = a.bench, a.md
    md.parent.mkdir(parents=True, exist_ok=True)
    plots = md.parent
    out = ["# Accuracy against run time", "",
           f"Made by `baryon bench all` from the tables in `{bench}`; each section is one suite, "
           "its table, and its work-precision plot (error against wall time on this machine's 2 cores).", ""]
    sections = [
        ("gravity.csv", "Gravity: tree force error against direct summation, per opening angle",
         lambda rows: plot_gravity(rows, plots / "accuracy_gravity.png"), "accuracy_gravity.png"),
        ("hydro.csv", "SPH: Sod L1 density error and Sedov radius/energy errors, per knob",
         lambda rows: plot_grouped(rows, plots / "accuracy_hydro.png", "wall_s", "error", ["case", "knob"],
                                   "SPH knobs", "wall time [s]", "error"), "accuracy_hydro.png"),
        ("cooling.csv", "Cooling: worst temperature error after 100 Myr against the RK4 reference",
         lambda rows: plot_grouped(rows, plots / "accuracy_cooling.png", "us_per_update", "worst_t_error",
                                   ["tabulated", "substep_change"], "cooling: kick length and substeps",
                                   "cost per particle update [us]", "worst relative T error"), "accuracy_cooling.png"),
        ("starformation.csv", "Star formation: formed over expected mass (Schmidt law) and its scatter",
         lambda rows: plot_grouped(rows, plots / "accuracy_starformation.png", "wall_s", "scatter",
                                   ["n_gas"], "star formation: N_g->*", "wall time [s]", "relative scatter"),
         "accuracy_starformation.png"),
        ("convergence.csv", "Galaxy at small N: profile L1 and stellar mass formed against the tightest run, per knob",
         lambda rows: plot_grouped([r for r in rows if f(r["profile_l1"]) > 0], plots / "accuracy_galaxy.png",
                                   "wall_s", "profile_l1", ["knob"], "galaxy: theta, eta, N",
                                   "wall time [s]", "surface-density L1 error"), "accuracy_galaxy.png"),
    ]
    for name, title, draw, png in sections:
        p = bench / name
        out.append(f"## {title}")
        out.append("")
        if not p.exists():
            out += [f"`{name}` is missing: its suite did not run.", ""]
            continue
        rows = load(p)
        draw(rows)
        out += [f"![{title}]({png})", "", table(rows), ""]
        txt = p.with_suffix(".txt")
        if txt.exists():
            out += ["```", txt.read_text().strip(), "```", ""]
    md.write_text("\n".join(out) + "\n")
    print(md)


if __name__ == "__main__":
    main()
