#!/usr/bin/env bash
# The test command: ruff over scripts/, python/ and conftest.py (lint only), cargo fmt --check and clippy
# (warnings are errors), Rust unit, integration and end-to-end tests, the htkit package
# pip-installed into .venv (the binary of that release build, no second compile), mypy over it,
# the Python tests against the installed package (python/tests, the package's: htkit.shards and
# htkit.layout against the Rust outputs, the Dataset, the HT model, its training and ONNX export,
# AV2 metrics against av2-api's own, WOMD metrics against Waymo's op; scripts/tests, the scripts': shards open in pyarrow, polars
# and DuckDB, the ONNX fixtures, predictions and submission files, the helper scripts), then
# every command of the README as written. Needs ../shared/data beside the repository.
# The Rust tests run in the release profile, so the build of scripts/run_sample.sh serves both
# (one compile of the dependencies, ~8 min cold on 2 cores), and the package reuses it.
set -euo pipefail
cd "$(dirname "$0")/.."
# step KEY TEXT: the step's banner. With HTKIT_STEP_LOG=<file>, each step's wall time is
# appended there as `KEY<TAB>seconds`, and at the end the disk the outputs take: what
# scripts/readme_figures.py turns into the README's table of a fresh clone's run.
step_key=""
step() {
    if [ -n "${HTKIT_STEP_LOG:-}" ] && [ -n "$step_key" ]; then
        printf 'step %s\t%s\n' "$step_key" $((SECONDS - step_at)) >> "$HTKIT_STEP_LOG"
    fi
    step_key=$1 step_at=$SECONDS
    shift
    printf '\n== %s\n' "$*"
}
start=$SECONDS
if [ -n "${HTKIT_STEP_LOG:-}" ]; then
    mkdir -p "$(dirname "$HTKIT_STEP_LOG")"
    printf 'start\t%s\tload %s\n' "$(date -u +%Y-%m-%d)" "$(cut -d' ' -f1-3 /proc/loadavg)" > "$HTKIT_STEP_LOG"
fi
step python_env "Python environment (.venv)"
scripts/setup_python.sh
step ruff "ruff (Python lint)"
.venv/bin/ruff check scripts/ python/ conftest.py
step fmt_clippy "cargo fmt --check; cargo clippy --all-targets -D warnings"
cargo fmt --check
cargo clippy --release --all-targets --locked --quiet -- -D warnings
step cargo_test "cargo test --release (reuses the release build of run_sample.sh; ~9 min from a cold clone without it)"
cargo test --release --locked
step install_htkit "the htkit package into .venv (scripts/install_htkit.sh: pip install ., the release build above reused; ~3 s)"
scripts/install_htkit.sh
step torch "PyTorch for the HT model's tests (scripts/setup_ht.sh: 2-4 min and 2.5 GB of wheels the first time)"
scripts/setup_ht.sh
step av2_api "av2-api metrics and submission modules for the parity tests (scripts/setup_av2.sh: ~25 s, ~150 MB the first time)"
scripts/setup_av2.sh
step womd_tools "WOMD's official tools for the metrics parity test, in their own venv (scripts/setup_womd_tools.sh .womd-tools: ~1 min, 1.2 GB the first time)"
WOMD_TF_PYTHON=$(scripts/setup_womd_tools.sh "$PWD/.womd-tools" | sed -n 's/^WOMD_TF_PYTHON=//p')
export WOMD_TF_PYTHON
step mypy "mypy (the types of python/htkit: pyproject.toml [tool.mypy])"
.venv/bin/mypy
step python_tests "Python tests, the package's (python/tests) and the scripts' (scripts/tests), against the installed package (.venv/bin/pytest: the source tree is not on sys.path)"
HT_REQUIRE_TORCH=1 HTKIT_REQUIRE_WOMD_TOOLS=1 HTKIT_BIN="$PWD/.venv/bin/htkit" .venv/bin/pytest -q python/tests scripts/tests
step readme "README commands, as written"
.venv/bin/python scripts/check_readme.py
step slurm "the Slurm job scripts on a real Slurm (scripts/ci/slurm_test.sh; about 1 min; skipped without one)"
scripts/ci/slurm_test.sh
step done "all tests passed in $((SECONDS - start)) s"
if [ -n "${HTKIT_STEP_LOG:-}" ]; then
    printf 'total\t%s\tload %s\n' $((SECONDS - start)) "$(cut -d' ' -f1-3 /proc/loadavg)" >> "$HTKIT_STEP_LOG"
    for d in target .venv .womd-tools; do
        if [ -d "$d" ]; then printf 'disk %s\t%s\n' "$d" "$(du -sb "$d" | cut -f1)" >> "$HTKIT_STEP_LOG"; fi
    done
fi
