#!/usr/bin/env bash
# AV2 preprocess --label throughput and peak memory on the 23 shared scenarios replicated to
# >= N scenario folders with new ids (each scenario Parquet rewritten with the new scenario_id,
# the map a symbolic link), at N and at N/4 (peak memory at both); the floor (examples/av2_floor.rs:
# the maps tokenized and the scenarios decoded, one thread, nothing else); then, where a python with
# the av2 package is found, av2-api's own loaders on SAMPLE of the same folders on one core,
# and htkit's scenarios/s per core over theirs; where QCNET_DIR names a checkout of
# github.com/ZikangZhou/QCNet (and AV2_PYTHON also has torch and torch_geometric), QCNet's own
# preprocessing on SAMPLE of the folders on one core, the same way (scripts/bench_av2_qcnet.py).
#   scripts/bench_av2.sh [N] [THREADS] [SAMPLE]      # defaults: 10000, 0 (one per core), 200
# AV2_PYTHON: the python with av2 (default /work/venv-av2/bin/python); without it that part is
# skipped. BENCH_BINS="old=/path/to/old/htkit new=target/release/htkit" measures each binary
# named at each size, as in bench.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-10000}
THREADS=${2:-0}
SAMPLE=${3:-200}
DATA=$(realpath ../shared/data/argoverse2)
AV2_PYTHON=${AV2_PYTHON:-/work/venv-av2/bin/python}
PY=
for p in .venv/bin/python "$AV2_PYTHON" python3; do   # any python with pyarrow writes the replicas
    if "$p" -c 'import pyarrow' 2> /dev/null; then PY=$p; break; fi
done
[ -n "$PY" ] || { echo "no python with pyarrow: run scripts/setup_python.sh" >&2; exit 2; }
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT

echo "--- replicating $(find "$DATA" -mindepth 1 -maxdepth 1 -type d | wc -l) scenarios to >= $N and >= $((N / 4)) folders"
start=$SECONDS
"$PY" - "$DATA" "$WORK" "$N" <<'PY'
import math, os, sys
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

data, work, n = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
ids = sorted(p.name for p in data.iterdir() if p.is_dir())
assert len({i[:8] for i in ids}) == len(ids), "8-character id prefixes not unique"
copies, small = math.ceil(n / len(ids)), math.ceil(math.ceil(n / 4) / len(ids))
(work / "av2").mkdir()
(work / "av2-small").mkdir()
for i in ids:
    src = data / i / f"scenario_{i}.parquet"
    meta = pq.ParquetFile(src).metadata
    table = pq.read_table(src)
    col = table.schema.get_field_index("scenario_id")
    field = table.schema.field(col)
    opts = {"compression": meta.row_group(0).column(0).compression, "version": meta.format_version}
    for r in range(copies):
        new = f"{i[:8]}-r{r:05d}"
        d = work / "av2" / new
        d.mkdir()
        # scenario_id replaced; every other column, its type and the schema metadata kept
        t = table.set_column(col, field, pa.array([new] * table.num_rows, field.type))
        pq.write_table(t, d / f"scenario_{new}.parquet", **opts)
        os.symlink(data / i / f"log_map_archive_{i}.json", d / f"log_map_archive_{new}.json")
        if r < small:
            os.symlink(d, work / "av2-small" / new)
PY
echo "replicated in $((SECONDS - start)) s ($(du -sh "$WORK/av2" | cut -f1) of Parquet)"

cargo build --release --locked --quiet
BINS=${BENCH_BINS:-"htkit=$(scripts/htkit_bin.sh)"}   # where cargo put it ($CARGO_TARGET_DIR, build.target-dir)
find -L "$WORK/av2" -type f -exec cat {} + > /dev/null   # warm the page cache for every run
: > "$WORK/runs.jsonl"
for dir in av2-small av2; do
  for spec in $BINS; do
    NAME=${spec%%=*}
    BIN=${spec#*=}
    count=$(find "$WORK/$dir" -mindepth 1 -maxdepth 1 | wc -l)
    help=$("$BIN" preprocess --help 2>&1 || true)
    if [[ $help != *--scenario-dir* ]]; then
        echo "--- $NAME ($BIN): preprocess has no --scenario-dir, skipped"
        continue
    fi
    echo "--- $NAME: preprocess --label, $count scenarios"
    rm -rf "$WORK/out"
    sync   # no dirty pages of the previous run to write back
    rc=0
    /usr/bin/env time -f "%M %U %S" -o "$WORK/time.txt" "$BIN" preprocess --scenario-dir "$WORK/$dir" --out "$WORK/out" \
        --threads "$THREADS" --label --quiet || rc=$?
    [ -f "$WORK/out/summary.json" ] || { echo "no $WORK/out/summary.json (exit status $rc)" >&2; exit 1; }
    python3 - "$WORK" "$NAME" "$count" "$rc" <<'PY'
import json, os, sys
work, name, count, rc = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
s = json.load(open(f"{work}/out/summary.json"))
labels = f"{work}/out/labels/summary.json"
l = json.load(open(labels)) if os.path.exists(labels) else None
kib, user, system = open(f"{work}/time.txt").read().splitlines()[-1].split()   # last line: the -f format
row = {"name": name, "count": count, "rc": rc, "summary": s, "labels": l, "time_peak_mib": int(kib) / 1024,
       "cpu_seconds": float(user) + float(system)}
open(f"{work}/runs.jsonl", "a").write(json.dumps(row) + "\n")
PY
    du -sh "$WORK/out" | awk '{print "output size: " $1}'
  done
done

echo "--- floor: the map JSON tokenized and the scenario Parquet decoded, nothing else (examples/av2_floor.rs)"
cargo run --release --locked --quiet --example av2_floor -- "$DATA" 40 | tee "$WORK/floor.txt"
tail -n 1 "$WORK/floor.txt" > "$WORK/floor.json"

if "$AV2_PYTHON" -c 'import av2' 2> /dev/null; then
    echo "--- av2-api loaders on $SAMPLE of the $(find "$WORK/av2" -mindepth 1 -maxdepth 1 | wc -l) folders, one core (taskset -c 0)"
    OMP_NUM_THREADS=1 taskset -c 0 "$AV2_PYTHON" scripts/bench_av2_api.py "$WORK/av2" --sample "$SAMPLE" --json "$WORK/api.json"
else
    echo "--- av2-api: no python with av2 at $AV2_PYTHON (set AV2_PYTHON), skipped"
fi

QCNET_DIR=${QCNET_DIR:-}
if [ -n "$QCNET_DIR" ] && "$AV2_PYTHON" -c 'import av2, torch, torch_geometric' 2> /dev/null; then
    echo "--- QCNet's own preprocessing (ArgoverseV2Dataset.process) on $SAMPLE of the folders, one core (taskset -c 0)"
    OMP_NUM_THREADS=1 taskset -c 0 "$AV2_PYTHON" scripts/bench_av2_qcnet.py "$QCNET_DIR" "$WORK/av2" --sample "$SAMPLE" \
        2> "$WORK/qcnet.err" | tee "$WORK/qcnet.txt" || { tail -5 "$WORK/qcnet.err" >&2; exit 1; }
else
    echo "--- QCNet: set QCNET_DIR to a checkout and AV2_PYTHON to a python with av2, torch and torch_geometric; skipped"
fi

python3 - "$WORK" <<'PY'
import json, os, re, sys
work = sys.argv[1]
runs = [json.loads(line) for line in open(f"{work}/runs.jsonl")]
api = json.load(open(f"{work}/api.json")) if os.path.exists(f"{work}/api.json") else None
floor = json.load(open(f"{work}/floor.json"))
floor_ms = floor["map_json_ms"] + floor["scenario_parquet_ms"]
print("=== preprocess --label (per core: scen/s / threads; per CPU s: scenarios / (user + system) CPU seconds, less")
print("    sensitive to other load on the machine; peak MiB: GNU time's maximum RSS, then summary.json's peak_rss_mib)")
cols = ["binary", "scenarios", "written", "rejected", "threads", "seconds", "startup s", "scen/s", "after startup",
        "per core", "per CPU s", "peak MiB", "summary MiB"]
print(" ".join(f"{c:>9}" for c in cols))
for r in runs:
    s = r["summary"]
    rejected = s.get("rejected")
    rejected = len(rejected) if isinstance(rejected, (list, dict)) else rejected
    vals = [r["name"], r["count"], s["scenes_written"], rejected, s["threads"], f"{s['seconds']:.2f}",
            f"{s.get('startup_seconds', float('nan')):.2f}", f"{s['sequences_per_second']:.0f}",
            f"{s.get('sequences_per_second_after_startup', float('nan')):.0f}",
            f"{s['sequences_per_second'] / s['threads']:.1f}", f"{r['count'] / r['cpu_seconds']:.1f}",
            f"{r['time_peak_mib']:.0f}", f"{s.get('peak_rss_mib', float('nan')):.0f}"]
    print(" ".join(f"{v:>9}" for v in vals) + (f"  exit status {r['rc']}" if r["rc"] else ""))
    if s.get("rejected_by_reason"):
        print(f"{'':>9} rejected by reason: {json.dumps(s['rejected_by_reason'])}")
    if l := r["labels"]:
        a = l.get("all", {})
        print(f"{'':>9} labels/summary.json: {a.get('scenes')} scenes, {a.get('agents')} agents, "
              f"{l.get('rejected')} rejected, {l.get('seconds', float('nan')):.2f} s")
print(f"floor, one thread: {floor_ms:.3f} ms per scenario ({1000 / floor_ms:.0f} scenarios/s): map JSON tokenized "
      f"{floor['map_json_ms']:.3f} ms, scenario Parquet decoded {floor['scenario_parquet_ms']:.3f} ms")
# The comparisons below are made at the largest size, each binary's run there.
largest = max((r["count"] for r in runs), default=None)
at_largest = [r for r in runs if r["count"] == largest]
for r in at_largest:
    ms = 1000 * r["cpu_seconds"] / r["count"]
    print(f"{r['name']}: {ms:.2f} CPU ms per scenario = {ms / floor_ms:.1f}x the floor")
if os.path.exists(f"{work}/qcnet.txt"):
    qcnet = float(re.search(r"= ([0-9.]+) scenarios/s", open(f"{work}/qcnet.txt").read()).group(1))
    for r in at_largest:
        per_core = r["summary"]["sequences_per_second"] / r["summary"]["threads"]
        print(f"{r['name']}: preprocess --label per core / QCNet's preprocessing per core = "
              f"{per_core:.1f} / {qcnet:.1f} = {per_core / qcnet:.1f}x")
if api:
    budget = 1000 / (100 * api["scenarios_per_cpu_second"])
    print(f"the 100x goal: {budget:.3f} CPU ms per scenario for all of preprocess + label; the floor alone takes "
          f"{floor_ms / budget:.2f} of it")
    steps = ", ".join(f"{k} {v['ms_per_scenario']:.1f} ms (CPU {v['cpu_ms_per_scenario']:.1f})"
                      for k, v in api["steps"].items())
    print(f"av2-api loading alone, one core: {api['scenarios_per_second']:.1f} scenarios/s, "
          f"{api['scenarios_per_cpu_second']:.1f} per CPU second ({steps} per scenario)")
    for r in at_largest:
        s = r["summary"]
        per_core = s["sequences_per_second"] / s["threads"]
        per_cpu = r["count"] / r["cpu_seconds"]
        print(f"{r['name']}: preprocess --label per core / av2-api loading per core = "
              f"{per_core:.1f} / {api['scenarios_per_second']:.1f} = {per_core / api['scenarios_per_second']:.1f}x; "
              f"per CPU second {per_cpu:.1f} / {api['scenarios_per_cpu_second']:.1f} = "
              f"{per_cpu / api['scenarios_per_cpu_second']:.1f}x")
PY
