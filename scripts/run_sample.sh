#!/usr/bin/env bash
# The main job on the bundled sample data (preprocess, then label):
#   scripts/run_sample.sh [DATA_DIR] [OUT_DIR]
# DATA_DIR defaults to ../shared/data (holding argoverse1/csv/... and argoverse1/maps/...).
# For a real Argoverse 1 download, point htkit at it directly:
#   htkit preprocess --csv-dir <argoverse-forecasting>/train/data --map-dir <argoverse-api>/map_files --out out/train
set -euo pipefail
cd "$(dirname "$0")/.."
DATA=${1:-../shared/data}
OUT=${2:-out}
if [ ! -d "$DATA/argoverse1/csv" ]; then
    echo "no Argoverse sample data under $DATA (expected $DATA/argoverse1/csv and $DATA/argoverse1/maps)." >&2
    echo "usage: scripts/run_sample.sh [DATA_DIR] [OUT_DIR], or run htkit preprocess on a real download:" >&2
    echo "  htkit preprocess --csv-dir <forecasting>/train/data --map-dir <argoverse-api>/map_files --out out/train" >&2
    exit 2
fi
cargo build --release --locked --quiet
status=0
for split in numbered_1_to_200 forecasting_sample; do
    target/release/htkit preprocess \
        --csv-dir "$DATA/argoverse1/csv/$split" \
        --map-dir "$DATA/argoverse1/maps/derived_vector_maps" \
        --out "$OUT/$split" || status=$?
    target/release/htkit label --scenes "$OUT/$split" || status=$?
done
echo "scene shards in $OUT/<split>/, label shards in $OUT/<split>/labels/; open them with pyarrow, polars or DuckDB (see README)"
exit $status
