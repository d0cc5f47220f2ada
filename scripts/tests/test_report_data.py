"""The report's kept data: a run folder's small outputs (config.toml,
stats.csv, births.csv, every diagnostics table) go into one archive and come
back byte for byte, and nothing else does (no snapshot, recording or
checkpoint); the same data give the same archive bytes (so git stores one
copy). Reference: the files as written."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import sb_galaxy_report as rep  # noqa: E402


def test_kept_data_round_trips(tmp_path):
    run = tmp_path / "runs" / "noh2_afb0.01"
    (run / "diagnostics").mkdir(parents=True)
    files = {
        "config.toml": "[scene]\nname = \"sb_galaxy_no_h2\"\n",
        "stats.csv": "step,t_myr,wall_s\n0,0.0,0.1\n16,1.25,0.9\n",
        "births.csv": "id,t_myr,mass_msun\n7,1.0,25000\n",
        "diagnostics/profiles.csv": "t_myr,r_kpc,sigma_gas\n" + "".join(f"50,{r},{1.0 / (1 + r)}\n" for r in range(40)),
        "diagnostics/fourier_m2.csv": "t_myr,component,amplitude\n1,stars,0.1\n",
    }
    for name, text in files.items():
        (run / name).write_text(text)
    for skipped in ("checkpoint.bin", "snapshot_0001.hdf5", "run.mcap", "run.rrd"):
        (run / skipped).write_bytes(b"\0" * 64)
    a = rep.keep_data(run, tmp_path / "data" / "noh2_afb0.01.tar.xz")
    first = a.read_bytes()
    # Rewritten files with the same contents: the same archive.
    for name, text in files.items():
        (run / name).write_text(text)
    assert rep.keep_data(run, a).read_bytes() == first
    back = tmp_path / "back"
    rep.unpack_data(a, back)
    got = sorted(p.relative_to(back).as_posix() for p in back.rglob("*") if p.is_file())
    assert got == sorted(files), got
    for name, text in files.items():
        assert (back / name).read_text() == text
