"""HDF5 snapshots of a galaxy run are read by h5py and pynbody as GADGET/SWIFT
files with the right units; the diagnostics tables are drawn by plot_run.py;
the pattern speed of a synthetic rotating bar is recovered from its m = 2 phase.

References: the run's own stats.csv (masses), the internal unit definitions
(kpc, 1e10 Msun, km/s), and an analytic rotating pattern.
"""
import csv
import subprocess
import sys

import h5py
import numpy as np

from conftest import ROOT

sys.path.insert(0, str(ROOT / "scripts"))
import plot_run  # noqa: E402

PYNBODY_INI = """[gadgethdf-type-mapping]
gas: PartType0
dm: PartType1
star: PartType2, PartType3, PartType4
"""
KPC_CM = 3.085678e21
MASS_G = 1.989e43


def test_snapshots_read_by_h5py_and_pynbody(baryon, tmp_path):
    out = tmp_path / "run"
    subprocess.run(
        [baryon, "run", "config/sb_galaxy.toml", "--quiet", "--out", str(out),
         "--set", "ic.n_per_type=1500", "--set", "ic.relax_myr=0",
         "--set", "gravity.softening_kpc=0.6", "--set", "time.end_myr=12",
         "--set", "output.snapshot_every_myr=5", "--set", "output.galaxy_tables=true", "--set", "output.stats_every=1",
         "--set", "live.enabled=false", "--set", "output.mcap=false", "--set", "output.rerun=false"],
        cwd=ROOT, check=True, timeout=300)
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    assert [s.name for s in snaps] == ["snapshot_0000.hdf5", "snapshot_0001.hdf5", "snapshot_0002.hdf5"]
    stats = {int(r["step"]): r for r in csv.DictReader(open(out / "stats.csv"))}
    with h5py.File(snaps[-1]) as f:
        hd = f["Header"].attrs
        n = hd["NumPart_Total"]
        assert n[0] == f["PartType0/Masses"].shape[0] and n[1] == 1500
        assert n[2] + n[3] == 1500
        assert 9.999 <= hd["Time"] * 977.79 < 12.6
        for k in range(5):
            if n[k]:
                g = f[f"PartType{k}"]
                assert g["Coordinates"].shape == (n[k], 3) and g["Velocities"].shape == (n[k], 3)
                assert g["ParticleIDs"].dtype == np.uint64
        assert f["PartType0/Coordinates"].attrs["CGSConversionFactor"] == KPC_CM
        assert f["Units"].attrs["Unit length in cgs (U_L)"] == KPC_CM
        gas_mass = f["PartType0/Masses"][:].sum() * 1e10
        step = int(hd["Step"])
        if step in stats:
            assert abs(gas_mass / float(stats[step]["gas_mass_msun"]) - 1) < 1e-6
        pos = f["PartType0/Coordinates"][:]
        rho = f["PartType0/Density"][:]
        total = sum(f[f"PartType{k}/Masses"][:].sum() for k in range(5) if n[k]) * 1e10
        assert 0 <= f["PartType0/H2Fraction"][:].min() and f["PartType0/H2Fraction"][:].max() <= 1

    # pynbody, with the GADGET-2 type mapping baryon writes (disc and bulge
    # stars in PartType2 and 3; pynbody's default calls those dark matter),
    # given as a config.ini in the working directory as the README says.
    (tmp_path / "config.ini").write_text(PYNBODY_INI)
    np.save(tmp_path / "pos.npy", pos)
    np.save(tmp_path / "rho.npy", rho)
    check = f"""
import numpy as np, pynbody
s = pynbody.load({str(snaps[-1])!r})
assert len(s.gas) == {n[0]} and len(s.dm) == {n[1]} and len(s.star) == {n[2] + n[3] + n[4]}, (len(s.gas), len(s.dm), len(s.star))
assert np.allclose(s.gas["pos"].in_units("cm"), np.load("pos.npy") * {KPC_CM!r}, rtol=1e-10)
assert abs(float(s["mass"].in_units("g").sum()) / ({total!r} * 1.989e33) - 1) < 1e-10
assert np.allclose(s.gas["rho"].in_units("g cm**-3"), np.load("rho.npy") * {MASS_G / KPC_CM**3!r}, rtol=1e-8)
print("pynbody ok")
"""
    r = subprocess.run([sys.executable, "-c", check], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and "pynbody ok" in r.stdout, r.stderr

    written = plot_run.plot(out)
    assert set(written) == {"global.png", "profiles.png", "phase.png", "ks.png", "fourier.png", "vertical.png"}
    for w in written:
        assert (out / "plots" / w).stat().st_size > 10_000


def test_pattern_speed_of_a_rotating_bar():
    # A bar at 31 km/s/kpc (the seed's fig. 5.6) sampled every Myr for 400 Myr,
    # with the seed's phase convention phi = arctan(a/b) and some noise.
    rng = np.random.default_rng(1)
    t = np.arange(0.0, 400.0, 1.0)
    omega = 31.0 / plot_run.KPC_KM * plot_run.MYR_S  # rad/Myr
    a = 0.3 * np.cos(2 * (0.4 + omega * t))
    b = 0.3 * np.sin(2 * (0.4 + omega * t))
    amp = np.hypot(a, b) + 0.02 * rng.standard_normal(t.size)
    phase = np.arctan2(a, b) + 0.05 * rng.standard_normal(t.size)
    got = plot_run.pattern_speed(t, amp, phase)
    assert abs(got - 31.0) < 0.5, got
