#!/usr/bin/env bash
# A scheduled run over a directory where new sequences arrive (cron, a systemd timer):
#   scripts/nightly.sh <csv dir> <map dir> <out dir>
# Preprocesses and labels only the inputs no shard holds yet (new shards after the others; a
# finished shard is never rewritten; the manifest names each shard's inputs) and leaves one
# line of what it did. The binary: $HTKIT_BIN, else where cargo put the release build
# (scripts/htkit_bin.sh: $CARGO_TARGET_DIR, build.target-dir, else target/release/htkit).
# Exit status: 0 done (inputs rejected tonight, if any, are listed in <out>/rejections.tsv and
# do not fail the job); 2 not done (the message says why: e.g. an input of a finished shard was
# removed, or the config changed: such a directory needs a new <out>).
set -uo pipefail
[ $# -eq 3 ] || { echo "usage: scripts/nightly.sh <csv dir> <map dir> <out dir>" >&2; exit 2; }
cd "$(dirname "$0")/.."
BIN=${HTKIT_BIN:-$(scripts/htkit_bin.sh)} || exit 2
"$BIN" preprocess --csv-dir "$1" --map-dir "$2" --out "$3" --label --quiet
rc=$?
if [ "$rc" -ge 2 ]; then
    echo "$(date -Is) nightly: preprocess of $1 failed (exit $rc)" >&2
    exit 2
fi
python3 - "$3" <<'PY'
import json, sys
out = sys.argv[1]
s = json.load(open(f"{out}/summary.json"))
l = json.load(open(f"{out}/labels/summary.json"))
print(f"nightly: {s['shards_done']} new shard(s), {s['scenes_written_now']} new scenes "
      f"({s['scenes_written']} in all), {s['rejected']} rejected in all; "
      f"{l['shards_done']} label shard(s) made -> {out}")
PY
exit 0
