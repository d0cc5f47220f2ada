"""HDF5 snapshots of a galaxy run are read by h5py, pynbody, swiftsimio and yt
with the right units and carry their provenance; the diagnostics tables are
drawn by plot_run.py; the pattern speed of a synthetic rotating bar is
recovered from its m = 2 phase.

References: the run's own stats.csv (masses), the internal unit definitions
(kpc, 1e10 Msun, km/s), and an analytic rotating pattern.
"""
import csv
import subprocess
import sys

import h5py
import numpy as np
import pytest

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


RUN_ARGS = ["run", "config/sb_galaxy.toml", "--quiet",
            "--set", "ic.n_per_type=1500", "--set", "ic.relax_myr=0",
            "--set", "gravity.softening_kpc=0.6", "--set", "time.end_myr=12",
            "--set", "output.snapshot_every_myr=5", "--set", "output.galaxy_tables=true",
            "--set", "output.stats_every=1", "--set", "live.enabled=false",
            "--set", "output.mcap=false", "--set", "output.rerun=false"]
TIME_S = KPC_CM / 1e5


@pytest.fixture(scope="module")
def galaxy_run(tmp_path_factory):
    from conftest import baryon_bin
    out = tmp_path_factory.mktemp("galaxy") / "run"
    subprocess.run([baryon_bin(), *RUN_ARGS, "--out", str(out)], cwd=ROOT, check=True, timeout=300)
    return out


def test_snapshots_read_by_h5py_and_pynbody(galaxy_run, tmp_path):
    out = galaxy_run
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    assert [s.name for s in snaps] == ["snapshot_0000.hdf5", "snapshot_0001.hdf5", "snapshot_0002.hdf5"]
    stats = {int(r["step"]): r for r in csv.DictReader(open(out / "stats.csv"))}
    with h5py.File(snaps[-1]) as f:
        hd = f["Header"].attrs
        n = hd["NumPart_Total"]
        assert n[0] == f["PartType0/Masses"].shape[0] and n[1] == 1500
        assert n[2] + n[3] == 1500
        assert 9.999 <= hd["Time"][0] * 977.79 < 12.6
        for k in range(5):
            if n[k]:
                g = f[f"PartType{k}"]
                assert g["Coordinates"].shape == (n[k], 3) and g["Velocities"].shape == (n[k], 3)
                assert g["ParticleIDs"].dtype == np.uint64
        assert f["PartType0/Coordinates"].attrs[
            "Conversion factor to CGS (not including cosmological corrections)"][0] == KPC_CM
        assert f["Units"].attrs["Unit length in cgs (U_L)"][0] == KPC_CM
        gas_mass = f["PartType0/Masses"][:].sum() * 1e10
        step = int(hd["Step"][0])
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


def test_snapshots_read_by_swiftsimio_and_yt_with_provenance(galaxy_run, baryon):
    """swiftsimio (SWIFT's reader) and yt (its GADGET frontend, through
    baryon_snap.yt_load) read the same values as h5py times the internal unit
    definitions; the Provenance group names the code, commit, command line,
    seed and configuration of the run."""
    import tomllib

    import swiftsimio
    import unyt

    from baryon_snap import yt_load
    snap = sorted(galaxy_run.glob("snapshot_*.hdf5"))[-1]
    with h5py.File(snap) as f:
        rho = f["PartType0/Density"][:] * MASS_G / KPC_CM**3
        u = f["PartType0/InternalEnergy"][:] * 1e10
        h = f["PartType0/SmoothingLength"][:] * KPC_CM
        pos = f["PartType0/Coordinates"][:] * KPC_CM
        birth = f["PartType4/StellarFormationTime"][:] * TIME_S
        t = f["Header"].attrs["Time"][0] * TIME_S
        prov = dict(f["Provenance"].attrs)
        n4 = f["Header"].attrs["NumPart_Total"][4]
    assert n4 > 0, "the galaxy formed no star: no birth times to read"

    d = swiftsimio.load(str(snap))

    def same(arr, cgs, unit):
        """The values as stored (h5py's), times the unit: swiftsimio rounds
        each base unit to 5 significant figures (find_nearest_base_unit)."""
        raw = cgs / float((1 * arr.units).to_value(unit))
        assert np.allclose(arr.value, raw, rtol=5e-5, atol=0)
        return np.asarray(arr.value)

    with h5py.File(snap) as f:
        stored = {k: f[k][:] for k in ["PartType0/Density", "PartType0/InternalEnergy",
                                       "PartType0/SmoothingLength", "PartType4/StellarFormationTime"]}
    assert np.array_equal(same(d.gas.densities, rho, "g/cm**3"), stored["PartType0/Density"])
    assert np.array_equal(same(d.gas.internal_energies, u, "cm**2/s**2"), stored["PartType0/InternalEnergy"])
    same(d.gas.coordinates, pos, "cm")
    # SWIFT's h is the support over its kernel gamma.
    assert np.allclose(d.gas.smoothing_lengths.value * 1.825742, stored["PartType0/SmoothingLength"],
                       rtol=1e-12, atol=0)
    assert np.array_equal(same(d.stars.birth_times, birth, "s"), stored["PartType4/StellarFormationTime"])
    assert abs(d.metadata.time.to_value("s") / t - 1) < 5e-5
    assert d.metadata.gas_gamma == pytest.approx(5 / 3)
    assert d.metadata.run_name == "sb_galaxy"

    ds = yt_load(snap)
    ad = ds.all_data()
    assert np.allclose(ad["PartType0", "Density"].to_value("g/cm**3"), rho, rtol=1e-10, atol=0)
    assert np.allclose(ad["PartType0", "InternalEnergy"].to_value("cm**2/s**2"), u, rtol=1e-10, atol=0)
    assert np.allclose(ad["PartType0", "Coordinates"].to_value("cm"), pos, rtol=1e-10, atol=0)
    assert abs(float(ds.current_time.to_value("s")) / t - 1) < 1e-10
    # The domain holds every particle, centred on the galaxy.
    lo, hi = ds.domain_left_edge.to_value("cm"), ds.domain_right_edge.to_value("cm")
    assert np.all(lo <= pos.min(axis=0)) and np.all(pos.max(axis=0) <= hi)
    assert np.allclose(lo, -hi)
    assert ad["gas", "temperature"].min() > 0 * unyt.K

    head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    assert prov["Git Revision"] in (head, "unknown")
    assert prov["Code Version"] == subprocess.run([baryon, "--version"], capture_output=True,
                                                  text=True).stdout.split()[-1]
    assert prov["Command line"].split(" ", 1)[1].startswith(" ".join(RUN_ARGS)), prov["Command line"]
    written = tomllib.loads((galaxy_run / "config.toml").read_text())
    assert tomllib.loads(prov["Configuration"]) == written
    assert int(prov["Run seed"][0]) == written["scene"]["seed"]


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


def test_snapshots_hold_the_state_at_their_time(baryon, tmp_path):
    """Snapshots hold each particle's state at the snapshot's time, not at the
    middle of its step (where kick-drift-kick keeps velocities and entropies):
    the Sedov blast, at rest in its initial conditions, has no kinetic energy
    in its t = 0 snapshot, and the kinetic + thermal energy that
    energy_budget.py reads from the final snapshot is the run's own e_tot at
    that synchronised step."""
    import energy_budget
    out = tmp_path / "sedov"
    end = "49.784782364293434"
    subprocess.run([baryon, "run", "config/sedov.toml", "--quiet", "--out", str(out),
                    "--set", "ic.n_side=16", "--set", f"output.snapshot_every_myr={end}",
                    "--set", "live.enabled=false", "--set", "output.mcap=false",
                    "--set", "output.rerun=false"], cwd=ROOT, check=True, timeout=120)
    first, last = sorted(out.glob("snapshot_*.hdf5"))
    t0, k0, th0 = energy_budget.energies(first)
    t1, k1, th1 = energy_budget.energies(last)
    rows = list(csv.DictReader(open(out / "stats.csv")))
    assert t0 == 0.0 and abs(t1 * TIME_S / plot_run.MYR_S - float(end)) < 1e-2
    assert abs(k0) <= 1e-12 * th0, k0
    assert abs(th0 - float(rows[0]["e_thermal"])) <= 1e-9 * th0
    end_row = rows[-1]
    assert int(end_row["n_active"]) == 16 ** 3, "the run ends on a synchronised step"
    e_run = float(end_row["e_kin"]) + float(end_row["e_thermal"])
    assert k1 > 0.1 * e_run, "the blast moves"
    assert abs(k1 + th1 - e_run) <= 1e-9 * e_run, (k1 + th1, e_run)
