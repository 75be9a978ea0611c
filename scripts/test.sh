#!/usr/bin/env bash
# The test command: Rust unit, integration and end-to-end tests, then the Python tests
# (shards open in pyarrow, polars and DuckDB). Needs ../shared/data beside the repository.
set -euo pipefail
cd "$(dirname "$0")/.."
scripts/setup_python.sh
cargo test --locked
cargo build --locked --quiet
HTKIT_BIN="$PWD/target/debug/htkit" .venv/bin/python -m pytest -q scripts/tests
