#!/usr/bin/env bash
# The main job from a fresh machine: installs the system libraries if needed,
# builds, and runs a scene (default config/sb_galaxy.toml); extra arguments
# go to `baryon run`, e.g. scripts/run.sh config/sb_galaxy.toml --set time.end_myr=100
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/baryon-target}"
bash scripts/system_deps.sh
# The Python tools (subscribe, set_param, live_plot, plot_run, ...) next to the run.
bash scripts/venv.sh || echo "warning: the Python tools' .venv could not be made (scripts/venv.sh); the run goes on" >&2
if [ $# -eq 0 ]; then set -- config/sb_galaxy.toml; fi
exec cargo run --release -- run "$@"
