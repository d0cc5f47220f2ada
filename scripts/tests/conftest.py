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
