#!/usr/bin/env bash
# The main job on the bundled sample data: build, then preprocess -> label -> eval (the built-in
# cv baseline and the committed HT ONNX fixture), and say which file to open first.
#   scripts/run_sample.sh [DATA_DIR] [OUT_DIR]
# DATA_DIR defaults to ../shared/data (holding argoverse1/csv/... and argoverse1/maps/...);
# OUT_DIR defaults to out/. For a real Argoverse 1 download, run htkit on it directly (README).
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../shared/data}
OUT=${2:-out}
BIN=$(scripts/htkit_bin.sh)   # where cargo puts it ($CARGO_TARGET_DIR, build.target-dir)
if [ ! -d "$DATA/argoverse1/csv" ]; then
    echo "no Argoverse sample data under $DATA (expected $DATA/argoverse1/csv and $DATA/argoverse1/maps)." >&2
    echo "usage: scripts/run_sample.sh [DATA_DIR] [OUT_DIR], or run htkit preprocess on a real download:" >&2
    echo "  $BIN preprocess --csv-dir <forecasting>/train/data --map-dir <argoverse-api>/map_files --out out/train" >&2
    exit 2
fi
step() { printf '\n== %s\n' "$*"; }
start=$SECONDS

if [ -x "$BIN" ]; then
    step "htkit release build (only what changed is rebuilt)"
else
    step "building htkit (release). From a cold clone this takes about 8 minutes on 2 cores"
    echo "   (about 300 crates: Arrow/Parquet, ONNX Runtime's bindings, the PNG renderer); later runs reuse it."
fi
cargo build --release --locked

step "Python environment (.venv: pyarrow, polars, DuckDB, onnxruntime; about 1 minute the first time) and the htkit package"
# pip install . into .venv (scripts/install_htkit.sh): the htkit command of the build above in
# .venv/bin, `import htkit` (readers, Dataset, HT) in .venv; a few seconds, nothing compiled again.
scripts/install_htkit.sh

# Sample outputs of an older htkit (another scene schema, or shards without the run identity)
# are made again: a real output would
# be refused with "use another --out".
SCENE_SCHEMA=$("$BIN" schema scene | python3 -c 'import json, sys; print(json.load(sys.stdin)["schema"])')
remake_if_older() {
    if [ -f "$1/manifest.json" ] && { ! grep -q "\"schema\": \"$SCENE_SCHEMA\"" "$1/manifest.json" ||
        ! grep -qs '"run_identity"' "$1/scenes-00000.report.json"; }; then
        echo "$1 was written by an older htkit: making it again"
        rm -rf "${1:?}"
    fi
}

status=0
MAPS="$DATA/argoverse1/maps/derived_vector_maps"
for split in numbered_1_to_200 forecasting_sample; do
    step "preprocess + label $split"
    remake_if_older "$OUT/$split"
    "$BIN" preprocess --csv-dir "$DATA/argoverse1/csv/$split" --map-dir "$MAPS" --out "$OUT/$split" || status=$?
    "$BIN" label --scenes "$OUT/$split" || status=$?
done
if [ -d "$DATA/argoverse2" ]; then
    step "preprocess --label the Argoverse 2 scenarios ($DATA/argoverse2)"
    remake_if_older "$OUT/argoverse2"
    "$BIN" preprocess --scenario-dir "$DATA/argoverse2" --out "$OUT/argoverse2" --label || status=$?
    step "eval on argoverse2: the AV2 HT fixture (tests/fixtures/ht_tiny_av2.onnx) against cv, focal and scored tracks"
    "$BIN" eval --scenes "$OUT/argoverse2" --model tests/fixtures/ht_tiny_av2.onnx --model cv --agents scored \
        --out "$OUT/report_av2" || status=$?
fi

step "eval on numbered_1_to_200: the HT fixture (tests/fixtures/ht_tiny.onnx) against cv"
"$BIN" eval --scenes "$OUT/numbered_1_to_200" --model tests/fixtures/ht_tiny.onnx --model cv \
    --out "$OUT/report" || status=$?
"$BIN" show --scenes "$OUT/numbered_1_to_200" --report "$OUT/report" --worst 12 || status=$?

if [ "$status" -ge 2 ]; then
    step "FAILED after $((SECONDS - start)) s: a step above could not be done (exit $status); its message says why"
    exit "$status"
fi
step "done in $((SECONDS - start)) s"
cat <<EOF
Open first: $OUT/report/report.md (the model against cv, laid out as the paper's Tables 3-5),
then $OUT/report/gallery/index.html (the 12 AGENTs the HT fixture misses worst) and
$OUT/report/confusion-ht_tiny.onnx.png.
Argoverse 2: $OUT/report_av2/report.md (the focal and scored tracks, with the multi-agent
world metrics).
Scene shards: $OUT/<split>/scenes-*.parquet (Argoverse 2: $OUT/argoverse2/); labels:
$OUT/<split>/labels/. Read them with
.venv/bin/python: \`from htkit.shards import open_scenes\` (checked through their manifest), or
pyarrow, polars, DuckDB, all installed there (README, "Reading the shards"). .venv/bin/htkit is
the same htkit as $BIN.
EOF
exit $status
