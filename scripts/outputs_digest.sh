#!/usr/bin/env bash
# Runs every stage of an htkit binary on the shared sample and prints one digest line per output
# file, so that two builds can be compared byte for byte (used to show that a restructuring
# changes no output):
#   scripts/outputs_digest.sh BINARY OUT_DIR [DATA_DIR] > digest.txt
# Compare two builds with the same OUT_DIR: the label manifest records the scene directory and
# the eval report hashes that manifest.
# Timings (seconds, throughput, peak memory, inference time) are the only fields that differ
# between two runs of the same binary; they are blanked in JSON files and report.md before
# hashing (and so is an eval part's checksum, which covers its seconds). Everything else, Parquet shards included, is hashed as written.
set -euo pipefail
BIN=$(realpath "$1"); OUT=$(realpath -m "$2"); DATA=${3:-../shared/data}
cd "$(dirname "$0")/.."
rm -rf "$OUT"; mkdir -p "$OUT"
CSV=$DATA/argoverse1/csv; MAPS=$DATA/argoverse1/maps/derived_vector_maps
run() { "$@" >>"$OUT/stdout.txt" 2>>"$OUT/stderr.txt" || echo "exit $? from ${*:2:1}" >>"$OUT/stdout.txt"; }
for split in numbered_1_to_200 forecasting_sample; do
    run "$BIN" preprocess --quiet --csv-dir "$CSV/$split" --map-dir "$MAPS" --out "$OUT/$split"
    run "$BIN" label --quiet --scenes "$OUT/$split"
done
run "$BIN" preprocess --quiet --label --threads 1 --csv-dir "$CSV/numbered_1_to_200" --map-dir "$MAPS" --out "$OUT/one_pass"
printf '[output]\nscenes_per_shard = 50\nrow_group_size = 20\n' >"$OUT/small.toml"
run "$BIN" preprocess --quiet --partition 1/2 --csv-dir "$CSV/numbered_1_to_200" --map-dir "$MAPS" --out "$OUT/part" --config "$OUT/small.toml"
run "$BIN" label --quiet --scenes "$OUT/numbered_1_to_200" --explain numbered_1_to_200/8
run "$BIN" eval --quiet --scenes "$OUT/numbered_1_to_200" --model cv --model cyra --model tests/fixtures/cv_k6.onnx --out "$OUT/report"
run "$BIN" eval --quiet --scenes "$OUT/numbered_1_to_200" --model cv --agents all --sweep po=0.01,0.05 --sweep pn=0.03 --seed 3 --out "$OUT/report_noise"
run "$BIN" eval --quiet --predictions "$OUT/report/agents.parquet" --scenes "$OUT/numbered_1_to_200" --out "$OUT/report_bad_predictions"
run "$BIN" label --quiet --scenes "$OUT/nowhere"
run "$BIN" eval --quiet --scenes "$OUT/numbered_1_to_200" --model tests/fixtures/bad_shape.onnx --out "$OUT/report_bad"
# Argoverse 2: preprocess with labels, eval of both challenges with their submission files, the
# files scored back, a model of the other dataset refused, and the pictures of show.
AV2=$DATA/argoverse2
run "$BIN" preprocess --quiet --label --scenario-dir "$AV2" --split av2 --out "$OUT/av2"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model cv --model tests/fixtures/ht_tiny_av2.onnx --out "$OUT/av2_report"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model cv --agents scored --submission "$OUT/av2_scored.parquet" --out "$OUT/av2_scored"
run "$BIN" eval --quiet --scenes "$OUT/av2" --predictions "$OUT/av2_scored.parquet" --agents scored --out "$OUT/av2_scored_again"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model tests/fixtures/ht_tiny_av2.onnx --submission "$OUT/av2_target.parquet" --out "$OUT/av2_target"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model tests/fixtures/ht_tiny.onnx --out "$OUT/av2_refused"
run "$BIN" eval --quiet --scenes "$OUT/numbered_1_to_200" --model cv --submission "$OUT/av1.parquet" --out "$OUT/av1_refused"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model cv --partition 0/2 --out "$OUT/av2_parts"
run "$BIN" eval --quiet --scenes "$OUT/av2" --model cv --partition 1/2 --out "$OUT/av2_parts"
run "$BIN" merge --quiet "$OUT/av2_parts"
run "$BIN" show --scenes "$OUT/av2" --scene av2/0a0ef009-9d44-4399-99e6-50004d345f34 --labels --out "$OUT/av2_show.png"
run "$BIN" show --scenes "$OUT/numbered_1_to_200" --scene numbered_1_to_200/8 --model cv --out "$OUT/av1_show.png"
run "$BIN" show --scenes "$OUT/numbered_1_to_200" --report "$OUT/report" --worst 3 --out "$OUT/av1_gallery"
# WOMD: the Scenario TFRecords (the tf.Example file among them is a rejection) with labels.
run "$BIN" preprocess --quiet --label --tfrecord-dir "$DATA/womd" --split womd --out "$OUT/womd"
python3 - "$OUT" <<'PY'
import hashlib, json, os, sys
sys.path.insert(0, "scripts")
from compare_outputs import blank_timings, scrub   # the one definition of what a timing is
root = sys.argv[1]
for d, _, files in sorted(os.walk(root)):
    for f in sorted(files):
        p = os.path.join(d, f)
        data = open(p, "rb").read()
        if not f.endswith(".parquet"):
            data = data.replace(os.path.abspath(root).encode(), b"<out>").replace(root.encode(), b"<out>")
        if f.endswith(".json"):
            v = scrub(json.loads(data))
            if f.startswith("eval.part-"):
                v["checksum"] = None   # the CRC-32 of the part's fields, its seconds among them
            data = json.dumps(v, sort_keys=True).encode()
        elif f in ("report.md", "stderr.txt", "stdout.txt"):
            data = blank_timings(data)
        print(hashlib.sha256(data).hexdigest()[:16], os.path.relpath(p, root))
PY
