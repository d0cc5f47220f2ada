"""The chapter-5 report's metrics read back what hand-made diagnostics
tables hold: the H2-HI transition of an exponential H2 profile over a flat
HI one (crossing at R = 2 ln 4 kpc), the depletion times of KS cells built
with known Sigma_H / Sigma_SFR, the gas fraction beyond 1 kpc as the
mass-weighted mean of two annuli, the phase shares of a known histogram, and
the verdict that joins several comparisons. Reference: the analytic values
the tables were written from."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import sb_galaxy_report as rep  # noqa: E402


def write(d, name, header, rows):
    (d / "diagnostics").mkdir(exist_ok=True)
    (d / "diagnostics" / name).write_text(header + "\n" + "\n".join(",".join(f"{x}" for x in r) for r in rows) + "\n")


def test_transition_radius_of_an_exponential_h2_profile(tmp_path):
    rows = []
    for t in (200.0, 500.0):
        for k in range(40):
            r_in = 0.5 * k
            mid = r_in + 0.25
            h2, hi = 20.0 * np.exp(-mid / 2.0), 5.0
            rows.append((t, r_in, r_in + 0.5, 1.36 * (h2 + hi), hi, h2, 0, 0, 0, 0))
    write(tmp_path, "profiles.csv",
          "t_myr,r_in_kpc,r_out_kpc,sigma_gas,sigma_hi,sigma_h2,sigma_stars,sigma_new_stars,sigma_sfr,sfr_msun_per_yr", rows)
    centre, r, s = rep.transition(tmp_path, 500.0)
    # Sigma_H2 < Sigma_HI once the midpoint passes 2 ln 4 = 2.77 kpc: the
    # annulus [3.0, 3.5).
    assert r == 3.0, r
    assert abs(s - 1.36 * (20.0 * np.exp(-3.25 / 2.0) + 5.0)) < 1e-9, s
    assert abs(centre - 20.0 * np.exp(-0.125) / 5.0) < 1e-9, centre
    # No table near the asked time: not measured.
    assert np.isnan(rep.transition(tmp_path, 350.0)[1])


def test_depletion_times_of_known_cells(tmp_path):
    rows = []
    rng = np.random.default_rng(1)
    for t in np.arange(200.0, 701.0, 10.0):
        for c in range(100):
            g = 10 ** rng.uniform(-0.5, 2.0)
            # t_dep 0.3 Gyr above Sigma = 30, 5 Gyr below 1 [Msun/pc^2].
            tdep = 0.3 if g > 30 else (5.0 if g < 1 else 1.0)
            rows.append((t, 0, 0.5, c, g, g, 0.0, g * 1e6 / (tdep * 1e9)))
        rows.append((t, 0, 0.5, 100, 5.0, 5.0, 0.0, 0.0))  # a cell without stars: left out
    write(tmp_path, "ks.csv", "t_myr,r_in_kpc,r_out_kpc,cell,sigma_h,sigma_hi,sigma_h2,sigma_sfr", rows)
    dense, p95, ceiling = rep.depletion_times(tmp_path)
    assert abs(dense - 0.3) < 1e-9, dense
    # Cells below 1 Msun/pc^2 (a fifth of the log-uniform range, more than
    # the 5% tail) all have 5 Gyr.
    assert abs(p95 - 5.0) < 1e-9, p95
    # The thinnest quarter's median Sigma over its smallest Sigma_SFR.
    k = rep.ks_pooled(tmp_path)
    sf = k["sigma_sfr"] > 0
    g, s = k["sigma_h"][sf], k["sigma_sfr"][sf]
    thin = g <= np.quantile(g, 0.25)
    assert abs(ceiling - np.median(g[thin]) * 1e6 / s[thin].min() / 1e9) < 1e-12
    # The mean Sigma_SFR at 3-10 Msun/pc^2 counts the starless cell too.
    k = rep.ks_pooled(tmp_path)
    sel = (k["sigma_h"] >= 3) & (k["sigma_h"] < 10)
    assert abs(rep.sfr_at_gas(tmp_path) - k["sigma_sfr"][sel].mean()) < 1e-15


def test_gas_beyond_one_kpc_is_mass_weighted(tmp_path):
    write(tmp_path, "profiles.csv",
          "t_myr,r_in_kpc,r_out_kpc,sigma_gas,sigma_hi,sigma_h2,sigma_stars,sigma_new_stars,sigma_sfr,sfr_msun_per_yr",
          [(500.0, 10.0, 12.0, 2.0, 2, 0, 0, 0, 0, 0), (500.0, 12.0, 14.0, 1.0, 1, 0, 0, 0, 0, 0)])
    write(tmp_path, "vertical.csv",
          "t_myr,r_in_kpc,r_out_kpc,z_half_kpc,frac_beyond_z_half,frac_beyond_1kpc,sigma_z_km_s",
          [(500.0, 10.0, 12.0, 0.2, 0.4, 0.1, 10), (500.0, 12.0, 14.0, 0.5, 0.4, 0.3, 10)])
    m1, m2 = 2.0 * (144 - 100), 1.0 * (196 - 144)
    assert abs(rep.beyond_1kpc(tmp_path, 500.0) - (0.1 * m1 + 0.3 * m2) / (m1 + m2)) < 1e-12
    assert abs(rep.outer_vertical(tmp_path, 500.0, "z_half_kpc") - (0.2 * m1 + 0.5 * m2) / (m1 + m2)) < 1e-12


def test_phase_shares_of_a_known_histogram(tmp_path):
    # Cells (log n_H, log T) with their mass fractions.
    cells = [(-2.0, 4.0, 0.3), (1.0, 2.0, 0.25), (0.5, 5.0, 0.15), (-3.0, 6.0, 0.3)]
    write(tmp_path, "phase.csv", "t_myr,log_nh_lo,log_t_lo,mass_fraction",
          [(500.0, n, t, m) for n, t, m in cells])
    warm, cold_dense, hot_dense = rep.phase_shares(tmp_path, 500.0)
    assert (warm, cold_dense, hot_dense) == (0.3, 0.25, 0.15)


def test_joined_verdicts():
    assert rep.join(["holds", "holds"]) == "holds"
    assert rep.join(["does not hold", "does not hold"]) == "does not hold"
    assert rep.join(["holds", "does not hold", "not measured (run incomplete)"]) == "partly (1 of 2)"
    assert rep.join(["no difference at this resolution (+0.1%)"] * 2) == "no difference at this resolution"
    assert rep.join([]) == "not measured"


def test_findings_wait_for_their_runs_and_flag_stale_notes(monkeypatch):
    f = rep.Findings(complete=lambda name: name == "done")
    f.add("x", "finding", "seed", "numbers", "holds", runs=["done", "running"])
    assert f.rows[-1][4] == "not measured (runs incomplete: running)"
    monkeypatch.setitem(rep.NOTES, "y", ("does not hold", "because"))
    f.add("y", "finding", "seed", "numbers", "does not hold", runs=["done"])
    assert f.rows[-1][4:] == ("does not hold", "because")
    # A note written for another verdict is shown as one to re-read.
    f.add("y", "finding", "seed", "numbers", "partly (1 of 2)")
    assert f.rows[-1][5].startswith("(a note for a 'does not hold' verdict, to re-read")
    # No cell may hold a pipe: the table would shift.
    assert all("|" not in c for r in f.rows for c in r[1:]) and "|" not in rep.OUTER_ATOMIC
