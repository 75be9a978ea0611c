#!/usr/bin/env bash
# Extends .venv (scripts/setup_python.sh) with the parts of av2-api (PyPI `av2`) that the parity
# tests use: its metrics and submission modules (scripts/requirements-av2.txt, --no-deps; a few
# seconds, ~25 MB). The tests that need it skip where it is missing.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_python.sh
stamp=.venv/.requirements-av2.sha256
want=$(sha256sum scripts/requirements-av2.txt | cut -d' ' -f1)
if [ "$(cat "$stamp" 2>/dev/null)" != "$want" ]; then
    .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-deps -r scripts/requirements-av2.txt
    .venv/bin/python -c "import av2.datasets.motion_forecasting.eval.metrics, av2.datasets.motion_forecasting.eval.submission"
    echo "$want" > "$stamp"
fi
