#!/usr/bin/env bash
# Installs this checkout as the htkit package into .venv (scripts/setup_python.sh): the `htkit`
# command into .venv/bin and `import htkit` (python/htkit) into its site-packages, as
# `pip install .` does for a Python user. The build backend is the pinned maturin already in .venv
# (--no-build-isolation: no download of it into a throw-away environment); it builds with cargo's
# release profile, --locked, into cargo's own target directory, so after `cargo build --release
# --locked` (scripts/run_sample.sh) or `cargo test --release --locked` (scripts/test.sh) nothing
# is compiled again: maturin copies target/release/htkit into the wheel (measured in
# python/README.md). Installed the same way every time (a non-editable copy: the tests import
# the installed package, not the source tree).
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_python.sh
PATH="$PWD/.venv/bin:$PATH" .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-build-isolation .
