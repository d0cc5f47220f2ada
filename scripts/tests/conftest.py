"""Shared fixtures: where the baryon binary and the project root are."""
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "scripts"))
from baryon_ros import free_endpoint, zenoh_session  # noqa: E402,F401  (re-exported for the tests)


def baryon_bin():
    if os.environ.get("BARYON_BIN"):
        return os.environ["BARYON_BIN"]
    target = os.environ.get("CARGO_TARGET_DIR", str(Path.home() / ".cache/baryon-target"))
    return str(Path(target) / "release" / "baryon")


@pytest.fixture
def baryon():
    return baryon_bin()


@pytest.fixture
def root():
    return ROOT


class Node:
    """A `baryon` process (run or replay) for a test: `wait()` lets it end by
    itself within `timeout` seconds (killed after that) and returns its stderr."""

    def __init__(self, args, timeout=60.0):
        import subprocess
        import time

        self.proc = subprocess.Popen(args, cwd=ROOT, stderr=subprocess.PIPE, text=True)
        self.deadline = time.time() + timeout

    def running(self):
        import time

        return self.proc.poll() is None and time.time() < self.deadline

    def wait(self):
        import time

        while self.running():
            time.sleep(0.05)
        if self.proc.poll() is None:
            self.proc.kill()
        err = self.proc.communicate(timeout=30)[1]
        assert self.proc.returncode == 0, err
        return err

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.communicate(timeout=30)


def client_mode_node(baryon, out, endpoint):
    """A long Plummer run whose node is a Zenoh client of the router at
    `endpoint` (no recordings); stop it with SIGINT."""
    import subprocess

    return subprocess.Popen(
        [baryon, "run", "config/plummer.toml", "--quiet", "--out", str(out),
         "--set", "ic.n=2000", "--set", "time.end_myr=1e6", "--set", "output.mcap=false",
         "--set", "output.rerun=false", "--set", 'live.zenoh_mode="client"',
         "--set", f'live.zenoh_connect=["{endpoint}"]'],
        cwd=ROOT, stderr=subprocess.PIPE, text=True)


def cloud_records(rows, every_myr=1.0):
    """How many times a recording holds the clouds of a run whose stats rows
    (one per recorded step) are `rows`: at the first step at or after each
    multiple of `every_myr` of simulated time (the run starts on one)."""
    import math
    return len({math.floor(float(r["t_myr"]) / every_myr + 1e-9) for r in rows})


def need_netns():
    """Skip, saying why, where a loopback-only network namespace cannot be made
    (it needs root or CAP_SYS_ADMIN): DDS discovery must not leave the machine."""
    r = subprocess.run(["unshare", "-n", "true"], capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        pytest.skip(f"no network namespace here (unshare -n: {r.stderr.strip()}); the DDS test needs one")


def in_netns(script):
    """Runs the bash `script` in a loopback-only network namespace (lo up with
    multicast and a 224.0.0.0/4 route, what DDS discovery needs), or skips."""
    need_netns()
    setup = "set -e\nip link set lo up\nip link set lo multicast on\nip route add 224.0.0.0/4 dev lo\n"
    r = subprocess.run(["unshare", "-n", "bash", "-c", setup + script], cwd=ROOT, capture_output=True,
                       text=True, timeout=180)
    assert r.returncode == 0, r.stderr[-3000:]
