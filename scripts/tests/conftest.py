"""Shared fixtures: where the baryon binary and the project root are."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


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


def free_endpoint():
    """A loopback TCP endpoint nothing listens on now."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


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
