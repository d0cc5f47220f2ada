#!/usr/bin/env bash
# The whole test suite, from a fresh clone: installs what it needs (a Python venv
# with the pinned packages), builds the core alone and the full node, runs every
# Rust test and every Python test. Used by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/baryon-target}"
export CARGO_TERM_COLOR=never

echo "== system packages (C/C++ compilers, cmake, libhdf5-dev, python3-venv/-dev, iproute2, util-linux)"
bash scripts/system_deps.sh

echo "== python venv (.venv, scripts/requirements.txt)"
bash scripts/venv.sh

echo "== the core builds alone (no default features)"
cargo build --release --no-default-features --lib

echo "== rust tests"
cargo build --release --bins
cargo test --release

echo "== python tests (loopback only; Rerun analytics off)"
.venv/bin/python -m pytest -q scripts/tests
