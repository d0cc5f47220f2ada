#!/usr/bin/env python3
"""Draws a run's diagnostics as the seed does (Hallé 2013, ch. 5) into
<run>/plots/*.png, from stats.csv and diagnostics/*.csv:

  global.png     gas mass and SFR (fig. 5.15), H2 mass fraction (5.9), cold
                 gas fraction (5.13) against time
  profiles.png   surface densities of gas, HI, H2, stars, new stars (5.2, 5.10)
                 and the SFR against radius (5.16) at the last snapshot time
  phase.png      mass-weighted temperature-density histogram (5.7)
  ks.png         Kennicutt-Schmidt diagram of the polar grid for total H,
                 HI and H2, with Kennicutt (1998) (5.19, 5.20)
  fourier.png    m = 2 amplitude and phase against radius and time, and the
                 power of the time Fourier transform against pattern speed (5.6)
  vertical.png   z_1/2(R), the gas fraction beyond z_1/2 and beyond 1 kpc,
                 sigma_z(R) (5.22, 5.23)

Usage: plot_run.py OUT_DIR [--time T_MYR]
"""
import argparse
import csv
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

KPC_KM = 3.085678e16
MYR_S = 3.15576e13


def read_csv(path):
    """Columns of a CSV file as numpy arrays (strings kept where not numeric)."""
    with open(path) as f:
        # A run still writing may leave a partial last line: drop short rows.
        rows = [r for r in csv.DictReader(f) if None not in r.values()]
    out = {}
    if not rows:
        return out
    for k in rows[0]:
        vals = [r[k] for r in rows]
        try:
            out[k] = np.array([float(v) if v != "" else np.nan for v in vals])
        except ValueError:
            out[k] = np.array(vals)
    return out


def at_time(table, t):
    """Rows of a diagnostics table at the snapshot time closest to t."""
    times = np.unique(table["t_myr"])
    t0 = times[np.argmin(np.abs(times - t))]
    sel = table["t_myr"] == t0
    return {k: v[sel] for k, v in table.items()}, t0


def pattern_spectrum(t_myr, amplitude, phase, m=2, omegas=None):
    """Power of the time Fourier transform of C_m exp(i phi_m) at each pattern
    speed Omega_p [km/s/kpc]. With phi = arctan(a/b) (the seed's convention) a
    pattern rotating at Omega_p has phi = const - m Omega_p t, so the transform
    is taken at angular frequency -m Omega_p."""
    if omegas is None:
        omegas = np.linspace(0.0, 100.0, 501)
    t_s = np.asarray(t_myr) * MYR_S
    z = np.asarray(amplitude) * np.exp(1j * np.asarray(phase))
    z = z - z.mean()
    w = -m * np.asarray(omegas) / KPC_KM  # rad/s
    power = np.abs(np.exp(-1j * np.outer(w, t_s)) @ z) ** 2 / len(t_s) ** 2
    return np.asarray(omegas), power


def pattern_speed(t_myr, amplitude, phase, m=2):
    """The pattern speed [km/s/kpc] of the strongest peak of the spectrum."""
    om, p = pattern_spectrum(t_myr, amplitude, phase, m)
    return om[np.argmax(p)]


def plot(out, t_snap=None):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    d = out / "diagnostics"
    pd = out / "plots"
    pd.mkdir(exist_ok=True)
    written = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(pd / name, dpi=90)
        plt.close(fig)
        written.append(name)

    s = read_csv(out / "stats.csv")
    fig, ax = plt.subplots(2, 2, figsize=(10, 7))
    ax[0, 0].plot(s["t_myr"], s["gas_mass_msun"])
    ax[0, 0].set(xlabel="t [Myr]", ylabel="gas mass [M$_\\odot$]", title="gas mass (fig. 5.15)")
    ax[0, 1].plot(s["t_myr"], s["sfr_10myr_msun_per_yr"])
    ax[0, 1].set(xlabel="t [Myr]", ylabel="SFR [M$_\\odot$/yr]", title="SFR, 10 Myr (fig. 5.15)")
    ax[1, 0].plot(s["t_myr"], s["h2_fraction"])
    ax[1, 0].set(xlabel="t [Myr]", ylabel="H$_2$ mass fraction", title="global H$_2$ (fig. 5.9)")
    ax[1, 1].plot(s["t_myr"], s["cold_fraction"])
    ax[1, 1].set(xlabel="t [Myr]", ylabel="mass fraction < 1000 K", title="cold gas (fig. 5.13)")
    save(fig, "global.png")
    if not (d / "profiles.csv").exists():
        return written
    prof = read_csv(d / "profiles.csv")
    if not prof:
        return written
    if t_snap is None:
        t_snap = prof["t_myr"].max()
    p, t0 = at_time(prof, t_snap)
    r = 0.5 * (p["r_in_kpc"] + p["r_out_kpc"])
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.5))
    for k, lab in [("sigma_gas", "gas"), ("sigma_hi", "HI"), ("sigma_h2", "H$_2$"),
                   ("sigma_stars", "stars"), ("sigma_new_stars", "new stars")]:
        ax[0].semilogy(r, np.where(p[k] > 0, p[k], np.nan), label=lab)
    ax[0].set(xlabel="R [kpc]", ylabel="$\\Sigma$ [M$_\\odot$ pc$^{-2}$]", title=f"t = {t0:.0f} Myr (figs. 5.2, 5.10)")
    ax[0].legend()
    ax[1].plot(r, p["sfr_msun_per_yr"], drawstyle="steps-mid")
    ax[1].set(xlabel="R [kpc]", ylabel="SFR per 0.5 kpc annulus [M$_\\odot$/yr]", title="SFR against radius (fig. 5.16)")
    save(fig, "profiles.png")

    ph = read_csv(d / "phase.csv")
    if ph:
        q, t0 = at_time(ph, t_snap)
        fig, ax = plt.subplots(figsize=(6, 5))
        h = ax.hist2d(q["log_nh_lo"] + 0.05, q["log_t_lo"] + 0.05, weights=q["mass_fraction"],
                      bins=[np.arange(-6, 5, 0.1), np.arange(1, 9, 0.1)], cmin=1e-6,
                      norm=matplotlib.colors.LogNorm())
        fig.colorbar(h[3], label="mass fraction")
        ax.set(xlabel="log n$_H$ [cm$^{-3}$]", ylabel="log T [K]", title=f"t = {t0:.0f} Myr (fig. 5.7)")
        save(fig, "phase.png")

    ks = read_csv(d / "ks.csv")
    if ks:
        q, t0 = at_time(ks, t_snap)
        fig, ax = plt.subplots(1, 3, figsize=(13, 4.2), sharey=True)
        g = np.logspace(-1, 3, 50)
        for a, k, lab in zip(ax, ["sigma_h", "sigma_hi", "sigma_h2"], ["H (HI + H$_2$)", "HI", "H$_2$"]):
            ok = (q[k] > 0) & (q["sigma_sfr"] > 0)
            a.loglog(q[k][ok], q["sigma_sfr"][ok], ".", ms=3)
            a.loglog(g, 2.5e-4 * g ** 1.4, "k--", label="Kennicutt 1998")
            a.set(xlabel=f"$\\Sigma$ {lab} [M$_\\odot$ pc$^{{-2}}$]", title=f"{lab}, t = {t0:.0f} Myr")
        ax[0].set_ylabel("$\\Sigma_{SFR}$ [M$_\\odot$ yr$^{-1}$ kpc$^{-2}$]")
        ax[0].legend()
        save(fig, "ks.png")

    fo = read_csv(d / "fourier_m2.csv")
    if fo:
        fig, ax = plt.subplots(2, 2, figsize=(11, 7))
        for j, comp in enumerate(["gas", "stars"]):
            sel = fo["component"] == comp
            if not sel.any():
                continue
            t = fo["t_myr"][sel]
            rin = fo["r_in_kpc"][sel]
            radii = np.unique(rin)
            times = np.unique(t)
            amp = np.full((len(radii), len(times)), np.nan)
            pha = np.full_like(amp, np.nan)
            ti = np.searchsorted(times, t)
            ri = np.searchsorted(radii, rin)
            amp[ri, ti] = fo["amplitude"][sel]
            pha[ri, ti] = fo["phase_rad"][sel]
            im = ax[0, j].pcolormesh(times, radii + 0.25, amp, shading="nearest", vmin=0, vmax=0.5)
            fig.colorbar(im, ax=ax[0, j], label="C$_2$")
            ax[0, j].set(xlabel="t [Myr]", ylabel="R [kpc]", title=f"{comp}: m = 2 amplitude")
            spec = []
            for k in range(len(radii)):
                ok = np.isfinite(amp[k])
                om, pw = pattern_spectrum(times[ok], amp[k][ok], pha[k][ok])
                spec.append(pw / max(pw.max(), 1e-30))
            im = ax[1, j].pcolormesh(om, radii + 0.25, np.array(spec), shading="nearest")
            ax[1, j].set(xlabel="pattern speed $\\Omega_p$ [km/s/kpc]", ylabel="R [kpc]",
                         title=f"{comp}: time Fourier transform (fig. 5.6)")
        save(fig, "fourier.png")

    ve = read_csv(d / "vertical.csv")
    if ve:
        q, t0 = at_time(ve, t_snap)
        r = 0.5 * (q["r_in_kpc"] + q["r_out_kpc"])
        fig, ax = plt.subplots(1, 4, figsize=(15, 3.8))
        for a, k, lab in zip(ax, ["z_half_kpc", "frac_beyond_z_half", "frac_beyond_1kpc", "sigma_z_km_s"],
                             ["z$_{1/2}$ [kpc]", "fraction beyond z$_{1/2}$", "fraction beyond 1 kpc",
                              "$\\sigma_z$ [km/s]"]):
            a.plot(r, q[k], "o-")
            a.set(xlabel="R [kpc]", ylabel=lab)
        ax[0].set_title(f"gas, t = {t0:.0f} Myr (figs. 5.22, 5.23)")
        save(fig, "vertical.png")
    return written


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", help="a run's output folder, e.g. out/sb_galaxy")
    ap.add_argument("--time", type=float, default=None, help="snapshot time [Myr] (default: the last)")
    a = ap.parse_args()
    for w in plot(a.out, a.time):
        print(Path(a.out) / "plots" / w)


if __name__ == "__main__":
    sys.exit(main())
