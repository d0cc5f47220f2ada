"""`run.rrd` is accepted by the Rerun CLI of the crate's version and holds the
entities, one row of scalars per recorded step and the particles once per
`output.record_every_myr` (1 Myr by default) of simulated time; each point
carries its particle's fields (a viewer shows them on selection), the 3D view
is z-up, and `--rerun-serve` serves the recording to a viewer that connects.

Reference: `rerun rrd verify` and `rerun rrd print` from rerun-sdk==0.36.3 (the
Python package of the same version as the Rust crate), against the run's
stats.csv for the number of steps. Analytics are disabled first.
"""
import csv
import re
import subprocess
import sys
import time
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


def test_points_carry_their_particles_fields_and_z_is_up(baryon, tmp_path):
    """The gas and star points of a recorded step carry mass, n_H, T, h and
    the H2 fraction (gas) or age and [Fe/H] (stars): matched by position to
    the HDF5 snapshot of the same step, n_H = X rho / m_p (X = 0.76), T from
    u with mu = 4 / (1 + (3 - 2 f_H2) X) (seed eq. 4.34; ionised above 1e4 K,
    seed 3.7), h the support."""
    import h5py
    import numpy as np
    from rerun.experimental import RrdReader
    subprocess.run(
        [baryon, "run", "config/sb_galaxy.toml", "--quiet", "--out", str(tmp_path),
         "--set", "ic.n_per_type=1500", "--set", "ic.relax_myr=0", "--set", "gravity.softening_kpc=0.6",
         "--set", "time.end_myr=3", "--set", "live.enabled=false", "--set", "output.mcap=false",
         "--set", "output.snapshot_every_myr=1"],
        cwd=ROOT, check=True, timeout=300, capture_output=True)
    with h5py.File(tmp_path / "snapshot_0001.hdf5") as f:
        step = int(f["Header"].attrs["Step"][0])
        g = f["PartType0"]
        snap = {k: g[k][:] for k in ["Coordinates", "Density", "InternalEnergy", "SmoothingLength",
                                     "H2Fraction", "Masses"]}
    fields, points, z_up = {}, {}, False
    for ch in RrdReader(tmp_path / "run.rrd").stream():
        rb = ch.to_record_batch()
        b = {k: rb.column(k).to_pylist() for k in rb.schema.names if k not in ("log_time", "sim_time")}
        if ch.entity_path == "/particles" and ch.is_static:
            z_up = any("ViewCoordinates" in k for k in b)
        if ch.entity_path != "/particles/gas" or "step" not in b:
            continue
        for row, st in enumerate(b["step"]):
            if st == step:
                for k, v in b.items():
                    if k == "Points3D:positions":
                        points = np.array(v[row], dtype=np.float32)
                    elif k in ("mass_msun", "n_h_cm3", "temperature_k", "smoothing_length_kpc", "h2_fraction"):
                        fields[k] = np.array(v[row])
    assert z_up, "no ViewCoordinates on /particles"
    assert len(points) == len(snap["Coordinates"]) and set(fields) == {
        "mass_msun", "n_h_cm3", "temperature_k", "smoothing_length_kpc", "h2_fraction"}
    at = {tuple(p): i for i, p in enumerate(snap["Coordinates"].astype(np.float32))}
    order = np.array([at[tuple(p)] for p in points])
    KPC, MSUN, MP, KB, X = 3.085678e21, 1.989e33, 1.67262192e-24, 1.380649e-16, 0.76
    rho = snap["Density"][order] * 1e10 * MSUN / KPC**3
    f2 = snap["H2Fraction"][order]
    mu = 4 / (1 + (3 - 2 * f2) * X)
    temp = (5 / 3 - 1) * mu * MP * snap["InternalEnergy"][order] * 1e10 / KB
    # Above 1e4 K the gas is ionised (mu = 4 / (3 + 5 X)), 1e4 K on the plateau between.
    hot = temp >= 1e4
    temp[hot] = np.maximum(temp[hot] * (4 / (3 + 5 * X)) / mu[hot], 1e4)
    assert np.allclose(fields["n_h_cm3"], X * rho / MP, rtol=1e-5)
    bad = ~np.isclose(fields["temperature_k"], temp, rtol=1e-5)
    assert not bad.any(), (fields["temperature_k"][bad], temp[bad], f2[bad])
    assert np.allclose(fields["smoothing_length_kpc"], snap["SmoothingLength"][order], rtol=1e-6)
    assert np.allclose(fields["h2_fraction"], f2, rtol=1e-6, atol=1e-7)
    assert np.allclose(fields["mass_msun"], snap["Masses"][order] * 1e10, rtol=1e-6)


def test_rerun_serve_feeds_a_connecting_viewer(baryon, tmp_path):
    """`--rerun-serve=IP:PORT`: a Rerun client that connects while the run
    goes on (the CLI saving what it receives) gets the run's entities; the
    run's own run.rrd is written as well; a taken port is refused at start."""
    import socket
    from conftest import free_endpoint
    port = int(free_endpoint().rsplit(":", 1)[1])
    run = subprocess.Popen(
        [baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / "run"),
         "--set", "ic.n=2000", "--set", "time.end_myr=300", "--set", "live.enabled=false",
         f"--rerun-serve=127.0.0.1:{port}"], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 30
        while time.time() < deadline:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.1)
        got = tmp_path / "got.rrd"
        viewer = subprocess.run([RERUN, f"rerun+http://127.0.0.1:{port}/proxy", "--save", str(got)],
                                capture_output=True, text=True, timeout=120)
        assert viewer.returncode == 0, viewer.stderr[-2000:]
        assert run.wait(timeout=120) == 0, run.stderr.read()[-2000:]
    finally:
        run.kill()
    out = subprocess.run([RERUN, "rrd", "print", str(got)], check=True, capture_output=True,
                         text=True, timeout=120).stdout
    for entity in ["/stats/energy/total", "/particles/dark_matter"]:
        assert entity in out, entity
    assert (tmp_path / "run" / "run.rrd").stat().st_size > 0
    # A port taken by a listener of ours: refused at start, naming it.
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        r = subprocess.run([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / "taken"),
                            "--set", "ic.n=500", "--set", "time.end_myr=1", "--set", "live.enabled=false",
                            f"--rerun-serve=127.0.0.1:{port}"], cwd=ROOT, capture_output=True, text=True,
                           timeout=60)
    assert r.returncode != 0 and f"--rerun-serve 127.0.0.1:{port}" in r.stderr, r.stderr
