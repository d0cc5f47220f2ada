#!/usr/bin/env python3
"""The cost law of the fiducial galaxy: from a `baryon bench galaxy` table
(galaxy.csv, several N measured in one sitting), the wall time per simulated
Myr against the particle number, split into steps per Myr and wall time per
step, each fitted as a power of N (least squares in log-log), and the
gravity part per step against N log N.

  .venv/bin/python scripts/cost_law.py GALAXY_CSV [--out reports/bench/cost_law.txt]
"""
import argparse
import csv
import math
from pathlib import Path


def fit(xs, ys):
    """Least-squares slope and intercept of log y against log x."""
    lx = [math.log(x) for x in xs]
    ly = [math.log(y) for y in ys]
    n = len(lx)
    mx, my = sum(lx) / n, sum(ly) / n
    sxx = sum((a - mx) ** 2 for a in lx)
    sxy = sum((a - mx) * (b - my) for a, b in zip(lx, ly))
    slope = sxy / sxx
    return slope, my - slope * mx


def law(rows):
    """The table's lines: one per N, then the fitted exponents."""
    rows = sorted(rows, key=lambda r: int(r["particles"]))
    n = [int(r["particles"]) for r in rows]
    s_per_myr = [float(r["wall_s_per_myr"]) for r in rows]
    steps_per_myr = [int(r["steps"]) / float(r["sim_myr"]) for r in rows]
    s_per_step = [float(r["wall_s"]) / int(r["steps"]) for r in rows]
    grav_per_step = [float(r["gravity"]) * t for r, t in zip(rows, s_per_step)]
    sph_per_step = [float(r["hydro"]) * t for r, t in zip(rows, s_per_step)]
    out = [
        f"{'n/type':>8} {'particles':>9} {'s/Myr':>8} {'Myr/min':>8} {'steps/Myr':>9} {'ms/step':>8} "
        f"{'grav ms/step':>12} {'sph ms/step':>11} {'B/part':>7}"
    ]
    for r, a, b, c, g, h in zip(rows, s_per_myr, steps_per_myr, s_per_step, grav_per_step, sph_per_step):
        out.append(
            f"{int(r['n_per_type']):>8} {int(r['particles']):>9} {a:>8.3f} {60 / a:>8.1f} {b:>9.2f} "
            f"{1e3 * c:>8.1f} {1e3 * g:>12.1f} {1e3 * h:>11.1f} {float(r['peak_bytes_per_particle']):>7.0f}"
        )
    out.append("")
    if len(rows) < 2:
        out.append("one N only: no fit")
        return out
    e_total, _ = fit(n, s_per_myr)
    e_steps, _ = fit(n, steps_per_myr)
    e_step, _ = fit(n, s_per_step)
    e_grav, _ = fit(n, grav_per_step)
    e_sph, _ = fit(n, sph_per_step)
    nlogn = [x * math.log(x) for x in n]
    e_grav_nlogn, _ = fit(nlogn, grav_per_step)
    out += [
        f"wall time per simulated Myr ~ N^{e_total:.3f} (least squares over the {len(n)} rows, log-log)",
        f"  = steps per Myr ~ N^{e_steps:.3f} times wall time per step ~ N^{e_step:.3f}",
        f"gravity per step ~ N^{e_grav:.3f} (~ (N log N)^{e_grav_nlogn:.3f}; N log N is 1.0 in its own terms)",
        f"SPH per step ~ N^{e_sph:.3f}",
    ]
    # Successive exponents: where the law bends.
    for i in range(1, len(n)):
        e, _ = fit(n[i - 1 : i + 1], s_per_myr[i - 1 : i + 1])
        g, _ = fit(n[i - 1 : i + 1], grav_per_step[i - 1 : i + 1])
        out.append(f"  from {n[i - 1]} to {n[i]} particles: s/Myr ~ N^{e:.3f}, gravity per step ~ N^{g:.3f}")
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", type=Path, help="galaxy.csv of `baryon bench galaxy`")
    ap.add_argument("--out", type=Path, help="also write the table here")
    ap.add_argument("--title", default="", help="first line (what was run, where, when)")
    args = ap.parse_args()
    with open(args.csv) as f:
        rows = list(csv.DictReader(f))
    lines = ([args.title] if args.title else []) + law(rows)
    text = "\n".join(lines) + "\n"
    print(text, end="")
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()
