"""The cost law's fit: a galaxy.csv whose rows follow known powers of N
(steps per Myr ~ N^0.3, wall time per step ~ N^0.9, the gravity share
fixed) is fitted back to those exponents, their sum for the time per Myr,
and the gravity part per step to N^0.9. Reference: the analytic powers the
rows were made from; bound 1e-9 (exact data, only round-off)."""
import csv
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import cost_law  # noqa: E402

HEADER = ("n_per_type,particles,from_myr,steps,sim_myr,wall_s,wall_s_per_myr,myr_per_wall_min,"
          "mean_active_fraction,gravity,hydro,h2_cooling_kick,star_formation_feedback,other_step,"
          "output,peak_bytes_per_particle,recording_mb_per_myr")


def test_the_fit_reads_back_the_powers(tmp_path):
    rows = []
    for n in (10_000, 40_000, 160_000, 400_000):
        particles = 3 * n + 1234
        sim_myr = 20.0
        steps = 7.0 * particles ** 0.3 * sim_myr
        wall_s = steps * 2e-6 * particles ** 0.9
        rows.append({
            "n_per_type": n, "particles": particles, "from_myr": 100, "steps": steps, "sim_myr": sim_myr,
            "wall_s": wall_s, "wall_s_per_myr": wall_s / sim_myr, "myr_per_wall_min": 60 * sim_myr / wall_s,
            "mean_active_fraction": 0.1, "gravity": 0.46, "hydro": 0.32, "h2_cooling_kick": 0.12,
            "star_formation_feedback": 0.02, "other_step": 0.04, "output": 0.04,
            "peak_bytes_per_particle": 1000, "recording_mb_per_myr": 1.6,
        })
    # steps are written as integers by the bench: keep them exact here.
    for r in rows:
        r["steps"] = int(round(r["steps"]))
        r["wall_s"] = r["steps"] * 2e-6 * r["particles"] ** 0.9
        r["wall_s_per_myr"] = r["wall_s"] / r["sim_myr"]
    p = tmp_path / "galaxy.csv"
    with open(p, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=HEADER.split(","))
        w.writeheader()
        w.writerows(rows)
    with open(p) as f:
        lines = cost_law.law(list(csv.DictReader(f)))
    text = "\n".join(lines)
    n = [r["particles"] for r in rows]
    steps_per_myr = [r["steps"] / r["sim_myr"] for r in rows]
    e_steps, _ = cost_law.fit(n, steps_per_myr)
    # The rounded step counts stay within 1e-3 of the power 0.3.
    assert abs(e_steps - 0.3) < 1e-3, e_steps
    e_step, _ = cost_law.fit(n, [r["wall_s"] / r["steps"] for r in rows])
    assert abs(e_step - 0.9) < 1e-9, e_step
    e_total, _ = cost_law.fit(n, [r["wall_s_per_myr"] for r in rows])
    assert abs(e_total - (e_steps + e_step)) < 1e-9
    assert f"N^{e_total:.3f}" in text and "gravity per step ~ N^0.900" in text, text
    assert math.isclose(cost_law.fit([1, 10], [3, 30])[0], 1.0)
