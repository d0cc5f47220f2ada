"""`baryon bench gravity` writes a CSV whose errors fall with the opening angle,
and scripts/plot_bench.py turns it into a PNG.

Reference: the direct sum inside the bench; the tree's p99 error at theta = 0.2
must be below that at theta = 1.0 by at least 10x (measured ~200x at N = 1e5).
"""
import csv
import subprocess
import sys

from conftest import ROOT


def test_bench_csv_and_plot(tmp_path, baryon):
    subprocess.run(
        [baryon, "bench", "gravity", "--n", "3000", "--sample", "200", "--out", str(tmp_path)],
        cwd=ROOT, check=True, timeout=300, capture_output=True,
    )
    rows = list(csv.DictReader(open(tmp_path / "gravity.csv")))
    assert [c for c in rows[0]][:9] == [
        "n", "theta", "build_s", "walk_s", "interactions_per_s",
        "err_p50", "err_p90", "err_p99", "err_max",
    ]
    geo = {float(r["theta"]): float(r["err_p99"]) for r in rows if r["opening"] == "geometric"}
    assert set(geo) == {0.2, 0.3, 0.5, 0.7, 0.9, 1.0}
    assert geo[0.2] * 10 < geo[1.0]
    png = tmp_path / "plot.png"
    subprocess.run([sys.executable, str(ROOT / "scripts/plot_bench.py"),
                    str(tmp_path / "gravity.csv"), str(png)], check=True, timeout=120)
    assert png.stat().st_size > 10_000
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
