"""The report's pattern speed: a stellar m = 2 phase that turns at known
rates (a bar at 31 and a spiral at 20 km/s/kpc, the seed's numbers, written
wrapped to (-pi, pi] every Myr as diagnostics/fourier_m2.csv has it) is read
back at those rates. Reference: the analytic rotation phi = 2 Omega t."""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import sb_galaxy_report as rep  # noqa: E402


def test_pattern_speeds_read_back_the_rotation(tmp_path):
    d = tmp_path / "diagnostics"
    d.mkdir()
    rows = ["t_myr,component,r_in_kpc,r_out_kpc,amplitude,phase_rad"]
    for t in np.arange(0.0, 801.0, 1.0):
        for r_in in np.arange(0.0, 12.0, 0.5):
            omega = 31.0 if r_in + 0.5 <= 4.0 else 20.0
            phi = 2.0 * omega * rep.KMS_KPC_RAD_MYR * t + 0.3 * r_in
            wrapped = (phi + np.pi) % (2 * np.pi) - np.pi
            rows.append(f"{t:.4f},stars,{r_in},{r_in + 0.5},0.1,{wrapped:.6f}")
            rows.append(f"{t:.4f},gas,{r_in},{r_in + 0.5},0.1,0.0")
    (d / "fourier_m2.csv").write_text("\n".join(rows) + "\n")
    bar, spiral, (t0, t1) = rep.pattern_speeds(tmp_path)
    assert (t0, t1) == (500.0, 800.0)
    assert abs(bar - 31.0) < 0.01, bar
    assert abs(spiral - 20.0) < 0.01, spiral
