#!/bin/bash
# Slurm array job: htkit eval split over 4 tasks (task i scores shards i, i+4, ...), each
# writing part i of 4 into <report dir>; then merge them into the report:
#   jobid=$(sbatch --parsable scripts/slurm/eval.sbatch <scenes dir> <report dir> <model> [eval options])
#   sbatch --dependency=afterok:$jobid scripts/slurm/merge.sbatch <report dir>
# The merged report equals a single run's (timings aside). Eval exits 0 or 2 (no exit 1).
#SBATCH --job-name=htkit-eval
#SBATCH --array=0-3
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -uo pipefail
# $HTKIT_BIN, else where cargo put the release build (run from the repository root).
BIN=${HTKIT_BIN:-$(scripts/htkit_bin.sh)} || exit 2
n=${SLURM_ARRAY_TASK_COUNT:-4}
scenes=$1; out=$2; model=$3; shift 3
exec "$BIN" eval --scenes "$scenes" --out "$out" --model "$model" "$@" \
    --partition "$SLURM_ARRAY_TASK_ID/$n" --threads "${SLURM_CPUS_PER_TASK:-0}" --quiet
