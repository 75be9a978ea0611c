#!/usr/bin/env bash
# Preprocess throughput and peak memory on the shared CSVs replicated to >= 10,000 sequences
# (symbolic links), next to the floor: merely reading and parsing the same CSVs (htkit check);
# then label, preprocess --label (both in one pass), and eval with the built-in cv and with the
# CV ONNX fixture.
#   scripts/bench.sh [COPIES] [THREADS] [ROUNDS]
# With ROUNDS > 1 every step runs ROUNDS times and the last lines give the median and range of
# each figure: on a shared machine single runs drift by ±20 %.
# Old against new in one run: BENCH_BINS="old=/path/to/old/htkit new=target/release/htkit"
# runs every binary named, one after the other within each round (A B A B ...), and prefixes
# each figure with its name; without it, the build of this checkout is measured.
set -euo pipefail
cd "$(dirname "$0")/.."
COPIES=${1:-51}
THREADS=${2:-0}
ROUNDS=${3:-1}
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
echo "benchmark: $i sequences ($COPIES copies of the shared CSVs), release build, threads=$THREADS ($(nproc) cores), $ROUNDS round(s)"
cargo build --release --locked --quiet
BINS=${BENCH_BINS:-"htkit=$(scripts/htkit_bin.sh)"}   # where cargo put it ($CARGO_TARGET_DIR, build.target-dir)
cat "$WORK"/csv/*.csv > /dev/null   # warm the page cache for every run
: > "$WORK/figures.tsv"             # round, figure, value
for round in $(seq 1 "$ROUNDS"); do
  for spec in $BINS; do
    NAME=${spec%%=*}
    BIN=${spec#*=}
    [ "$ROUNDS" -gt 1 ] && echo "=== round $round: $NAME ($BIN)"
    [ "$ROUNDS" -gt 1 ] || echo "=== $NAME ($BIN)"
    rm -rf "$WORK/out" "$WORK/report"
    sync   # each step starts with no dirty pages of the previous one to write back
    echo "--- floor: read and parse only"
    "$BIN" check --csv-dir "$WORK/csv" --threads "$THREADS" --quiet 2>&1 | tee "$WORK/check.txt"
    sync
    echo "--- preprocess"
    "$BIN" preprocess --csv-dir "$WORK/csv" --map-dir "$DATA/maps/derived_vector_maps" --out "$WORK/out" \
        --threads "$THREADS" --quiet || true
    sync
    echo "--- label"
    /usr/bin/env time -f "label peak memory %M KiB" "$BIN" label --scenes "$WORK/out" --threads "$THREADS" --quiet 2> "$WORK/label.time" || true
    rm -rf "$WORK/fused"
    sync
    echo "--- preprocess --label (one pass)"
    "$BIN" preprocess --csv-dir "$WORK/csv" --map-dir "$DATA/maps/derived_vector_maps" --out "$WORK/fused" \
        --threads "$THREADS" --label --quiet || true
    python3 - "$WORK" "$round" "$NAME" <<'PY'
import json, re, sys
work, rnd, who = sys.argv[1], sys.argv[2], sys.argv[3]
s = json.load(open(f"{work}/out/summary.json"))
f = json.load(open(f"{work}/fused/summary.json"))
l = json.load(open(f"{work}/out/labels/summary.json"))
floor = float(re.search(r"(\d+) sequences/s", open(f"{work}/check.txt").read()).group(1))
print(f"preprocess: {s['scenes_written']} scenes in {s['seconds']:.2f} s = {s['sequences_per_second']:.0f} sequences/s, "
      f"peak memory {s['peak_rss_mib']:.0f} MiB, {s['threads']} threads")
mem = open(f"{work}/label.time").read().strip().splitlines()
print(f"label: {l['all']['scenes']} scenes, {l['all']['agents']} agents in {l['seconds']:.2f} s = {l['scenes_per_second']:.0f} scenes/s"
      + (f", {mem[-1]}" if mem else ""))
both = s['scenes_written'] / (s['seconds'] + l['seconds'])
print(f"preprocess + label: {both:.0f} sequences/s; preprocess is {floor / s['sequences_per_second']:.1f}x the floor")
print(f"preprocess --label (one pass): {f['scenes_written']} scenes in {f['seconds']:.2f} s = {f['sequences_per_second']:.0f} sequences/s, "
      f"peak memory {f['peak_rss_mib']:.0f} MiB")
with open(f"{work}/figures.tsv", "a") as t:
    for name, v in [("floor sequences/s", floor), ("preprocess sequences/s", s["sequences_per_second"]),
                    ("label scenes/s", l["scenes_per_second"]), ("preprocess + label sequences/s", both),
                    ("preprocess --label sequences/s", f["sequences_per_second"])]:
        t.write(f"{rnd}\t{who}: {name}\t{v}\n")
PY
    du -sh "$WORK/out" | awk '{print "output size: " $1}'
    echo "--- eval (--agents all): built-in cv, then the CV ONNX fixture"
    for model in cv tests/fixtures/cv_k6.onnx; do
        sync
        "$BIN" eval --scenes "$WORK/out" --model "$model" --agents all --threads "$THREADS" --out "$WORK/report" --quiet
        python3 - "$WORK" "$round" "$WORK/report/report.json" "$NAME" <<'PY'
import json, sys
work, rnd, who = sys.argv[1], sys.argv[2], sys.argv[4]
report = json.load(open(sys.argv[3]))
r, threads = report["results"][0], report["config"]["threads"]
inference = r["inference_seconds"] / threads  # summed over worker threads
rest = 100 * (1 - inference / r["seconds"])
print(f"eval {r['model']}: {r['scenes']} scenes in {r['seconds']:.2f} s = {r['scenes_per_second']:.0f} scenes/s; "
      f"inference alone {inference:.2f} s per thread, the rest {rest:.1f} % of the time")
with open(f"{work}/figures.tsv", "a") as t:
    t.write(f"{rnd}\t{who}: eval {r['model']} scenes/s\t{r['scenes_per_second']}\n")
    t.write(f"{rnd}\t{who}: eval {r['model']} % outside inference\t{rest}\n")
PY
    done
  done
done
if [ "$ROUNDS" -gt 1 ]; then
    echo "=== median [min, max] over $ROUNDS rounds"
    python3 - "$WORK/figures.tsv" <<'PY'
import statistics, sys
figures = {}
for line in open(sys.argv[1]):
    _, name, v = line.rstrip("\n").split("\t")
    figures.setdefault(name, []).append(float(v))
for name, v in figures.items():
    print(f"{name}: {statistics.median(v):.1f} [{min(v):.1f}, {max(v):.1f}]")
PY
fi
