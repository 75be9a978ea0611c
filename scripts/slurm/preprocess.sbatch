#!/bin/bash
# Slurm array job: htkit preprocess split over 16 tasks (task i does shards i, i+16, ...).
#   sbatch scripts/slurm/preprocess.sbatch <csv dir> <map dir> <out dir> [preprocess options, e.g. --config f.toml --label]
# Submit from the repository root (tasks run there). The binary: $HTKIT_BIN, else where cargo
# put the release build (scripts/htkit_bin.sh: $CARGO_TARGET_DIR, build.target-dir, else
# target/release/htkit).
# Exit 1 of htkit ("finished, some inputs rejected": they are listed in
# <out>/rejections.part-i-of-n.tsv) is counted as success, so that `--dependency=afterok`
# chains go on; exit 2 (the run could not be done) fails the task.
#SBATCH --job-name=htkit-preprocess
#SBATCH --array=0-15
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -uo pipefail
# $HTKIT_BIN, else where cargo put the release build (run from the repository root).
BIN=${HTKIT_BIN:-$(scripts/htkit_bin.sh)} || exit 2
n=${SLURM_ARRAY_TASK_COUNT:-16}
"$BIN" preprocess --csv-dir "$1" --map-dir "$2" --out "$3" \
    --partition "$SLURM_ARRAY_TASK_ID/$n" --threads "${SLURM_CPUS_PER_TASK:-0}" "${@:4}"
rc=$?
[ "$rc" -eq 1 ] && { echo "task $SLURM_ARRAY_TASK_ID: some inputs rejected (see $3/rejections.part-$SLURM_ARRAY_TASK_ID-of-$n.tsv)"; exit 0; }
exit "$rc"
