#!/usr/bin/env bash
# Preprocess throughput and peak memory on the shared CSVs replicated to >= 10,000 sequences
# (symbolic links), next to the floor: merely reading and parsing the same CSVs (htkit check).
#   scripts/bench.sh [COPIES] [THREADS]
set -euo pipefail
cd "$(dirname "$0")/.."
COPIES=${1:-51}
THREADS=${2:-0}
DATA=$(realpath ../shared/data/argoverse1)
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$WORK/csv"
i=0
for r in $(seq 1 "$COPIES"); do
    for f in "$DATA"/csv/numbered_1_to_200/*.csv "$DATA"/csv/forecasting_sample/*.csv; do
        ln -s "$f" "$WORK/csv/$i.csv"
        i=$((i + 1))
    done
done
echo "benchmark: $i sequences ($COPIES copies of the shared CSVs), release build, threads=$THREADS ($(nproc) cores)"
cargo build --release --locked --quiet
BIN=target/release/htkit
cat "$WORK"/csv/*.csv > /dev/null   # warm the page cache for both runs
echo "--- floor: read and parse only"
$BIN check --csv-dir "$WORK/csv" --threads "$THREADS" --quiet
echo "--- preprocess"
$BIN preprocess --csv-dir "$WORK/csv" --map-dir "$DATA/maps/derived_vector_maps" --out "$WORK/out" \
    --threads "$THREADS" --quiet || true
echo "--- label"
/usr/bin/env time -f "label peak memory %M KiB" $BIN label --scenes "$WORK/out" --threads "$THREADS" --quiet 2> "$WORK/label.time" || true
python3 - "$WORK/out/summary.json" "$WORK/out/labels/summary.json" "$WORK/label.time" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
l = json.load(open(sys.argv[2]))
print(f"preprocess: {s['scenes_written']} scenes in {s['seconds']:.2f} s = {s['sequences_per_second']:.0f} sequences/s, "
      f"peak memory {s['peak_rss_mib']:.0f} MiB, {s['threads']} threads")
mem = open(sys.argv[3]).read().strip().splitlines()
print(f"label: {l['all']['scenes']} scenes, {l['all']['agents']} agents in {l['seconds']:.2f} s = {l['scenes_per_second']:.0f} scenes/s"
      + (f", {mem[-1]}" if mem else ""))
both = s['seconds'] + l['seconds']
print(f"preprocess + label: {s['scenes_written'] / both:.0f} sequences/s")
PY
du -sh "$WORK/out" | awk '{print "output size: " $1}'
echo "--- eval (--agents all): built-in cv, then the CV ONNX fixture"
for model in cv tests/fixtures/cv_k6.onnx; do
    $BIN eval --scenes "$WORK/out" --model "$model" --agents all --threads "$THREADS" --out "$WORK/report" --quiet
    python3 - "$WORK/report/report.json" <<'PY'
import json, sys
report = json.load(open(sys.argv[1]))
r, threads = report["results"][0], report["config"]["threads"]
inference = r["inference_seconds"] / threads  # summed over worker threads
print(f"eval {r['model']}: {r['scenes']} scenes in {r['seconds']:.2f} s = {r['scenes_per_second']:.0f} scenes/s; "
      f"inference alone {inference:.2f} s per thread, the rest {100 * (1 - inference / r['seconds']):.1f} % of the time")
PY
done
