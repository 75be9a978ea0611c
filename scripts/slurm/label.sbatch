#!/bin/bash
# Slurm array job: htkit label split over 16 tasks, after the preprocess array:
#   jobid=$(sbatch --parsable scripts/slurm/preprocess.sbatch <csv dir> <map dir> <out dir>)
#   sbatch --dependency=afterany:$jobid scripts/slurm/label.sbatch <out dir> [label options, e.g. --config f.toml]
# afterany: label waits for every preprocess task to end, whatever its exit status; a scene
# shard that is missing is listed in the label rejections, and resubmitting the preprocess
# task redoes only its missing shards. Exit 1 (some scene shards rejected) counts as success.
#SBATCH --job-name=htkit-label
#SBATCH --array=0-15
#SBATCH --cpus-per-task=2
#SBATCH --output=slurm-%x-%A_%a.out
set -uo pipefail
# $HTKIT_BIN, else where cargo put the release build (run from the repository root).
BIN=${HTKIT_BIN:-$(scripts/htkit_bin.sh)} || exit 2
n=${SLURM_ARRAY_TASK_COUNT:-16}
"$BIN" label --scenes "$1" --partition "$SLURM_ARRAY_TASK_ID/$n" --threads "${SLURM_CPUS_PER_TASK:-0}" "${@:2}"
rc=$?
[ "$rc" -eq 1 ] && { echo "task $SLURM_ARRAY_TASK_ID: some scene shards rejected (see $1/labels/rejections.part-$SLURM_ARRAY_TASK_ID-of-$n.tsv)"; exit 0; }
exit "$rc"
