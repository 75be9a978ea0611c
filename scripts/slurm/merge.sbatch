#!/bin/bash
# Slurm job (one task): htkit merge after an array job, for the single-run summary.json and
# rejections.tsv of a preprocess or label output, or the report of an eval's parts:
#   jobid=$(sbatch --parsable scripts/slurm/preprocess.sbatch <csv dir> <map dir> <out dir>)
#   sbatch --dependency=afterany:$jobid scripts/slurm/merge.sbatch <out dir>
# afterany: the merge runs whatever the tasks' exit status, and fails (exit 2, naming them) when
# a shard or part is missing; resubmit that task, then this job.
# Exit 1 (merged; some inputs rejected, listed in <dir>/rejections.tsv) counts as success.
#SBATCH --job-name=htkit-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=slurm-%x-%j.out
set -uo pipefail
# $HTKIT_BIN, else where cargo put the release build (run from the repository root).
BIN=${HTKIT_BIN:-$(scripts/htkit_bin.sh)} || exit 2
"$BIN" merge "$1"
rc=$?
[ "$rc" -eq 1 ] && { echo "merged; some inputs rejected (see $1/rejections.tsv)"; exit 0; }
exit "$rc"
