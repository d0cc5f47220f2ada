"""The seed's grid as one command: `config/sb_galaxy_grid.toml` forks one
galaxy at the start into the eight runs of ch. 5 (alpha_fb = 0, 0.01, 0.1,
0.4, with and without H2), and `scripts/sb_galaxy_report.py --grid` writes
the chapter-5 report from that branched run's folders.

Reference: each variant's own config.toml and stats.csv (the report's table
must list every run once, with the values of its folder), at 3 x 600
particles for a few Myr; no network.
"""
import csv
import subprocess
import sys
from pathlib import Path

from conftest import ROOT


def test_report_reads_the_branched_grid(baryon, tmp_path):
    grid = tmp_path / "grid"
    subprocess.run(
        [baryon, "run", "config/sb_galaxy_grid.toml", "--quiet", "--out", str(grid),
         "--set", "ic.n_per_type=600", "--set", "ic.relax_myr=0", "--set", "gravity.softening_kpc=0.5",
         "--set", "time.end_myr=4", "--set", "live.enabled=false", "--set", "output.mcap=false",
         "--set", "output.rerun=false", "--set", "output.snapshot_every_myr=2",
         "--set", "output.stats_every=1"],
        cwd=ROOT, check=True, capture_output=True, timeout=300)
    report = tmp_path / "report"
    subprocess.run([sys.executable, "scripts/sb_galaxy_report.py", "--grid", str(grid), "--out", str(report)],
                   cwd=ROOT, check=True, capture_output=True, timeout=300)
    text = (report / "sb_galaxy.md").read_text()
    table = {line.split("|")[1].strip(): [c.strip() for c in line.split("|")[2:-1]]
             for line in text.splitlines() if line.startswith("| h2_") or line.startswith("| noh2_")}
    want = {f"{h}_afb{a}" for a in ["0", "0.01", "0.1", "0.4"] for h in ["h2", "noh2"]}
    assert set(table) == want, table
    folders = {"h2_afb0.01": "base", "h2_afb0": "a0", "h2_afb0.1": "a0p1", "h2_afb0.4": "a0p4",
               "noh2_afb0.01": "no_h2", "noh2_afb0": "a0_no_h2", "noh2_afb0.1": "a0p1_no_h2",
               "noh2_afb0.4": "a0p4_no_h2"}
    for name, cols in table.items():
        rows = list(csv.DictReader(open(grid / folders[name] / "stats.csv")))
        assert cols[0] == f"{float(rows[-1]['t_myr']):.0f} / 4" and float(rows[-1]["t_myr"]) >= 4, cols
        assert cols[3] == f"{float(rows[-1]['h2_fraction']):.4f}", (name, cols)
        if name.startswith("noh2"):
            assert float(cols[3]) == 0.0, (name, cols)
