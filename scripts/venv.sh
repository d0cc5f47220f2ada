#!/usr/bin/env bash
# The Python tools' virtual environment: .venv with the pinned packages of
# scripts/requirements.txt (pip runs only when that file changed since the
# last install here), Rerun's analytics off. Used by scripts/run.sh and
# scripts/test.sh, so the README's tool commands work after either.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x .venv/bin/python ]; then
  python3 -m venv .venv
fi
stamp=.venv/.requirements.sha256
want=$(sha256sum scripts/requirements.txt | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null || true)" != "$want" ]; then
  .venv/bin/python -m pip install -q --disable-pip-version-check -r scripts/requirements.txt
  echo "$want" > "$stamp"
fi
.venv/bin/rerun analytics disable >/dev/null 2>&1
