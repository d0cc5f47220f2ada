#!/usr/bin/env python3
"""The seed's chapter 5 side by side: runs the Sb galaxy for alpha_fb in
{0, 0.01, 0.1, 0.4}, with H2 (config/sb_galaxy.toml) and without
(config/sb_galaxy_no_h2.toml), plus a scan of the UV scaling factor (fig. 5.9),
then writes out/report/sb_galaxy.md with its plots and the seed's four findings
checked with numbers:

  1. the SFR decreases with alpha_fb;
  2. the gas is depleted faster with H2;
  3. more star formation in the outer disc (R > 10 kpc) with H2 than without;
  4. the H2 surface density tracks the SFR better than HI (KS diagram).

One command (runs that already reached their end are not redone):
  .venv/bin/python scripts/sb_galaxy_report.py [--n 10000] [--end 500] [--jobs 2]
  .venv/bin/python scripts/sb_galaxy_report.py --report-only   # just the report

Or the report of a branched run of the grid (`baryon run
config/sb_galaxy_grid.toml`: the eight runs as variants of one run, each
folder named by its variant; which run a variant is comes from its own
config.toml):
  .venv/bin/python scripts/sb_galaxy_report.py --grid out/sb_galaxy_grid [--out DIR]
"""
import argparse
import csv
import os
import shutil
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np



def project_root():
    """The baryon checkout whose config/ the runs use: $BARYON_ROOT, else the
    repository this module is in, else the working directory."""
    if os.environ.get("BARYON_ROOT"):
        return Path(os.environ["BARYON_ROOT"])
    here = Path(__file__).resolve().parents[1]
    return here if (here / "config" / "sb_galaxy.toml").exists() else Path.cwd()


ROOT = project_root()
try:  # installed as baryon_tools, or run from scripts/
    from . import plot_run
except ImportError:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import plot_run  # noqa: E402

ALPHAS = [0.0, 0.01, 0.1, 0.4]
# The seed tunes the UV factor (ch. 5 3.1); its f_H2 is logarithmic in it, so the
# scan spans seven decades.
UV_SCALES = [1e-5, 1e-4, 1e-3, 0.05, 0.5, 5.0, 50.0]


def baryon_bin():
    """$BARYON_BIN, else the release build in the cargo target, else `baryon` on PATH."""
    if os.environ.get("BARYON_BIN"):
        return os.environ["BARYON_BIN"]
    target = os.environ.get("CARGO_TARGET_DIR", str(Path.home() / ".cache/baryon-target"))
    built = Path(target) / "release" / "baryon"
    return str(built) if built.exists() else (shutil.which("baryon") or str(built))


def softening(n):
    """Seed eq. 5.14: 100 pc at 1.2 million particles, scaled as N^(-1/3)."""
    return 0.1 * (3 * n / 1.2e6) ** (-1.0 / 3.0)


def runs(args):
    """(name, config, extra --set values, end time) of every run."""
    out = []
    # Pairs with and without H2 next to each other, so that a report made
    # before everything has run compares like with like; the first seed's
    # grid first, then each further seed's (named NAME_sSEED).
    for k, seed in enumerate(args.seeds):
        for a in ALPHAS:
            for h2 in (True, False):
                name = f"{'h2' if h2 else 'noh2'}_afb{a:g}" + (f"_s{seed}" if k else "")
                cfg = "config/sb_galaxy.toml" if h2 else "config/sb_galaxy_no_h2.toml"
                sets = [f"feedback.efficiency={a}"] + ([f"scene.seed={seed}"] if k else [])
                out.append((name, cfg, sets, args.end))
    for uv in UV_SCALES:
        out.append((f"uv{uv:g}", "config/sb_galaxy.toml",
                    [f"h2.uv_scale={uv}", "feedback.efficiency=0.01", "output.snapshot_every_myr=0",
                     "output.galaxy_tables=false"], args.uv_end))
    return out


def grid_runs(grid):
    """The runs of a branched grid's folder: report name -> (folder, end
    time), from each variant's config.toml (alpha_fb and whether H2 is on)."""
    import tomllib

    manifest = tomllib.loads((grid / "branches.toml").read_text())
    out = {}
    for v in manifest["variant"]:
        d = grid / v["name"]
        cfg = tomllib.loads((d / "config.toml").read_text())
        a = cfg["feedback"]["efficiency"]
        h2 = "h2" in cfg["scene"]["modules"]
        out[f"{'h2' if h2 else 'noh2'}_afb{a:g}"] = (d, cfg["time"]["end_myr"], cfg["ic"].get("n_per_type"))
    return out


def t_reached(d):
    try:
        with open(d / "stats.csv") as f:
            rows = [r for r in csv.DictReader(f) if r.get("wall_s")]
        return float(rows[-1]["t_myr"]) if rows else 0.0
    except (OSError, KeyError, ValueError, IndexError):
        return 0.0


def run_one(spec, args):
    name, cfg, sets, end = spec
    d = args.out / "runs" / name
    if t_reached(d) >= end * (1 - 1e-9):
        return name, "kept"
    # The KS tables every 10 Myr: the seed pools 50 times from 200 to 700 Myr.
    common = [f"ic.n_per_type={args.n}", f"gravity.softening_kpc={softening(args.n):.4f}",
              f"time.end_myr={end}", "live.enabled=false", "output.mcap=false", "output.rerun=false",
              "output.tables_every_myr=10"]
    cmd = [baryon_bin(), "run", cfg, "--quiet", "--out", str(d)]
    resume = (d / "checkpoint.bin").exists() and t_reached(d) > 0
    if resume:
        cmd = [baryon_bin(), "run", "--resume", str(d), "--quiet", "--set", f"time.end_myr={end}"]
    else:
        for s in common + sets:
            cmd += ["--set", s]
    env = dict(os.environ, RAYON_NUM_THREADS=str(args.threads))
    t0 = time.time()
    with open(args.out / "runs" / f"{name}.log", "a") as log:
        subprocess.run(cmd, cwd=ROOT, env=env, stderr=log, check=True)
    return name, f"ran in {time.time() - t0:.0f} s"


def mean_between(t, y, t0, t1):
    sel = (t >= t0) & (t <= t1)
    return float(np.mean(y[sel])) if sel.any() else float("nan")


def ks_correlations(d):
    """Pearson correlation of log Sigma_SFR with log Sigma_H2 and with log
    Sigma_HI over the polar-grid cells that form stars, the table times from
    200 to 700 Myr pooled (the seed's 50; all after the first in shorter runs)."""
    p = d / "diagnostics" / "ks.csv"
    if not p.exists():
        return float("nan"), float("nan"), 0
    k = plot_run.read_csv(p)
    if not k:
        return float("nan"), float("nan"), 0
    # The seed's window, 200 to 700 Myr, where the run reaches it; else every
    # time after the first.
    window = (k["t_myr"] >= 200) & (k["t_myr"] <= 700)
    if not window.any():
        window = k["t_myr"] > 0
    sel = window & (k["sigma_sfr"] > 0)
    out = []
    for col in ("sigma_h2", "sigma_hi"):
        ok = sel & (k[col] > 0)
        if ok.sum() < 5:
            out.append(float("nan"))
        else:
            out.append(float(np.corrcoef(np.log10(k[col][ok]), np.log10(k["sigma_sfr"][ok]))[0, 1]))
    return out[0], out[1], int(sel.sum())


def outer_new_stars(d):
    """Mass of the stars formed at R > 10 kpc and of all stars formed [Msun]:
    by birth radius from diagnostics/births.csv over the first Gyr (the seed's
    count, ch. 5 3.3); for runs without it, by position at the last snapshot
    from the new-star surface density profile."""
    b = d / "diagnostics" / "births.csv"
    if b.exists():
        rows = plot_run.read_csv(b)
        if rows and len(rows["t_birth_myr"]):
            first_gyr = rows["t_birth_myr"] <= 1000.0
            m = rows["mass_msun"][first_gyr]
            return float(m[rows["r_kpc"][first_gyr] > 10.0].sum()), float(m.sum())
    p = d / "diagnostics" / "profiles.csv"
    if not p.exists():
        return float("nan"), float("nan")
    pr = plot_run.read_csv(p)
    if not pr:
        return float("nan"), float("nan")
    q, t0 = plot_run.at_time(pr, pr["t_myr"].max())
    area_pc2 = np.pi * (q["r_out_kpc"] ** 2 - q["r_in_kpc"] ** 2) * 1e6
    m = q["sigma_new_stars"] * area_pc2
    return float(m[q["r_in_kpc"] >= 10.0].sum()), float(m.sum())


# 1 km/s/kpc in rad/Myr.
KMS_KPC_RAD_MYR = 1.0227e-3


def pattern_speeds(d):
    """Pattern speeds of the stars' m = 2 mode [km/s/kpc] from
    diagnostics/fourier_m2.csv: per annulus the slope of the unwrapped phase
    (phi = arctan(a/b), twice the position angle) over the seed's window,
    0.5-2.5 Gyr, where the run reaches it, else over its second half; the
    bar (annuli inside 4 kpc) and the spiral (5-10 kpc) as amplitude-weighted
    means. Returns (bar, spiral, window (t0, t1)), NaN where not measured."""
    p = d / "diagnostics" / "fourier_m2.csv"
    nan = (float("nan"), float("nan"), (float("nan"), float("nan")))
    if not p.exists():
        return nan
    f = plot_run.read_csv(p)
    if not f or not len(f["t_myr"]):
        return nan
    stars = np.array([str(c) == "stars" for c in f["component"]])
    t_all = f["t_myr"][stars]
    t_end = float(t_all.max())
    t0, t1 = (500.0, min(2500.0, t_end)) if t_end >= 600.0 else (0.5 * t_end, t_end)
    out = {"bar": [], "spiral": []}
    for r_in in np.unique(f["r_in_kpc"][stars]):
        sel = stars & (f["r_in_kpc"] == r_in) & (f["t_myr"] >= t0) & (f["t_myr"] <= t1)
        if sel.sum() < 5:
            continue
        t, phi, amp = f["t_myr"][sel], np.unwrap(f["phase_rad"][sel]), f["amplitude"][sel]
        omega = np.polyfit(t, phi, 1)[0] / 2.0 / KMS_KPC_RAD_MYR
        r_out = float(f["r_out_kpc"][sel][0])
        if r_out <= 4.0:
            out["bar"].append((omega, float(amp.mean())))
        elif r_in >= 5.0 and r_out <= 10.0:
            out["spiral"].append((omega, float(amp.mean())))

    def weighted(v):
        if not v:
            return float("nan")
        w = np.array([a for _, a in v])
        return float(np.sum(w * np.array([o for o, _ in v])) / w.sum())
    return weighted(out["bar"]), weighted(out["spiral"]), (t0, t1)


def relative(a, b):
    """(a - b) / b, NaN where b is 0 (nothing to compare with yet)."""
    return (a - b) / b if b else float("nan")


def verdict(holds, difference, noise, seeds=1):
    """'holds' / 'does not hold', or 'no difference at this resolution' when
    the relative difference is below the noise: with several random seeds
    the measured scatter (twice the standard error of the difference), with
    one a fixed threshold (said so)."""
    if not np.isfinite(difference):
        return "not measured (run incomplete)"
    if abs(difference) < noise:
        why = (f"within twice the scatter of {seeds} seeds, {noise:.2%}" if seeds > 1
               else f"within the {noise:.0%} threshold; one seed per run")
        return f"no difference at this resolution ({difference:+.2%}, {why})"
    return "holds" if holds else "does not hold"


def over_seeds(data, name, metric):
    """`metric(entry)` for the run `name` and its other seeds (NAME_sSEED):
    (mean, standard error of the mean, number of seeds); NaN when none ran."""
    vals = [metric(v) for k, v in data.items() if k == name or k.startswith(name + "_s")]
    vals = [v for v in vals if np.isfinite(v)]
    if not vals:
        return float("nan"), float("nan"), 0
    err = float(np.std(vals, ddof=1) / np.sqrt(len(vals))) if len(vals) > 1 else float("nan")
    return float(np.mean(vals)), err, len(vals)


def compared(data, k1, k2, metric, threshold):
    """The mean of `metric` over the seeds of runs k1 and k2, their relative
    difference, the noise it is judged against (twice the standard error of
    the difference, relative; `threshold` with one seed) and the seeds."""
    (m1, e1, n1), (m2, e2, n2) = over_seeds(data, k1, metric), over_seeds(data, k2, metric)
    n = min(n1, n2)
    noise = 2.0 * np.hypot(e1, e2) / abs(m2) if n > 1 and m2 else threshold
    return m1, m2, relative(m1, m2), noise, n


def report(args):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rd = args.out
    rd.mkdir(parents=True, exist_ok=True)
    runs_dir = rd / "runs"
    if args.grid:
        folders = {name: (d, end) for name, (d, end, _) in grid_runs(args.grid).items()}
    else:
        folders = {name: (runs_dir / name, end) for name, _, _, end in runs(args)}
    data = {}
    for name, (d, end) in folders.items():
        if (d / "stats.csv").exists():
            s = plot_run.read_csv(d / "stats.csv")
            if s:
                ok = np.array([str(w) != "nan" for w in s["wall_s"]])
                data[name] = ({k: v[ok] for k, v in s.items()}, d, end)
    lines = ["# The Sb galaxy: the seed's chapter 5 at the live resolution", ""]
    how = f"--grid {args.grid}" if args.grid else f"--n {args.n} --end {args.end}"
    lines.append(f"Produced by `scripts/sb_galaxy_report.py {how}`: "
                 f"3 x {args.n} particles (the seed: 3 x 400 000), softening {softening(args.n) * 1000:.0f} pc "
                 "(eq. 5.14), the fiducial parameters of `config/sb_galaxy.toml` (c* = 0.1, n_H,min = 0.1 cm^-3, "
                 "N_g->* = 4, floor 100 K, kinetic momentum feedback, H2 with UV x 50) and "
                 "`config/sb_galaxy_no_h2.toml` (metal cooling only), after the 300 Myr gravity-only relaxation.")
    lines.append("")
    lines.append("| run | reached [Myr] | mean SFR 50-end [Msun/yr] | gas mass end / start | H2 fraction end | cold fraction end |")
    lines.append("|---|---|---|---|---|---|")
    for name, (s, d, end) in data.items():
        t = s["t_myr"]
        lines.append(
            f"| {name} | {t[-1]:.0f} / {end:.0f} | {mean_between(t, s['sfr_10myr_msun_per_yr'], 50, t[-1]):.3f} | "
            f"{s['gas_mass_msun'][-1] / s['gas_mass_msun'][0]:.3f} | {s['h2_fraction'][-1]:.4f} | "
            f"{s['cold_fraction'][-1]:.3f} |")
    lines.append("")
    # Plots: SFR and gas mass against time, H2 fraction (UV scan).
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    colours = dict(zip(ALPHAS, ["tab:blue", "tab:orange", "tab:green", "tab:red"]))
    for name, (s, d, end) in data.items():
        # The first seed's runs (the others are NAME_sSEED).
        if name.startswith("uv") or "_s" in name:
            continue
        a = float(name.split("afb")[1])
        ls = "-" if name.startswith("h2") else "--"
        ax[0].plot(s["t_myr"], s["sfr_10myr_msun_per_yr"], ls, color=colours[a], label=name)
        ax[1].plot(s["t_myr"], s["gas_mass_msun"], ls, color=colours[a], label=name)
    for name, (s, d, end) in data.items():
        if name.startswith("uv"):
            ax[2].semilogy(s["t_myr"], np.maximum(s["h2_fraction"], 1e-6), label=f"UV x {name[2:]}")
    ax[0].set(xlabel="t [Myr]", ylabel="SFR (10 Myr) [Msun/yr]", title="SFR (fig. 5.15); solid: H2, dashed: no H2")
    ax[1].set(xlabel="t [Myr]", ylabel="gas mass [Msun]", title="gas mass (fig. 5.15)")
    ax[2].set(xlabel="t [Myr]", ylabel="global H2 mass fraction", title="UV scaling, alpha_fb = 0.01 (fig. 5.9)")
    for a in ax:
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(rd / "sfr_gas_h2.png", dpi=90)
    plt.close(fig)
    lines += ["![SFR, gas mass and H2 fraction](sfr_gas_h2.png)", ""]

    # Finding 1: SFR decreasing with alpha_fb.
    lines.append("## 1. The SFR decreases with the feedback efficiency")
    for tag in ("h2", "noh2"):
        vals = []
        for a in ALPHAS:
            k = f"{tag}_afb{a:g}"
            if k in data:
                s = data[k][0]
                vals.append((a, mean_between(s["t_myr"], s["sfr_10myr_msun_per_yr"], 50, s["t_myr"][-1])))
        if len(vals) >= 2:
            mono = all(vals[i][1] >= vals[i + 1][1] for i in range(len(vals) - 1)) and all(
                np.isfinite(v) for _, v in vals)
            txt = ", ".join(f"alpha_fb = {a:g}: {v:.3f}" for a, v in vals)
            lines.append(f"- {'with' if tag == 'h2' else 'without'} H2, mean SFR from 50 Myr to the end [Msun/yr]: {txt} "
                         f"-> **{'holds' if mono else 'does not hold'}** (monotonic decrease).")
    lines.append("")
    # Finding 2: faster gas depletion with H2.
    lines.append("## 2. The gas is depleted faster with H2")
    for a in ALPHAS:
        k1, k2 = f"h2_afb{a:g}", f"noh2_afb{a:g}"
        if k1 in data and k2 in data:
            t = min(v[0]["t_myr"][-1] for k, v in data.items()
                    if k in (k1, k2) or k.startswith(k1 + "_s") or k.startswith(k2 + "_s"))

            def gas_left(v, t=t):
                s = v[0]
                return np.interp(t, s["t_myr"], s["gas_mass_msun"]) / s["gas_mass_msun"][0]
            g1, g2, diff, noise, n = compared(data, k1, k2, gas_left, 0.01)
            v = verdict(g1 < g2, diff, noise, n)
            lines.append(f"- alpha_fb = {a:g}: gas left at {t:.0f} Myr {g1:.4f} with H2, {g2:.4f} without "
                         f"({n} seed{'s' if n > 1 else ''}) -> **{v}**.")
    lines.append("")
    # Finding 3: outer-disc star formation.
    lines.append("## 3. More star formation in the outer disc (R > 10 kpc) with H2")
    for a in ALPHAS:
        k1, k2 = f"h2_afb{a:g}", f"noh2_afb{a:g}"
        if k1 in data and k2 in data:
            def outer(v):
                o, t = outer_new_stars(v[1])
                return o / t if t > 0 else float("nan")
            f1, f2, diff, noise, n = compared(data, k1, k2, outer, 0.05)
            how = ("born at R > 10 kpc (births.csv, first Gyr)"
                   if (data[k1][1] / "diagnostics" / "births.csv").exists() else "at R > 10 kpc at the last snapshot")
            lines.append(f"- alpha_fb = {a:g}: share of the new stars {how}: {f1:.1%} with H2, {f2:.1%} without "
                         f"({n} seed{'s' if n > 1 else ''}) -> **{verdict(f1 > f2, diff, noise, n)}**.")
    lines.append("")
    # Finding 4: KS correlations.
    lines.append("## 4. H2 tracks the SFR better than HI (Kennicutt-Schmidt grid, 40 x 20 cells)")
    for a in ALPHAS:
        k1 = f"h2_afb{a:g}"
        if k1 in data:
            r_h2, r_hi, n = ks_correlations(data[k1][1])
            lines.append(f"- alpha_fb = {a:g}: correlation of log Sigma_SFR with log Sigma_H2 {r_h2:.3f}, "
                         f"with log Sigma_HI {r_hi:.3f} over {n} star-forming cells (all snapshots) -> "
                         f"**{verdict(r_h2 > r_hi, r_h2 - r_hi, 0.05)}**.")
    lines.append("")
    # Pattern speeds (seed ch. 5 2.2: bar 31, stellar spiral 20 km/s/kpc over
    # 0.5-2.5 Gyr at alpha_fb = 1%).
    lines.append("## 5. Pattern speeds of the stellar m = 2 mode (alpha_fb = 0.01)")
    for k in ("h2_afb0.01", "noh2_afb0.01"):
        if k in data:
            bar, spiral, (t0, t1) = pattern_speeds(data[k][1])
            lines.append(f"- {k}: bar (R < 4 kpc) {bar:.1f} km/s/kpc, spiral (5-10 kpc) {spiral:.1f} km/s/kpc, "
                         f"phase slopes over {t0:.0f}-{t1:.0f} Myr (the seed: 31 and 20 km/s/kpc over 0.5-2.5 Gyr).")
    lines.append("")
    h2_end = [data[k][0]["h2_fraction"][-1] for k in data if k.startswith("h2_")]
    scan = sorted((float(k[2:]), data[k][0]["h2_fraction"][-1]) for k in data if k.startswith("uv"))
    if h2_end:
        lines += ["## Reading", "",
                  f"The runs with H2 end with a global H2 mass fraction of {min(h2_end):.4f}-{max(h2_end):.4f}, "
                  "where the seed's fig. 5.9 has tens of percent at 3 x 400 000 particles. The UV scan at "
                  "alpha_fb = 0.01 (final H2 fraction per h2.uv_scale: "
                  + ", ".join(f"{uv:g}: {f:.3f}" for uv, f in scan)
                  + ") shows how far the seed's tuning of the factor (ch. 5 3.1) has to go: f_H2 is "
                  "logarithmic in it, since chi enters KMT through ln(1 + ...).", ""]
    # Per-run diagnostic plots for the fiducial pair.
    for k in ("h2_afb0.01", "noh2_afb0.01"):
        if k in data:
            written = plot_run.plot(data[k][1])
            lines.append(f"## Diagnostics of {k}")
            for w in written:
                rel = os.path.relpath(data[k][1] / "plots" / w, rd)
                lines.append(f"![{k} {w}]({rel})")
            lines.append("")
    (rd / "sb_galaxy.md").write_text("\n".join(lines) + "\n")
    return rd / "sb_galaxy.md"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=10000, help="particles per type (default 10000)")
    ap.add_argument("--end", type=float, default=500.0, help="simulated time of the main runs [Myr]")
    ap.add_argument("--uv-end", type=float, default=60.0, help="simulated time of the UV scan [Myr]")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once (default 2)")
    ap.add_argument("--seeds", type=lambda v: [int(x) for x in v.split(",")], default=[42],
                    help="random seeds of the grid, comma-separated (default 42: the scenes' own); "
                         "the findings are judged against their scatter")
    ap.add_argument("--threads", type=int, default=1, help="threads per run (default 1)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "report")
    ap.add_argument("--report-only", action="store_true", help="only write the report from what has run")
    ap.add_argument("--grid", type=Path, help="report on this branched run of config/sb_galaxy_grid.toml")
    args = ap.parse_args()
    if args.grid:
        n = {n for _, _, n in grid_runs(args.grid).values()}
        args.n = n.pop() if len(n) == 1 and None not in n else args.n
        args.report_only = True
    (args.out / "runs").mkdir(parents=True, exist_ok=True)
    if not args.report_only:
        with ThreadPoolExecutor(args.jobs) as ex:
            for name, what in ex.map(lambda s: run_one(s, args), runs(args)):
                print(f"{name}: {what}", flush=True)
    print(report(args))


if __name__ == "__main__":
    sys.exit(main())
