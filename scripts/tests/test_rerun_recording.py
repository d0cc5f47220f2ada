"""`run.rrd` is accepted by the Rerun CLI of the crate's version and holds the
entities, one row of scalars per recorded step and the particles once per
`output.record_every_myr` (1 Myr by default) of simulated time.

Reference: `rerun rrd verify` and `rerun rrd print` from rerun-sdk==0.36.3 (the
Python package of the same version as the Rust crate), against the run's
stats.csv for the number of steps. Analytics are disabled first.
"""
import csv
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

from conftest import ROOT, cloud_records

RERUN = str(Path(sys.executable).parent / "rerun")


def test_rrd_verifies_and_has_entities(baryon, tmp_path):
    subprocess.run([RERUN, "analytics", "disable"], check=True, capture_output=True, timeout=60)
    subprocess.run(
        [baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path),
         "--set", "ic.n=1500", "--set", "time.end_myr=10", "--set", "live.enabled=false"],
        cwd=ROOT, check=True, timeout=300, capture_output=True)
    rrd = tmp_path / "run.rrd"
    v = subprocess.run([RERUN, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert v.returncode == 0, v.stderr
    out = subprocess.run([RERUN, "rrd", "print", str(rrd)], check=True, capture_output=True,
                         text=True, timeout=120).stdout
    rows = Counter()
    for m in re.finditer(r"with (\d+) rows .* - (/[\w/]+)", out):
        rows[m.group(2)] += int(m.group(1))
    stats = list(csv.DictReader(open(tmp_path / "stats.csv")))
    n_steps = len(stats)
    for entity in ["/stats/energy/total", "/stats/sfr/sfr_msun_per_yr", "/stats/fraction/h2"]:
        assert rows[entity] == n_steps, (entity, rows[entity], n_steps)
    clouds = cloud_records(stats)
    assert 5 <= clouds < n_steps, (clouds, n_steps)
    assert rows["/particles/dark_matter"] == clouds, (rows["/particles/dark_matter"], clouds)
    assert "Blueprint" in out and "/viewport" in out
