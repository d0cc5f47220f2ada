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
  ... --keep-data reports/sb_galaxy/data    # each finished run's small outputs kept
  ... --from-data reports/sb_galaxy/data    # the report from them, nothing run

Or the report of a branched run of the grid (`baryon run
config/sb_galaxy_grid.toml`: the eight runs as variants of one run, each
folder named by its variant; which run a variant is comes from its own
config.toml):
  .venv/bin/python scripts/sb_galaxy_report.py --grid out/sb_galaxy_grid [--out DIR]
"""
import argparse
import csv
import os
import re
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


# The seed's ch. 5 section 6 variants, with H2 (name, --set values, factor on
# the particle number): the resolution ladder at alpha_fb = 0.1 (6.1: x 1/2
# and x 2, the softening from eq. 5.14), the star-formation threshold
# n_H,min = 10 cm^-3 (6.2: at a low and a high alpha_fb), the decoupled and
# the thermal feedback at alpha_fb = 0.1 (6.3: decoupled for at most 10 Myr or
# until n_H < 0.1; cooling off for 30 Myr, the config's defaults).
VARIANTS = [
    ("h2_afb0.1_nhalf", ["feedback.efficiency=0.1"], 0.5),
    ("h2_afb0.01_nmin10", ["feedback.efficiency=0.01", "star_formation.threshold_nh_cm3=10"], 1.0),
    ("h2_afb0.1_nmin10", ["feedback.efficiency=0.1", "star_formation.threshold_nh_cm3=10"], 1.0),
    ("h2_afb0.1_decoupled", ["feedback.efficiency=0.1", 'feedback.model="kinetic_decoupled"'], 1.0),
    ("h2_afb0.1_thermal", ["feedback.efficiency=0.1", 'feedback.model="thermal"'], 1.0),
    ("h2_afb0.1_ndouble", ["feedback.efficiency=0.1"], 2.0),
]


# The resolution ladder of the alpha_fb = 1% pair (issue 46: "as fine as the
# findings need"), with --ladder: (name, config, --set values, factor on the
# particle number), the softening from eq. 5.14 as for every run.
LADDER = [
    ("h2_afb0.01_x4", "config/sb_galaxy.toml", ["feedback.efficiency=0.01"], 4.0),
    ("noh2_afb0.01_x4", "config/sb_galaxy_no_h2.toml", ["feedback.efficiency=0.01"], 4.0),
]


def runs(args):
    """(name, config, extra --set values, end time, particles per type) of
    every run, in the order they run: the first seed's grid, the variants,
    the further seeds' grids, the UV scan (with --uv-scan)."""
    out = []

    def grid(k, seed):
        # Pairs with and without H2 next to each other, so that a report
        # made before everything has run compares like with like; each
        # further seed's grid (at --seed-alphas) named NAME_sSEED.
        for a in (ALPHAS if k == 0 else args.seed_alphas):
            for h2 in (True, False):
                name = f"{'h2' if h2 else 'noh2'}_afb{a:g}" + (f"_s{seed}" if k else "")
                cfg = "config/sb_galaxy.toml" if h2 else "config/sb_galaxy_no_h2.toml"
                sets = [f"feedback.efficiency={a}"] + ([f"scene.seed={seed}"] if k else [])
                out.append((name, cfg, sets, args.end, args.n))
    grid(0, args.seeds[0])
    if args.variants:
        for name, sets, f in VARIANTS:
            out.append((name, "config/sb_galaxy.toml", sets, args.end, int(round(args.n * f))))
    if getattr(args, "ladder", False):
        for name, cfg, sets, f in LADDER:
            out.append((name, cfg, sets, args.end, int(round(args.n * f))))
    for k, seed in enumerate(args.seeds[1:], 1):
        grid(k, seed)
    if args.uv_scan:
        for uv in UV_SCALES:
            out.append((f"uv{uv:g}", "config/sb_galaxy.toml",
                        [f"h2.uv_scale={uv}", "feedback.efficiency=0.01", "output.snapshot_every_myr=0",
                         "output.galaxy_tables=false"], args.uv_end, args.n))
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
    name, cfg, sets, end, n = spec
    d = args.out / "runs" / name
    if t_reached(d) >= end * (1 - 1e-9):
        return name, "kept"
    # The KS tables every 10 Myr: the seed pools 50 times from 200 to 700 Myr.
    # A checkpoint every 3 minutes: an interrupted grid loses little.
    common = [f"ic.n_per_type={n}", f"gravity.softening_kpc={softening(n):.4f}",
              f"time.end_myr={end}", "live.enabled=false", "output.mcap=false", "output.rerun=false",
              "output.tables_every_myr=10", "output.checkpoint_every_minutes=3"]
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


# What a run keeps for the report to be rebuilt without it (`--keep-data`,
# `--from-data`): its small outputs, not the snapshots, recordings or
# checkpoint.
KEPT = ("config.toml", "stats.csv", "births.csv")


def kept_files(d):
    """The run folder `d`'s files a data archive holds, sorted: `KEPT` and
    every diagnostics table."""
    files = [d / f for f in KEPT if (d / f).is_file()]
    if (d / "diagnostics").is_dir():
        files += sorted(p for p in (d / "diagnostics").rglob("*.csv") if p.is_file())
    return files


def keep_data(d, dest):
    """Writes the small outputs of run folder `d` to `dest` (NAME.tar.xz),
    reproducibly: sorted entries, no owner, time 0, so the same data give
    the same bytes (git stores one copy)."""
    import io
    import lzma
    import tarfile

    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.GNU_FORMAT) as tar:
        for f in kept_files(d):
            info = tarfile.TarInfo(f.relative_to(d).as_posix())
            data = f.read_bytes()
            info.size, info.mtime, info.mode = len(data), 0, 0o644
            tar.addfile(info, io.BytesIO(data))
    dest.parent.mkdir(parents=True, exist_ok=True)
    packed = lzma.compress(buf.getvalue(), preset=9)
    if not dest.exists() or dest.read_bytes() != packed:
        dest.write_bytes(packed)
    return dest


def unpack_data(archive, d):
    """Extracts a `keep_data` archive into run folder `d` (its files replaced)."""
    import io
    import lzma
    import tarfile

    d.mkdir(parents=True, exist_ok=True)
    with tarfile.open(fileobj=io.BytesIO(lzma.decompress(archive.read_bytes()))) as tar:
        for m in tar.getmembers():
            if not m.isfile() or m.name.startswith("/") or ".." in Path(m.name).parts:
                raise ValueError(f"{archive}: unexpected member {m.name}")
            out = d / m.name
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(tar.extractfile(m).read())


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


# Below: the metrics each finding reads, then the report. Every metric is a
# function of one run's folder (stats.csv and diagnostics/*.csv) and returns
# NaN where the run has not reached what it needs.

NAN = float("nan")
# The seed's figures of the disc are drawn at 0.5 Gyr.
T_FIG = 500.0


def table(d, name):
    p = d / "diagnostics" / name
    return plot_run.read_csv(p) if p.exists() else {}


def at(d, name, t):
    """The rows of a diagnostics table at the table time closest to t, if
    that time is within 10 Myr of t (else empty)."""
    tab = table(d, name)
    if not tab or not len(tab["t_myr"]):
        return {}, NAN
    q, t0 = plot_run.at_time(tab, t)
    return (q, t0) if abs(t0 - t) <= 10.0 else ({}, NAN)


def transition(d, t):
    """(central Sigma_H2 / Sigma_HI (R < 0.5 kpc), R and Sigma_gas [Msun/pc^2]
    of the first annulus outwards where Sigma_H2 < Sigma_HI after an
    H2-dominated one) at time t; NaN where not reached or never H2-dominated."""
    q, _ = at(d, "profiles.csv", t)
    if not q:
        return NAN, NAN, NAN
    order = np.argsort(q["r_in_kpc"])
    h2, hi, gas, r = (q[k][order] for k in ("sigma_h2", "sigma_hi", "sigma_gas", "r_in_kpc"))
    centre = h2[0] / hi[0] if hi[0] > 0 else float("inf")
    dominated = False
    for k in range(len(r)):
        if h2[k] >= hi[k]:
            dominated = True
        elif dominated:
            return centre, float(r[k]), float(gas[k])
    return centre, NAN, NAN


def outer_share(d):
    """Share of the stars formed in the first Gyr born at R > 10 kpc."""
    o, t = outer_new_stars(d)
    return o / t if t > 0 else NAN


def inner_mass(d):
    """Stellar mass formed in the first Gyr at R < 5 kpc [Msun] (births.csv)."""
    b = table(d, "births.csv")
    if not b or not len(b["t_birth_myr"]):
        return NAN
    sel = (b["t_birth_myr"] <= 1000.0) & (b["r_kpc"] < 5.0)
    return float(b["mass_msun"][sel].sum())


def mean_sfr(v):
    s = v[0]
    return mean_between(s["t_myr"], s["sfr_10myr_msun_per_yr"], 50, s["t_myr"][-1])


def mean_cold(v):
    """Mean cold (< 1000 K) gas fraction from 50 Myr to the end (fig. 5.13)."""
    s = v[0]
    return mean_between(s["t_myr"], s["cold_fraction"], 50, s["t_myr"][-1])


def gas_left_at(t):
    def f(v):
        s = v[0]
        if s["t_myr"][-1] < t - 1e-6:
            return NAN
        return float(np.interp(t, s["t_myr"], s["gas_mass_msun"]) / s["gas_mass_msun"][0])
    return f


def stars_formed(v):
    """Stellar mass formed by the end [Msun] (stats.csv)."""
    return float(v[0]["new_star_mass_msun"][-1])


def h2_mean(v, t0=100.0):
    """Mean global H2 fraction from t0 to the end."""
    s = v[0]
    return mean_between(s["t_myr"], s["h2_fraction"], t0, s["t_myr"][-1])


def annulus_mean(d, t, col, r_min=0.0):
    """`col` of vertical.csv at time t averaged over the annuli at R >= r_min
    [kpc], weighted by their gas mass (profiles.csv at the same time)."""
    q, t0 = at(d, "vertical.csv", t)
    p, _ = at(d, "profiles.csv", t0 if np.isfinite(t0) else t)
    if not q or not p:
        return NAN
    w = {float(r_in): s * (r_out ** 2 - r_in ** 2)
         for r_in, r_out, s in zip(p["r_in_kpc"], p["r_out_kpc"], p["sigma_gas"])}
    sel = (q["r_in_kpc"] >= r_min) & np.isfinite(q[col])
    ws = np.array([w.get(float(r), 0.0) for r in q["r_in_kpc"][sel]])
    return float(np.sum(ws * q[col][sel]) / ws.sum()) if ws.sum() > 0 else NAN


def outer_vertical(d, t, col):
    """`col` of vertical.csv over the annuli at R >= 10 kpc, mass-weighted."""
    return annulus_mean(d, t, col, 10.0)


def beyond_1kpc(d, t):
    """Gas mass fraction more than 1 kpc from the plane over the whole disc
    (fig. 5.23), from each annulus' fraction weighted by its gas mass."""
    return annulus_mean(d, t, "frac_beyond_1kpc")


def falling(values):
    """True when there are at least two values, each below the one before."""
    v = list(values)
    return len(v) >= 2 and all(a > b for a, b in zip(v, v[1:]))


def phase_shares(d, t):
    """Mass fractions of the gas at t (phase.csv, 0.1 dex cells): warm
    (10^3.7-10^4.3 K), cold and dense (T < 1000 K, n_H > 1 cm^-3) and hot
    dense (T > 10^4 K at n_H > 0.1 cm^-3, the star-forming densities)."""
    q, _ = at(d, "phase.csv", t)
    if not q:
        return NAN, NAN, NAN
    lt = q["log_t_lo"] + 0.05
    ln = q["log_nh_lo"] + 0.05
    m = q["mass_fraction"]
    warm = float(m[(lt >= 3.7) & (lt < 4.3)].sum())
    cold_dense = float(m[(lt < 3.0) & (ln > 0.0)].sum())
    hot_dense = float(m[(lt > 4.0) & (ln > -1.0)].sum())
    return warm, cold_dense, hot_dense


def ks_pooled(d):
    """The KS cells pooled over 200-700 Myr (or every time after the first
    in shorter runs): Sigma_H [Msun/pc^2] and Sigma_SFR [Msun/yr/kpc^2]."""
    k = table(d, "ks.csv")
    if not k:
        return None
    window = (k["t_myr"] >= 200) & (k["t_myr"] <= 700)
    if not window.any():
        window = k["t_myr"] > 0
    return {c: k[c][window] for c in ("sigma_h", "sigma_hi", "sigma_h2", "sigma_sfr")}


def depletion_times(d):
    """Gas depletion times Sigma_H / Sigma_SFR [Gyr] of the star-forming KS
    cells: the median of the densest tenth, the 95th percentile of all, and
    the longest a cell of the thinnest quarter can show (its Sigma_H over the
    smallest nonzero Sigma_SFR of those cells: one star particle in the SFR
    window — the mass resolution's ceiling on t_dep)."""
    k = ks_pooled(d)
    if k is None:
        return NAN, NAN, NAN
    sf = (k["sigma_sfr"] > 0) & (k["sigma_h"] > 0)
    if sf.sum() < 20:
        return NAN, NAN, NAN
    g, s = k["sigma_h"][sf], k["sigma_sfr"][sf]
    tdep = g * 1e6 / s / 1e9
    hi, lo = np.quantile(g, 0.9), np.quantile(g, 0.25)
    thin = g <= lo
    ceiling = float(np.median(g[thin]) * 1e6 / s[thin].min() / 1e9)
    return float(np.median(tdep[g >= hi])), float(np.quantile(tdep, 0.95)), ceiling


def sfr_at_gas(d, lo=3.0, hi=10.0):
    """Mean Sigma_SFR of the KS cells with lo <= Sigma_H < hi Msun/pc^2 (all
    cells, star-forming or not) [Msun/yr/kpc^2]."""
    k = ks_pooled(d)
    if k is None:
        return NAN
    sel = (k["sigma_h"] >= lo) & (k["sigma_h"] < hi)
    return float(k["sigma_sfr"][sel].mean()) if sel.sum() >= 20 else NAN


def sfr_peak(v):
    """Time of the largest 10-Myr SFR [Myr]."""
    s = v[0]
    return float(s["t_myr"][np.argmax(s["sfr_10myr_msun_per_yr"])])


# What the report knows of a verdict that is not "holds": why, and what was
# tried. Each note names the verdict it was written for; a note whose
# verdict no longer matches is shown as such, to be re-read.
OUTER_ATOMIC = ("at 3 x 40 000 the H2 sits in the inner disc (Sigma_H2 ~ Sigma_HI inside 2 kpc) and the outer "
                "disc, where the seed's H2 cooling lets the metal-poor gas clump, stays atomic (Sigma_H2/Sigma_HI "
                "~ 1-2% beyond 12 kpc at 0.5 Gyr): Sigma = rho^2 / grad rho there is set by h ~ 1 kpc and the dust "
                "of [Fe/H] < -0.7 does not shield. Tried: the UV factor down to 1e-5 (h2_scan.md: the galaxy 53% "
                "molecular, yet SFR and gas mass at 200 Myr within 1-2% of 3e-3's); the seed's 10x finer mass "
                "resolution is not reachable on 2 cores")
NOTES = {
    "2": ("no difference", OUTER_ATOMIC),
    "6": ("no difference", OUTER_ATOMIC),
    "7b": ("does not hold", "the densest cells match; the thin cells' t_dep is capped by the mass resolution: one "
           "star particle (m_gas/4 = 5.6e4 Msun) per 10-Myr window in a cell is the smallest Sigma_SFR, so t_dep "
           "stops near the one-star ceiling (the third number), ~1.5 Gyr; the seed's ~1e4 Msun stars reach "
           "longer. Not tunable without more particles"),
    "3": ("partly", "H2 raises the cold share where feedback heats the gas (alpha_fb = 0.1 and 0.4: +17% to +28%, "
          "at 0.1 the mean of three seeds; at 0.01 +5%, within twice the three seeds' standard error); without feedback the cold gas is the central, metal-rich gas "
          "that reaches the floor with or without H2 (within 1%), and the outer disc, where H2 would add cold "
          "gas, is atomic here: " + OUTER_ATOMIC),
    "6": ("partly", "a 1-2% relative excess with H2 at alpha_fb <= 0.1 (none at 0.4), resolved against the seeds' "
          "scatter at one alpha_fb only; the outer disc is atomic here: " + OUTER_ATOMIC),
    "11": ("does not hold", "x1/2 to x1: +13%, beyond the x1 runs' seed spread (1.20e9 / 1.26e9 Msun with seeds "
           "43 / 42); x1 to x2: 1.25e9, inside that spread: at alpha_fb = 0.1 the stellar mass formed by 700 Myr "
           "converges between 3 x 40 000 and 3 x 80 000 here (the seed's ladder is 3 x 200 000 to 800 000, where "
           "the star-forming clumps are resolved further). Tried: the x2 run (84 min on one core), one seed"),
    "13b": ("does not hold", "the thermal run has 1.4x the kinetic run's share of dense gas above 1e4 K, not the "
            "2x the criterion asks: the kinetic scheme here is not free of it, its kicked gas thermalises in the "
            "viscosity of the dense disc (19% of the gas at n_H > 0.1 is above 1e4 K at 500 Myr). Tried: the "
            "seed's thermal variant (the energy as heat, the heated gas's cooling off for the seed's time); "
            "one seed"),
    "7": ("partly", "at alpha_fb = 0.4 the cells' SFR follows HI as closely as H2 (not explained yet; not "
          "checked against seeds); the seed draws the diagrams at alpha_fb = 0 and 0.1 only (figs. 5.19, 5.20), "
          "where it holds here too"),
    "8": ("partly", "thinner with H2 without feedback; within a few per cent either way with feedback, where "
          "the outer gas, atomic at this resolution (see finding 2), is the same in both runs; alpha_fb = 0 "
          "and 0.4 from one seed"),
    "9": ("partly", "the bar turns at the seed's speed; the 5-10 kpc phase, fitted over the 200 Myr of the seed's "
          "0.5-2.5 Gyr window the runs reach, is not one steady pattern over such a span (its slope changes "
          "from one half of the run to the other); the seed's time transform over 2 Gyr picks the dominant "
          "frequency. Needs runs to 2.5 Gyr (~1.5 h each on one core)"),
    "12": ("partly", "at 700 Myr the n_H,min = 10 runs have consumed less gas at both alpha_fb: their SFR "
           "still climbs at the end (0.5 to 1.6 Msun/yr from 100 to 700 Myr at 1%), and the seed's crossover at "
           "1% comes 'after a few Gyr'. Needs runs of a few Gyr"),
    "12b": ("does not hold", "the largest SFR falls near the end of both runs because it still rises there: "
            "no peak is reached by 700 Myr, so its timing cannot be compared. Needs runs past the peak"),
    "8b": ("no difference", "a few hundred gas particles leave the plane by 0.5 Gyr: the H2/no-H2 difference is "
           "within their counting noise (twice the Poisson error of the difference)"),
}


def join(verdicts):
    """One verdict of several (per alpha_fb, say): holds if all hold, does
    not hold if none do, else 'partly (k of n)'."""
    v = [x for x in verdicts if not x.startswith("not measured")]
    if not v:
        return "not measured"
    k = sum(x == "holds" for x in v)
    if k == len(v):
        return "holds"
    if all(x.startswith("no difference") for x in v):
        return "no difference at this resolution"
    if k == 0 and all(x == "does not hold" for x in v):
        return "does not hold"
    return f"partly ({k} of {len(v)})"


class Findings:
    """The rows of the table at the top: number, finding, the seed's
    statement, baryon's numbers, verdict, why."""

    def __init__(self, complete=lambda name: True):
        self.rows = []
        self.complete = complete

    def add(self, key, finding, seed, baryon, verdict, runs=()):
        """One row; with `runs`, a verdict only once all of them have
        reached their end (the numbers are shown before)."""
        waiting = [r for r in runs if not self.complete(r)]
        if waiting:
            verdict = "not measured (runs incomplete: " + ", ".join(waiting) + ")"
        note = NOTES.get(key)
        why = ""
        if verdict != "holds":
            if note and verdict.startswith(note[0]):
                why = note[1]
            elif note:
                why = f"(a note for a '{note[0]}' verdict, to re-read: {note[1]})"
            elif verdict.startswith("no difference"):
                why = "the difference is below the measured noise"
        self.rows.append((key, finding, seed, baryon, verdict, why))

    def markdown(self):
        out = ["| # | finding | seed | baryon | holds? | why |", "|---|---|---|---|---|---|"]
        for key, finding, seed, baryon, verdict, why in self.rows:
            out.append(f"| {key} | {finding} | {seed} | {baryon} | **{verdict}** | {why} |")
        return out


def legend(ax):
    """A legend where something is labelled (an empty one warns)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)


def figure(fig, axes, path, caption, seed_says):
    """Legends, layout, `path` written and closed; the report lines: the
    image and the seed's statement it is read against."""
    import matplotlib.pyplot as plt

    for a in axes:
        legend(a)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return [f"![{caption}]({path.name})", "", "The seed: " + seed_says, ""]


def fmt(x, spec=".3g"):
    return "n/a" if not np.isfinite(x) else format(x, spec)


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
        folders = {name: (runs_dir / name, end) for name, _, _, end, _ in runs(args)}
    data = {}
    for name, (d, end) in folders.items():
        if (d / "stats.csv").exists():
            s = plot_run.read_csv(d / "stats.csv")
            if s and len(s.get("t_myr", [])):
                ok = np.array([str(w) != "nan" for w in s["wall_s"]])
                data[name] = ({k: v[ok] for k, v in s.items()}, d, end)
    # A further seed counts only once it has run to its end (a part run
    # would bias the seeds' means and scatter).
    for name in [k for k in data if re.search(r"_s\d+$", k)]:
        if data[name][0]["t_myr"][-1] < data[name][2] * (1 - 1e-9):
            del data[name]
    grid_names = [f"{h}_afb{a:g}" for a in ALPHAS for h in ("h2", "noh2")]
    seeds = max([over_seeds(data, k, lambda v: 1.0)[2] for k in grid_names] + [0])
    F = Findings(lambda k: k in data and data[k][0]["t_myr"][-1] >= data[k][2] * (1 - 1e-9))

    def per_alpha(metric, better, threshold, tags=("h2", "noh2"), alphas=ALPHAS):
        """Per alpha_fb: (alpha, m1, m2, verdict) comparing tags[0] with tags[1]."""
        out = []
        for a in alphas:
            k1, k2 = f"{tags[0]}_afb{a:g}", f"{tags[1]}_afb{a:g}"
            if k1 in data and k2 in data:
                m1, m2, diff, noise, n = compared(data, k1, k2, metric, threshold)
                out.append((a, m1, m2, verdict(better(m1, m2), diff, noise, n)))
        return out

    # 1. SFR decreasing with alpha_fb.
    txt, vs = [], []
    for tag in ("h2", "noh2"):
        vals = [(a, over_seeds(data, f"{tag}_afb{a:g}", mean_sfr)[0]) for a in ALPHAS
                if f"{tag}_afb{a:g}" in data]
        if len(vals) >= 2:
            mono = falling(v for _, v in vals)
            vs.append("holds" if mono else "does not hold")
            txt.append(f"{tag}: " + " / ".join(fmt(v, '.2f') for _, v in vals))
    F.add("1", "SFR falls as alpha_fb rises (fig. 5.15)", "consumption time grows with alpha_fb",
          "mean SFR 50 Myr-end [Msun/yr], alpha_fb = " + "/".join(f"{a:g}" for a in ALPHAS) + ": "
          + "; ".join(txt), join(vs) if vs else "not measured")
    # 2. Gas depleted faster with H2.
    t_common = min([v[0]["t_myr"][-1] for k, v in data.items() if k.split("_s")[0] in grid_names] + [args.end])
    rows2 = per_alpha(gas_left_at(t_common), lambda a, b: a < b, 0.01)
    F.add("2", "gas depleted faster with H2, every alpha_fb (fig. 5.15)", "depletion time shorter with H2 for all alpha_fb",
          f"gas left at {t_common:.0f} Myr, H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.4f} / {m2:.4f}" for a, m1, m2, _ in rows2),
          join([v for *_, v in rows2]))
    # 3. Cold gas.
    rows3 = per_alpha(mean_cold, lambda a, b: a > b, 0.05)
    F.add("3", "more cold (< 1000 K) gas with H2 (fig. 5.13)", "cold fraction much higher with H2",
          "mean cold fraction 50 Myr-end, H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.3f} / {m2:.3f}" for a, m1, m2, _ in rows3), join([v for *_, v in rows3]))
    cold_h2 = [over_seeds(data, f"noh2_afb{a:g}", mean_cold)[0] for a in ALPHAS if f"noh2_afb{a:g}" in data]
    mono = falling(cold_h2)
    F.add("3b", "feedback lowers the cold fraction (fig. 5.13)", "cold fraction falls with alpha_fb",
          "no H2: " + " / ".join(fmt(c, '.3f') for c in cold_h2), "holds" if mono else
          ("not measured" if len(cold_h2) < 2 else "does not hold"))
    # 4. H2 fraction history.
    fid = data.get("h2_afb0.01")
    if fid:
        s = fid[0]
        t = s["t_myr"]
        f = s["h2_fraction"]
        f0, f10, f200, fend = (float(np.interp(x, t, f)) for x in (0.0, 10.0, 200.0, t[-1]))
        f_half = float(np.interp(0.5 * (200.0 + t[-1]), t, f)) if t[-1] > 200 else NAN
        # Falls while stars form, then steady: the late change (second half
        # after 200 Myr) smaller than the fall from the start to 200 Myr.
        ok = t[-1] > 300 and f200 < f0 and abs(fend - f_half) < abs(f0 - f200)
        F.add("4", "global H2 fraction falls as stars form, then steadies (fig. 5.9)", "falls, then stable as the SFR dies down",
              f"alpha_fb = 0.01: {f0:.3f} at the start, {f10:.3f} at 10 Myr, {f200:.3f} at 200, "
              f"{fmt(f_half, '.3f')} mid-way, {fend:.3f} at {t[-1]:.0f}",
              "holds" if ok else ("not measured (run incomplete)" if t[-1] <= 300 else "does not hold"))
        centre, r_tr, s_tr = transition(fid[1], T_FIG)
        c200, r200, s200 = transition(fid[1], 200.0)
        F.add("5", "centre H2-dominated, HI depleted there (fig. 5.10, 0.5 Gyr)",
              "H2 dominates the centre; the transition Sigma_H2 = Sigma_HI near 14 Msun/pc^2 (Bigiel & Blitz 2012; the seed's anchor)",
              f"alpha_fb = 0.01 at {T_FIG:.0f} Myr: centre Sigma_H2/Sigma_HI = {fmt(centre, '.2f')}, transition at R = {fmt(r_tr, '.1f')} kpc, "
              f"Sigma_gas = {fmt(s_tr, '.1f')} (at 200 Myr: R = {fmt(r200, '.1f')}, {fmt(s200, '.1f')}; the tuning's 14.8)",
              "not measured (run incomplete)" if not np.isfinite(centre) else
              ("holds" if centre > 1 and np.isfinite(s_tr) and 7.0 <= s_tr <= 28.0 else "does not hold"))
    # 6. Outer-disc star formation.
    rows6 = per_alpha(lambda v: outer_share(v[1]), lambda a, b: a > b, 0.05)
    F.add("6", "more star formation at R > 10 kpc with H2 (fig. 5.16, first Gyr)", "H2 matters at large radii, not in the centre",
          "share born at R > 10 kpc, H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.1%} / {m2:.1%}" for a, m1, m2, _ in rows6), join([v for *_, v in rows6]))
    rows6b = per_alpha(lambda v: inner_mass(v[1]), lambda a, b: abs(a / b - 1) < 0.1, 0.1)
    F.add("6b", "about the same star formation in the centre (R < 5 kpc) with and without H2", "same amount in the central parts",
          "mass born at R < 5 kpc, H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.3g} / {m2:.3g}" for a, m1, m2, _ in rows6b),
          join(["holds" if abs(m1 / m2 - 1) < 0.1 else "does not hold" for a, m1, m2, _ in rows6b if m2 > 0]))
    # 7. KS.
    rows7 = []
    for a in ALPHAS:
        k = f"h2_afb{a:g}"
        if k in data:
            r_h2, r_hi, n = ks_correlations(data[k][1])
            rows7.append((a, r_h2, r_hi, n, verdict(r_h2 > r_hi, r_h2 - r_hi, 0.05)))
    F.add("7", "SFR tracks H2 better than HI (figs. 5.19, 5.20)", "HI too diffuse to track star formation",
          "Pearson r of log Sigma_SFR with log Sigma_H2 / log Sigma_HI, cells of 200-700 Myr: "
          + "; ".join(f"{a:g}: {r1:.2f} / {r2:.2f}" for a, r1, r2, _, _ in rows7), join([v for *_, v in rows7]))
    dep = [(a, *depletion_times(data[f"h2_afb{a:g}"][1])) for a in ALPHAS if f"h2_afb{a:g}" in data]
    ok7b = [dense < 1.0 and p95 > 5.0 for a, dense, p95, _ in dep if a <= 0.01 and np.isfinite(dense)]
    F.add("7b", "depletion times: a few 100 Myr in the densest cells (little feedback), up to 10 Gyr in thin ones",
          "t_dep from a few 100 Myr to 10 Gyr",
          "t_dep [Gyr] of the SF cells: densest-tenth median / 95th percentile / one-star ceiling of the thinnest quarter: "
          + "; ".join(f"{a:g}: {fmt(x, '.2f')} / {fmt(y, '.2f')} / {fmt(c, '.2f')}" for a, x, y, c in dep),
          ("holds" if all(ok7b) else "does not hold") if ok7b else "not measured")
    at_gas = [(a, over_seeds(data, f"h2_afb{a:g}", lambda v: sfr_at_gas(v[1]))[0]) for a in ALPHAS
              if f"h2_afb{a:g}" in data]
    mono = falling(v for _, v in at_gas)
    F.add("7c", "at a given gas surface density the SFR is lower with more feedback (figs. 5.19, 5.20)",
          "Sigma_SFR falls with alpha_fb at fixed Sigma_gas",
          "mean Sigma_SFR at 3-10 Msun/pc^2 [Msun/yr/kpc^2], H2 runs: "
          + "; ".join(f"{a:g}: {fmt(v, '.2e')}" for a, v in at_gas),
          "holds" if mono else ("not measured" if len(at_gas) < 2 else "does not hold"))
    # 8. Vertical structure at 0.5 Gyr.
    rows8 = per_alpha(lambda v: outer_vertical(v[1], T_FIG, "z_half_kpc"), lambda a, b: a < b, 0.05,
                      alphas=[0.0, 0.1, 0.4])
    F.add("8", "thinner outer gas disc (z_1/2 at R > 10 kpc) with H2, every feedback (fig. 5.22)", "z_1/2 lower with H2 at large radii",
          f"z_1/2 at R >= 10 kpc, {T_FIG:.0f} Myr [kpc], H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.3f} / {m2:.3f}" for a, m1, m2, _ in rows8), join([v for *_, v in rows8]))
    # The gas beyond 1 kpc is a few hundred particles: with one seed the
    # difference is judged against their counting noise.
    def counting_noise(a):
        k1, k2 = f"h2_afb{a:g}", f"noh2_afb{a:g}"
        if k1 not in data or k2 not in data:
            return 0.05
        # Gas particles beyond 1 kpc: that gas mass over the initial mass per particle.
        n = [beyond_1kpc(data[k][1], T_FIG) * float(np.interp(T_FIG, data[k][0]["t_myr"], data[k][0]["gas_mass_msun"]))
             / (data[k][0]["gas_mass_msun"][0] / args.n) for k in (k1, k2)]
        return 2.0 * np.sqrt(sum(1.0 / x for x in n)) if all(x > 0 for x in n) else 0.05
    rows8b = [r for a in (0.1, 0.4) for r in per_alpha(lambda v: beyond_1kpc(v[1], T_FIG), lambda a, b: a > b,
                                                       counting_noise(a), alphas=[a])]
    rows8c = per_alpha(lambda v: beyond_1kpc(v[1], T_FIG), lambda a, b: a < b, counting_noise(0.0), alphas=[0.0])
    F.add("8b", "more gas beyond 1 kpc with H2 when feedback acts, less without (fig. 5.23)",
          "with feedback H2 helps expel gas; without, it keeps it in",
          f"fraction beyond 1 kpc at {T_FIG:.0f} Myr, H2 / no H2: "
          + "; ".join(f"{a:g}: {m1:.4f} / {m2:.4f}" for a, m1, m2, _ in rows8c + rows8b),
          join([v for *_, v in rows8c + rows8b]))
    # 9. Pattern speeds.
    for k in ("noh2_afb0.01", "h2_afb0.01"):
        if k in data:
            bar, spiral, (t0, t1) = pattern_speeds(data[k][1])
            # The seed quotes speeds; the sign is the disc's sense of rotation.
            bar, spiral = abs(bar), abs(spiral)
            ok = [("holds" if abs(x - ref) <= 0.25 * ref else "does not hold") for x, ref in ((bar, 31), (spiral, 20))]
            F.add("9" if k.startswith("noh2") else "9b", f"pattern speeds, {k} (fig. 5.6)",
                  "bar 31, stellar spiral 20 km/s/kpc (0.5-2.5 Gyr)",
                  f"Omega_p (magnitude): bar {fmt(bar, '.1f')}, spiral {fmt(spiral, '.1f')} km/s/kpc over "
                  f"{fmt(t0, '.0f')}-{fmt(t1, '.0f')} Myr (within 25% holds)",
                  "not measured" if not np.isfinite(bar) else join(ok))
            break
    # 10. Thermal state at 0.5 Gyr (no-H2 runs, as the seed's section 2).
    ph = [(a, *phase_shares(data[f"noh2_afb{a:g}"][1], T_FIG)) for a in ALPHAS if f"noh2_afb{a:g}" in data]
    ph = [x for x in ph if np.isfinite(x[1])]
    warm_up = falling(-x[1] for x in ph)
    cold_down = falling(x[2] for x in ph)
    F.add("10", "with feedback more gas near 1e4 K and less cold dense gas (fig. 5.7, 0.5 Gyr)",
          "the 1e4 K share rises, the cold dense share falls with alpha_fb",
          "no H2, warm (10^3.7-10^4.3 K) / cold dense (< 1000 K, n_H > 1) shares: "
          + "; ".join(f"{a:g}: {w:.3f} / {c:.3f}" for a, w, c, _ in ph),
          "not measured" if len(ph) < 2 else join(["holds" if warm_up else "does not hold",
                                                  "holds" if cold_down else "does not hold"]))
    # 11-13. The variants (section 6), against the fiducial run at their alpha_fb.
    ladder = [(k, data[k]) for k in ("h2_afb0.1_nhalf", "h2_afb0.1", "h2_afb0.1_ndouble") if k in data]
    if len(ladder) >= 2:
        t_l = min(v[0]["t_myr"][-1] for _, v in ladder)
        made = [float(np.interp(t_l, v[0]["t_myr"], v[0]["new_star_mass_msun"])) for _, v in ladder]
        fr = [mean_between(v[0]["t_myr"], v[0]["h2_fraction"], 100.0, t_l) for _, v in ladder]
        names = " / ".join(k.replace("h2_afb0.1", "x1").replace("x1_n", "") for k, _ in ladder)
        F.add("11", "more stars at higher resolution (fig. 5.25, alpha_fb = 0.1)", "more stars formed as N grows",
              f"stars formed by {t_l:.0f} Myr [Msun], {names}: " + " / ".join(f"{m:.3g}" for m in made),
              "holds" if falling(-m for m in made) else "does not hold",
              runs=[k for k, _ in ladder])
        F.add("11b", "H2 fraction rises as the resolution falls (fig. 5.26)", "f_H2 higher at lower N (larger h, larger Sigma = rho^2 / grad rho)",
              f"mean f_H2 100-{t_l:.0f} Myr, {names}: " + " / ".join(f"{x:.3f}" for x in fr),
              "holds" if falling(fr) else "does not hold",
              runs=[k for k, _ in ladder])
    rows12 = []
    for a, more in ((0.01, True), (0.1, False)):
        k, k0 = f"h2_afb{a:g}_nmin10", f"h2_afb{a:g}"
        if k in data and k0 in data:
            t_n = min(data[k][0]["t_myr"][-1], data[k0][0]["t_myr"][-1])
            g, g0 = gas_left_at(t_n)(data[k]), gas_left_at(t_n)(data[k0])
            rows12.append((a, t_n, g, g0, "holds" if (g < g0) == more else "does not hold",
                           sfr_peak(data[k]), sfr_peak(data[k0])))
    if rows12:
        F.add("12", "n_H,min = 10: more gas consumed at alpha_fb = 0.01, less at high feedback (fig. 5.30 vs 5.15)",
              "after a few Gyr, more depletion at 1%, less at 10-40%",
              "gas left, n_H,min = 10 / 0.1: " + "; ".join(f"{a:g} at {t:.0f} Myr: {g:.3f} / {g0:.3f}" for a, t, g, g0, *_ in rows12),
              join([r[4] for r in rows12]), runs=[f"h2_afb{r[0]:g}_nmin10" for r in rows12])
        peaks_later = all(p > p0 for *_, p, p0 in rows12)
        F.add("12b", "n_H,min = 10: the SFR peaks hundreds of Myr in, later with more feedback", "peaks late, later as alpha_fb rises",
              "SFR peak [Myr], n_H,min = 10 / 0.1: " + "; ".join(f"{r[0]:g}: {r[5]:.0f} / {r[6]:.0f}" for r in rows12),
              "holds" if peaks_later and (len(rows12) < 2 or rows12[1][5] > rows12[0][5]) and rows12[0][5] >= 100
              else "does not hold", runs=[f"h2_afb{r[0]:g}_nmin10" for r in rows12])
    rows13 = []
    for k in ("h2_afb0.1_decoupled", "h2_afb0.1_thermal"):
        if k in data and "h2_afb0.1" in data:
            t_f = min(data[k][0]["t_myr"][-1], data["h2_afb0.1"][0]["t_myr"][-1])
            m = float(np.interp(t_f, data[k][0]["t_myr"], data[k][0]["new_star_mass_msun"]))
            m0 = float(np.interp(t_f, data["h2_afb0.1"][0]["t_myr"], data["h2_afb0.1"][0]["new_star_mass_msun"]))
            rows13.append((k.split("_")[-1], t_f, m, m0))
    if rows13:
        F.add("13", "decoupled and thermal feedback form fewer stars than the kinetic scheme (fig. 5.32, alpha_fb = 0.1)",
              "both prevent clumping better", "stars formed, variant / kinetic: "
              + "; ".join(f"{n} by {t:.0f} Myr: {m:.3g} / {m0:.3g}" for n, t, m, m0 in rows13),
              join(["holds" if m < m0 else "does not hold" for _, _, m, m0 in rows13]),
              runs=[f"h2_afb0.1_{n}" for n, *_ in rows13])
    if "h2_afb0.1_thermal" in data and "h2_afb0.1" in data:
        hd = phase_shares(data["h2_afb0.1_thermal"][1], T_FIG)[2]
        hd0 = phase_shares(data["h2_afb0.1"][1], T_FIG)[2]
        F.add("13b", "thermal feedback: dense gas partly above 1e4 K (fig. 5.33)", "a hot dense phase the kinetic runs lack",
              f"share of the gas at n_H > 0.1 and T > 1e4 K at {T_FIG:.0f} Myr, thermal / kinetic: {fmt(hd, '.4f')} / {fmt(hd0, '.4f')}",
              "not measured" if not np.isfinite(hd) else ("holds" if hd > 2 * hd0 else "does not hold"),
              runs=["h2_afb0.1_thermal"])

    # The document.
    lines = ["# The Sb galaxy: the seed's chapter 5 at 3 x %d" % args.n, ""]
    how = f"--grid {args.grid}" if args.grid else f"--n {args.n} --end {args.end:g}"
    if not args.grid and len(args.seeds) > 1:
        how += f" --seeds {','.join(map(str, args.seeds))} --seed-alphas {','.join(f'{a:g}' for a in args.seed_alphas)}"
    lines += [f"Produced by `scripts/sb_galaxy_report.py {how}` (runs already complete are kept, interrupted "
              f"ones resume from their checkpoints): 3 x {args.n} particles (the seed: 3 x 400 000), softening "
              f"{softening(args.n) * 1000:.0f} pc (eq. 5.14), table 5.1's masses, after the 300 Myr gravity-only relaxation; "
              "the fiducial parameters of `config/sb_galaxy.toml` (c* = 0.1, n_H,min = 0.1 cm^-3, N_g->* = 4, "
              "floor 100 K, kinetic momentum feedback, H2 with the UV factor 3e-3 tuned as the seed tunes it "
              "(`h2_scan.md`), the UV of the star formation before the start) and `config/sb_galaxy_no_h2.toml` "
              f"(metal cooling only). Random seeds per grid run: {seeds} (findings judged against twice the standard "
              "error of the difference where there are several; else against the stated threshold).", ""]
    lines += ["## Findings", ""] + F.markdown() + [""]
    lines += ["## Runs", "",
              "| run | reached [Myr] | mean SFR 50-end [Msun/yr] | gas mass end / start | H2 fraction end | cold fraction end |",
              "|---|---|---|---|---|---|"]
    for name, (s, d, end) in data.items():
        t = s["t_myr"]
        lines.append(
            f"| {name} | {t[-1]:.0f} / {end:.0f} | {mean_between(t, s['sfr_10myr_msun_per_yr'], 50, t[-1]):.3f} | "
            f"{s['gas_mass_msun'][-1] / s['gas_mass_msun'][0]:.3f} | {s['h2_fraction'][-1]:.4f} | "
            f"{s['cold_fraction'][-1]:.3f} |")
    lines.append("")

    colours = dict(zip(ALPHAS, ["tab:blue", "tab:orange", "tab:green", "tab:red"]))
    first = {k: data[k] for k in grid_names if k in data}

    def alpha_of(name):
        return float(name.split("afb")[1].split("_")[0])

    # The grid against time: figs. 5.15, 5.9, 5.13.
    fig, ax = plt.subplots(2, 2, figsize=(12, 8))
    for name, (s, d, end) in first.items():
        a, ls = alpha_of(name), ("-" if name.startswith("h2") else "--")
        ax[0, 0].plot(s["t_myr"], s["gas_mass_msun"], ls, color=colours[a], label=name)
        ax[0, 1].plot(s["t_myr"], s["sfr_10myr_msun_per_yr"], ls, color=colours[a], label=name)
        if name.startswith("h2"):
            ax[1, 0].plot(s["t_myr"], s["h2_fraction"], ls, color=colours[a], label=name)
        ax[1, 1].plot(s["t_myr"], s["cold_fraction"], ls, color=colours[a], label=name)
    ax[0, 0].set(xlabel="t [Myr]", ylabel="gas mass [Msun]", title="gas mass (fig. 5.15); solid: H2, dashed: no H2")
    ax[0, 1].set(xlabel="t [Myr]", ylabel="SFR (10 Myr) [Msun/yr]", title="SFR (fig. 5.15)")
    ax[1, 0].set(xlabel="t [Myr]", ylabel="global H2 mass fraction", title="H2 fraction (fig. 5.9)")
    ax[1, 1].set(xlabel="t [Myr]", ylabel="mass fraction below 1000 K", title="cold gas (fig. 5.13)")
    lines += ["## The grid against time", ""] + figure(
        fig, ax.flat, rd / "sfr_gas_h2.png", "gas, SFR, H2 and cold gas of the grid",
        "the gas consumption time grows with alpha_fb and is shorter with H2 for every alpha_fb "
        "(fig. 5.15, findings 1-2); the global H2 fraction first falls as stars form and steadies as the SFR "
        "dies down (fig. 5.9, finding 4); the cold gas is a much larger share with H2, and feedback lowers it "
        "(fig. 5.13, finding 3).")

    # Radial star formation (fig. 5.16) and vertical structure (figs. 5.22, 5.23).
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.2))
    for name, (s, d, end) in first.items():
        a, ls = alpha_of(name), ("-" if name.startswith("h2") else "--")
        b = table(d, "births.csv")
        if b and len(b["t_birth_myr"]):
            sel = b["t_birth_myr"] <= 1000.0
            r = np.sort(b["r_kpc"][sel])
            m = b["mass_msun"][sel][np.argsort(b["r_kpc"][sel])]
            span = min(1000.0, s["t_myr"][-1]) * 1e6
            ax[0].plot(r, np.cumsum(m) / span, ls, color=colours[a], label=name)
        q, t0 = at(d, "vertical.csv", T_FIG)
        if q and a in (0.0, 0.1, 0.4):
            ax[1].plot(0.5 * (q["r_in_kpc"] + q["r_out_kpc"]), q["z_half_kpc"], ls, color=colours[a], label=name)
        if a in (0.0, 0.1, 0.4):
            tv = table(d, "vertical.csv")
            times = np.unique(tv["t_myr"]) if tv else []
            ax[2].plot(times, [beyond_1kpc(d, t) for t in times], ls, color=colours[a], label=name)
    ax[0].set(xlabel="R [kpc]", ylabel="cumulative SFR [Msun/yr]", title="star formation by birth radius, first Gyr (fig. 5.16)")
    ax[1].set(xlabel="R [kpc]", ylabel="z_1/2 [kpc]", title=f"gas half-density height at {T_FIG:.0f} Myr (fig. 5.22)")
    ax[2].set(xlabel="t [Myr]", ylabel="gas fraction beyond 1 kpc", title="gas out of the plane (fig. 5.23)")
    lines += ["## Radial star formation and vertical structure", ""] + figure(
        fig, ax, rd / "radial_vertical.png", "cumulative SFR by radius, z_1/2, gas beyond 1 kpc",
        "about the same star formation in the centre, H2 matters at large radii (fig. 5.16, "
        "finding 6); z_1/2 lower with H2 at large radii for every feedback (fig. 5.22, finding 8); more gas "
        "beyond 1 kpc with H2 when feedback acts, less without (fig. 5.23).")

    # Variants (figs. 5.25, 5.26, 5.30, 5.32).
    groups = [("resolution, alpha_fb = 0.1 (figs. 5.25, 5.26)", ["h2_afb0.1_nhalf", "h2_afb0.1", "h2_afb0.1_ndouble"]),
              ("n_H,min = 10 (fig. 5.30)", ["h2_afb0.01_nmin10", "h2_afb0.01", "h2_afb0.1_nmin10", "h2_afb0.1"]),
              ("feedback recipe, alpha_fb = 0.1 (fig. 5.32)", ["h2_afb0.1", "h2_afb0.1_decoupled", "h2_afb0.1_thermal"])]
    if any(k in data for _, ks in groups for k in ks if k not in grid_names):
        fig, ax = plt.subplots(3, 3, figsize=(16, 11))
        for row, (title, ks) in enumerate(groups):
            for k in ks:
                if k not in data:
                    continue
                s = data[k][0]
                ax[row, 0].plot(s["t_myr"], s["gas_mass_msun"], label=k)
                ax[row, 1].plot(s["t_myr"], s["sfr_10myr_msun_per_yr"], label=k)
                ax[row, 2].plot(s["t_myr"], s["h2_fraction"], label=k)
            ax[row, 0].set(xlabel="t [Myr]", ylabel="gas mass [Msun]", title=title)
            ax[row, 1].set(xlabel="t [Myr]", ylabel="SFR (10 Myr) [Msun/yr]")
            ax[row, 2].set(xlabel="t [Myr]", ylabel="global H2 fraction")
        lines += ["## The seed's section 6 variants", ""] + figure(
            fig, ax.flat, rd / "variants.png", "resolution, threshold and feedback variants",
            "more stars and less H2 as N grows (figs. 5.25, 5.26, finding 11); with n_H,min = 10 "
            "more gas consumed at alpha_fb = 1% and less at high feedback, the SFR peaking hundreds of Myr in "
            "(fig. 5.30, finding 12); decoupled and thermal feedback both prevent star formation better than "
            "the kinetic scheme (fig. 5.32, finding 13).")

    # Per-run diagnostics of the fiducial pair and the thermal variant, at 0.5 Gyr.
    for k in ("h2_afb0.01", "noh2_afb0.01", "h2_afb0.1_thermal"):
        if k in data:
            written = plot_run.plot(data[k][1], t_snap=T_FIG)
            lines.append(f"## Diagnostics of {k} (tables nearest {T_FIG:.0f} Myr)")
            for w in written:
                rel = os.path.relpath(data[k][1] / "plots" / w, rd)
                lines.append(f"![{k} {w}]({rel})")
            lines.append("")
    (rd / "sb_galaxy.md").write_text("\n".join(lines) + "\n")
    if args.publish:
        return publish(rd, args.publish)
    return rd / "sb_galaxy.md"


def publish(rd, dest):
    """Copies the report and its figures to `dest` (the per-run plots into
    dest/NAME/), the image links rewritten: what is committed, without the
    runs."""
    dest.mkdir(parents=True, exist_ok=True)
    text = (rd / "sb_galaxy.md").read_text()
    out = []
    for line in text.splitlines():
        if line.startswith("![") and "](" in line:
            alt, rel = line[2:].split("](", 1)
            src = (rd / rel.rstrip(")")).resolve()
            parts = Path(rel.rstrip(")")).parts
            # runs/NAME/plots/X.png -> NAME/X.png; top-level figures as they are.
            to = Path(parts[1]) / parts[-1] if parts[0] == "runs" else Path(*parts)
            (dest / to).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dest / to)
            line = f"![{alt}]({to.as_posix()})"
        out.append(line)
    (dest / "sb_galaxy.md").write_text("\n".join(out) + "\n")
    return dest / "sb_galaxy.md"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=40000, help="particles per type (default 40000, the fiducial)")
    ap.add_argument("--end", type=float, default=700.0, help="simulated time of the main runs [Myr] (default 700: the KS window)")
    ap.add_argument("--uv-end", type=float, default=60.0, help="simulated time of the UV scan [Myr]")
    ap.add_argument("--jobs", type=int, default=2, help="runs at once (default 2)")
    ap.add_argument("--seeds", type=lambda v: [int(x) for x in v.split(",")], default=[42],
                    help="random seeds of the grid, comma-separated (default 42: the scenes' own); "
                         "the findings are judged against their scatter")
    ap.add_argument("--seed-alphas", type=lambda v: [float(x) for x in v.split(",")], default=ALPHAS,
                    help="alpha_fb values the further seeds run (default all four)")
    ap.add_argument("--threads", type=int, default=1, help="threads per run (default 1)")
    ap.add_argument("--out", type=Path, default=ROOT / "out" / "report")
    ap.add_argument("--report-only", action="store_true", help="only write the report from what has run")
    ap.add_argument("--no-variants", dest="variants", action="store_false",
                    help="only the 4 x 2 grid, without the seed's section 6 variants")
    ap.add_argument("--uv-scan", action="store_true", help="also the scan of h2.uv_scale (fig. 5.9)")
    ap.add_argument("--publish", type=Path, help="also copy the report and its figures here (e.g. reports/sb_galaxy)")
    ap.add_argument("--grid", type=Path, help="report on this branched run of config/sb_galaxy_grid.toml")
    ap.add_argument("--ladder", action="store_true",
                    help="also the alpha_fb = 1%% pair at 4 x the particles (3 x 160 000 at the fiducial --n)")
    ap.add_argument("--only", type=lambda v: v.split(","),
                    help="run only these runs, comma-separated names (e.g. noh2_afb0.01 with --end 3000)")
    ap.add_argument("--keep-data", type=Path,
                    help="write each finished run's small outputs (stats.csv, births.csv, the diagnostics "
                         "tables, config.toml) to DIR/NAME.tar.xz, e.g. reports/sb_galaxy/data")
    ap.add_argument("--from-data", type=Path,
                    help="the report from the archives of --keep-data in DIR alone (nothing runs)")
    args = ap.parse_args()
    if args.grid:
        n = {n for _, _, n in grid_runs(args.grid).values()}
        args.n = n.pop() if len(n) == 1 and None not in n else args.n
        args.report_only = True
    (args.out / "runs").mkdir(parents=True, exist_ok=True)
    if args.from_data:
        # The runs' small outputs as committed: the report from them alone.
        for archive in sorted(args.from_data.glob("*.tar.xz")):
            unpack_data(archive, args.out / "runs" / archive.name[: -len(".tar.xz")])
        args.report_only = True
    planned = runs(args)
    if not args.report_only:
        todo = [r for r in planned if not args.only or r[0] in args.only]
        unknown = set(args.only or []) - {r[0] for r in planned}
        if unknown:
            sys.exit(f"--only: no run named {', '.join(sorted(unknown))} (names as in the report, e.g. noh2_afb0.01)")
        with ThreadPoolExecutor(args.jobs) as ex:
            for name, what in ex.map(lambda s: run_one(s, args), todo):
                print(f"{name}: {what}", flush=True)
    if args.keep_data:
        # Every run that reached its end, as it is now.
        for name, _, _, end, _ in planned:
            d = args.out / "runs" / name
            if t_reached(d) >= end * (1 - 1e-9):
                print(f"{name}: kept in {keep_data(d, args.keep_data / f'{name}.tar.xz')}", flush=True)
    print(report(args))


if __name__ == "__main__":
    sys.exit(main())
