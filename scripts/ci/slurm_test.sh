#!/usr/bin/env bash
# The job scripts of scripts/slurm/ on a real single-node Slurm (Debian's slurm-wlm), as a user
# submits them: preprocess array -> merge, label array -> merge, eval array -> merge, every
# dependency `afterok` (so htkit's exit 1 must reach Slurm as success), over the sample CSVs
# plus one bad CSV, each task given 1 CPU. Then the merged outputs are compared with one run on
# this machine: summary counts, rejections.tsv byte for byte, label counts, the eval report to
# the last bit (timings aside); and every part used 1 thread (SLURM_CPUS_PER_TASK).
#   scripts/ci/slurm_test.sh
# It uses a Slurm that answers `sinfo`. Where none does and HTKIT_SLURM_SETUP=1 (.ci/run sets
# it; as root, with apt-get), it installs slurm-wlm and munge (about 15 s), writes a one-node
# slurm.conf, starts munged, slurmctld and slurmd, and stops them at the end. Otherwise it says
# why it skips and exits 0 (a workstation's test run never installs a scheduler).
set -euo pipefail
cd "$(dirname "$0")/../.."
BIN=$(scripts/htkit_bin.sh)   # the job scripts find the same one
[ -x "$BIN" ] || { echo "slurm_test: build first (cargo build --release)" >&2; exit 2; }

if sinfo -h > /dev/null 2>&1; then
    :
elif [ "${HTKIT_SLURM_SETUP:-0}" != 1 ]; then
    echo "slurm_test: skipped (no running Slurm; HTKIT_SLURM_SETUP=1 installs and starts a one-node Slurm, as root)"
    exit 0
elif ! command -v sbatch > /dev/null; then
    if [ "$(id -u)" != 0 ] || ! command -v apt-get > /dev/null; then
        echo "slurm_test: skipped (no Slurm here, and no root with apt-get to install slurm-wlm)"
        exit 0
    fi
    echo "slurm_test: installing slurm-wlm and munge"
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge > /dev/null \
        || { apt-get update -qq > /dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm munge > /dev/null; }
fi
if ! sinfo -h > /dev/null 2>&1; then
    [ "$(id -u)" = 0 ] || { echo "slurm_test: skipped (Slurm installed but not running, and not root to start it)"; exit 0; }
    host=$(hostname -s)
    # Its own config and state (not /etc/slurm): SLURM_CONF points every Slurm command at it.
    SL=/tmp/htkit-slurm
    rm -rf "$SL" && mkdir -p "$SL/ctld" "$SL/d" /run/munge
    export SLURM_CONF=$SL/slurm.conf
    cat > "$SLURM_CONF" <<CONF
ClusterName=htkit-ci
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation=$SL/ctld
SlurmdSpoolDir=$SL/d
SlurmctldPidFile=$SL/slurmctld.pid
SlurmdPidFile=$SL/slurmd.pid
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SlurmctldLogFile=$SL/slurmctld.log
SlurmdLogFile=$SL/slurmd.log
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=30 State=UP
CONF
    [ -f /etc/munge/munge.key ] || { dd if=/dev/urandom of=/etc/munge/munge.key bs=128 count=1 2> /dev/null; chown munge:munge /etc/munge/munge.key; chmod 400 /etc/munge/munge.key; }
    chown munge:munge /run/munge
    pgrep -x munged > /dev/null || su -s /bin/sh munge -c /usr/sbin/munged
    slurmctld || { tail -5 "$SL/slurmctld.log" >&2; exit 2; }
    slurmd || { tail -5 "$SL/slurmd.log" >&2; exit 2; }
    trap 'scontrol shutdown > /dev/null 2>&1; pkill -x munged' EXIT
    for _ in $(seq 30); do sinfo -h -t idle 2> /dev/null | grep -q . && break; sleep 1; done
fi
sinfo -h -t idle | grep -q . || { echo "slurm_test: no idle Slurm node" >&2; sinfo >&2; exit 2; }
echo "slurm_test: $(sbatch --version), node: $(sinfo -h -o '%N %c CPUs %t')"

DATA=$(realpath ../shared/data/argoverse1)
WORK=$PWD/out/slurm-ci
rm -rf "$WORK" && mkdir -p "$WORK/csv"
ln -s "$DATA"/csv/numbered_1_to_200/*.csv "$WORK/csv/"
printf 'TIMESTAMP,TRACK_ID,OBJECT_TYPE,X,Y,CITY_NAME\n0.0,a,AGENT,1.0,2.0,PIT\n' > "$WORK/csv/9999999.csv"   # too few frames
printf '[output]\nscenes_per_shard = 40\n' > "$WORK/htkit.toml"
MAPS=$DATA/maps/derived_vector_maps
CFG=(--config "$WORK/htkit.toml")   # shards of 40: 5 shards over 16 (and 4) tasks
sub() { sbatch --parsable --cpus-per-task=1 --output="$WORK/slurm-%x-%A_%a.out" "$@"; }
pre=$(sub scripts/slurm/preprocess.sbatch "$WORK/csv" "$MAPS" "$WORK/scenes" "${CFG[@]}")
m1=$(sub --dependency=afterok:$pre scripts/slurm/merge.sbatch "$WORK/scenes")
lab=$(sub --dependency=afterok:$pre scripts/slurm/label.sbatch "$WORK/scenes" "${CFG[@]}")
m2=$(sub --dependency=afterok:$lab scripts/slurm/merge.sbatch "$WORK/scenes/labels")
ev=$(sub --dependency=afterok:$lab scripts/slurm/eval.sbatch "$WORK/scenes" "$WORK/report" cv --agents all)
m3=$(sub --dependency=afterok:$ev scripts/slurm/merge.sbatch "$WORK/report")
jobs="$pre $m1 $lab $m2 $ev $m3"
echo "slurm_test: submitted jobs $jobs"
state() { scontrol show job "$1" 2> /dev/null | tr ' ' '\n' | sed -n "s/^$2=//p" | sort -u | tr '\n' ' '; }
for _ in $(seq 600); do
    pending=0
    for j in $jobs; do
        s=$(state "$j" JobState); r=$(state "$j" Reason)
        case "$s" in
            *FAILED*|*CANCELLED*|*TIMEOUT*|*NODE_FAIL*) echo "slurm_test: job $j $s" >&2; cat "$WORK"/slurm-*.out >&2; exit 1 ;;
            *PENDING*|*RUNNING*|*CONFIGURING*|*COMPLETING*) pending=1
                case "$r" in *DependencyNeverSatisfied*) echo "slurm_test: job $j waits forever ($r)" >&2; exit 1 ;; esac ;;
        esac
    done
    [ $pending = 0 ] && break
    sleep 1
done
[ $pending = 0 ] || { echo "slurm_test: jobs still queued after 10 min" >&2; squeue >&2; exit 1; }
echo "slurm_test: every job COMPLETED ($(ls "$WORK"/slurm-*.out | wc -l) task outputs)"

# One run of each here, into other directories, and the comparison.
"$BIN" preprocess --csv-dir "$WORK/csv" --map-dir "$MAPS" --out "$WORK/one" "${CFG[@]}" --quiet || [ $? = 1 ]
"$BIN" label --scenes "$WORK/one" "${CFG[@]}" --quiet
"$BIN" eval --scenes "$WORK/one" --model cv --agents all --out "$WORK/one-report" --quiet
python3 - "$WORK" <<'PY'
import json, sys
w = sys.argv[1]
j = lambda p: json.load(open(f"{w}/{p}"))
a, b = j("scenes/summary.json"), j("one/summary.json")
for k in ["inputs", "scenes_written", "rejected", "rejected_by_reason", "map_lanes_dropped"]:
    assert a[k] == b[k], (k, a[k], b[k])
assert a["rejected"] == 1 and a["shards"] == 5, a
assert open(f"{w}/scenes/rejections.tsv").read() == open(f"{w}/one/rejections.tsv").read()
parts = [j(f"scenes/{p}") for p in a["parts"]["found"]]
assert len(parts) == 16 and all(p["threads"] == 1 for p in parts), [p["threads"] for p in parts]
la, lb = j("scenes/labels/summary.json"), j("one/labels/summary.json")
assert la["all"] == lb["all"] and la["per_city"] == lb["per_city"]
def strip(r):
    r["config"].pop("threads")
    for x in r["results"]:
        for k in ["seconds", "inference_seconds", "scenes_per_second"]:
            x.pop(k)
    r["data"] = {k: v for k, v in r["data"].items() if not k.endswith("sha256") and k not in ("scenes", "labels")}
    return r
ra, rb = strip(j("report/report.json")), strip(j("one-report/report.json"))
assert ra == rb, "merged eval report differs from a single run"
print(f"slurm_test: merged outputs equal one run: {a['scenes_written']} scenes, {a['rejected']} rejected, "
      f"{la['all']['agents']} agents labelled, eval minFDE {ra['results'][0]['trajectory']['min_fde_k6']['mean']:.4f}; "
      f"16 preprocess parts at 1 thread each")
PY
