"""The Python tools install as the package baryon_tools (pyproject.toml):
the wheel built by pip holds every tool, the baryon_msgs definitions and the
console commands, and the installed commands run outside the repository with
the message types read from the package.

Reference: the repository's own msgs/ (the packaged copies are identical) and
the tools' own command lines.
"""
import subprocess
import sys
import zipfile

from conftest import ROOT

COMMANDS = ["baryon-subscribe", "baryon-set-param", "baryon-live-plot", "baryon-mcap-summary",
            "baryon-plot-run", "baryon-sb-galaxy-report", "baryon-accuracy-report", "baryon-energy-budget"]


def test_tools_install_with_their_commands_and_messages(tmp_path):
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path / "wheel"),
                        str(ROOT)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (wheel,) = (tmp_path / "wheel").glob("baryon_tools-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for msg in sorted((ROOT / "msgs").rglob("*.msg")) + sorted((ROOT / "msgs").rglob("*.srv")):
        inside = f"baryon_tools/msgs/{msg.relative_to(ROOT / 'msgs')}"
        assert zipfile.ZipFile(wheel).read(inside) == msg.read_bytes(), inside
    assert not any("/tests/" in n for n in names)
    entry = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    assert all(f"{c} = baryon_tools." in entry for c in COMMANDS), entry

    # Installed beside the venv's dependencies, run from outside the repository.
    site = tmp_path / "site"
    r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin", "HOME": str(tmp_path)}
    for c in COMMANDS:
        r = subprocess.run([str(site / "bin" / c), "--help"], cwd=tmp_path, env=env, capture_output=True,
                           text=True, timeout=60)
        assert r.returncode in (0, 1) and "Traceback" not in r.stderr, (c, r.stderr[-2000:])
    r = subprocess.run([sys.executable, "-c", (
        "import baryon_tools.baryon_ros as b; ts = b.service_typestore(); "
        "print(b.__file__); print(sorted(t for t in ts.types if t.startswith('baryon_msgs')))")],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr[-2000:]
    where, types = r.stdout.splitlines()
    assert where.startswith(str(site))
    assert "baryon_msgs/msg/GalaxyStats" in types and "baryon_msgs/msg/Branch_Request" in types
