"""scripts/live_plot.py draws the live stats and clouds of a running node into a PNG.

Reference: the PNG signature and a size only a drawn figure reaches; the plot
reads the same topics the Zenoh interop test checks value by value.
"""
import subprocess
import sys

from conftest import ROOT, Node, free_endpoint


def test_live_plot_writes_png(baryon, tmp_path):
    endpoint = free_endpoint()
    node = Node([baryon, "run", "config/plummer.toml", "--quiet", "--out", str(tmp_path / "run"),
                 "--set", "ic.n=2000", "--set", "time.end_myr=2000",
                 "--set", f'live.zenoh_listen=["{endpoint}"]'])
    try:
        png = tmp_path / "live.png"
        subprocess.run([sys.executable, str(ROOT / "scripts/live_plot.py"), "--connect", endpoint,
                        "--seconds", "3", "--png", str(png)], check=True, timeout=60)
    finally:
        node.kill()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
