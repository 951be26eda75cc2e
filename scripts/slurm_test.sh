#!/usr/bin/env bash
# End-to-end test of the sharded bake on a real Slurm: starts munged and a one-node cluster
# (slurmctld + slurmd in the foreground, backgrounded here) on localhost in a private scratch
# folder with non-default ports, submits the shadowed transfer bake of bunny00 as a 4-task
# array job plus a merge job that depends on it (deploy/slurm/submit.sh), waits (bounded),
# and checks that the merged archive is byte-identical (cmp) to the single-process bake.
# Prints both wall times. Then the same for the all-frequency bake (`prt allfreq bake`, a
# 4-task array job + merge through deploy/slurm/submit_allfreq.sh, elephant by default),
# also cmp-checked against a single-process bake. Stops every daemon it started. Exits non-zero with a message when
# the cluster cannot start or a check fails.
#
# Needs root (munged and slurmd run as root here) and Debian's slurm-wlm and munge, which it
# installs when missing. Environment:
#   PRT_SHARED_DATA   shared data folder [<repo>/../shared/data]; bunny00 is meshes/bunny00.*
#   PRT_BIN           the prt binary [built here with cargo build -p prt-cli]
#   PRT_SLURM_SAMPLES samples per vertex [256]
#   PRT_SLURM_TIMEOUT seconds to wait for the jobs [300]
#   PRT_SLURM_ALLFREQ_MESH  mesh of the allfreq case [meshes/elephant.off]; "none" skips it
#   PRT_SLURM_ALLFREQ_FACE  cube-map edge of the allfreq case [16] (6·N²·4 rays per vertex)
set -euo pipefail

repo=$(cd "$(dirname "$0")/.." && pwd)
data=${PRT_SHARED_DATA:-$repo/../shared/data}
samples=${PRT_SLURM_SAMPLES:-256}
timeout_s=${PRT_SLURM_TIMEOUT:-300}
n_shards=4

fail() {
    echo "slurm_test: FAILED: $*" >&2
    exit 1
}
log() { echo "slurm_test: $*" >&2; }

mesh=""
for f in "$data"/meshes/bunny00.ply "$data"/meshes/bunny00.ply.gz "$data"/meshes/bunny00.off; do
    if [ -f "$f" ]; then mesh=$f; break; fi
done
if [ -z "$mesh" ]; then
    echo "slurm_test: skipped: no bunny00 mesh under $data/meshes (set PRT_SHARED_DATA)"
    exit 0
fi
mesh=$(cd "$(dirname "$mesh")" && pwd)/$(basename "$mesh")

if [ "$(id -u)" != 0 ]; then
    fail "needs root (munged and slurmd run as root in this one-node setup)"
fi

# --- packages --------------------------------------------------------------------------
if ! command -v slurmctld >/dev/null || ! command -v slurmd >/dev/null \
    || ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
    log "installing slurm-wlm and munge from Debian"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq || fail "apt-get update failed"
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null \
        || fail "apt-get install slurm-wlm munge failed"
fi

# --- prt ---------------------------------------------------------------------------------
if [ -n "${PRT_BIN:-}" ]; then
    prt=$PRT_BIN
else
    log "building prt (cargo build -p prt-cli)"
    (cd "$repo" && cargo build -q -p prt-cli) || fail "cargo build -p prt-cli failed"
    target=${CARGO_TARGET_DIR:-$repo/target}
    prt=$target/debug/prt
fi
[ -x "$prt" ] || fail "prt binary $prt is not executable"
prt=$(cd "$(dirname "$prt")" && pwd)/$(basename "$prt")

# --- scratch and cleanup ---------------------------------------------------------------
scratch=$(mktemp -d /tmp/prt-slurm.XXXXXX)
chmod 700 "$scratch"
pids=()
munged_pid=""
cleanup() {
    local rc=$?
    for p in "${pids[@]}"; do
        kill "$p" 2>/dev/null || true
    done
    for p in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$p" 2>/dev/null || true
    done
    # munged removes its socket and pid file as it exits: wait for it, or `rm -rf` below
    # can race it ("Directory not empty") and, under `set -e`, fail a passing run.
    if [ -n "$munged_pid" ]; then
        kill "$munged_pid" 2>/dev/null || true
        for _ in $(seq 50); do kill -0 "$munged_pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$munged_pid" 2>/dev/null || true
    fi
    if [ $rc -ne 0 ]; then
        for f in "$scratch"/munged.log "$scratch"/slurmctld.log "$scratch"/slurmd.log \
            "$scratch"/*.stderr.log "$scratch"/single.out "$scratch"/out/*.out; do
            [ -f "$f" ] || continue
            echo "--- $f (last lines)" >&2
            tail -n 15 "$f" >&2 || true
        done
    fi
    rm -rf "$scratch"
    exit $rc
}
trap cleanup EXIT
trap 'exit 130' INT TERM

# --- munge (private key, socket, pid and log in the scratch folder) -----------------------
mkdir -p "$scratch/munge"
chmod 700 "$scratch/munge"
dd if=/dev/urandom of="$scratch/munge/munge.key" bs=1024 count=1 status=none
chmod 400 "$scratch/munge/munge.key"
socket=$scratch/munge/munge.socket
munged --force \
    --key-file="$scratch/munge/munge.key" \
    --socket="$socket" \
    --pid-file="$scratch/munge/munged.pid" \
    --log-file="$scratch/munged.log" \
    --seed-file="$scratch/munge/munged.seed" 2>"$scratch/munged.stderr.log" \
    || fail "munged did not start (see $scratch/munged.log)"
for _ in $(seq 50); do [ -S "$socket" ] && [ -s "$scratch/munge/munged.pid" ] && break; sleep 0.1; done
[ -S "$socket" ] || fail "munged did not create its socket $socket"
munged_pid=$(cat "$scratch/munge/munged.pid")
if ! munge -S "$socket" -n </dev/null | unmunge -S "$socket" >/dev/null 2>&1; then
    fail "munge round trip through $socket failed"
fi

# --- slurm.conf ----------------------------------------------------------------------------
host=$(hostname -s)
cpus=$(nproc)
mem=$(($(free -m | awk '/^Mem:/ {print $2}') * 9 / 10))
# Non-default ports (the defaults are 6817/6818), offset by our pid so parallel runs differ.
base=$((20000 + ($$ % 2000) * 2))
mkdir -p "$scratch/state" "$scratch/spool" "$scratch/out"
conf=$scratch/slurm.conf
cat >"$conf" <<CONF
ClusterName=prttest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$base
SlurmdPort=$((base + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$socket
CredType=cred/munge
StateSaveLocation=$scratch/state
SlurmdSpoolDir=$scratch/spool
SlurmctldPidFile=$scratch/slurmctld.pid
SlurmdPidFile=$scratch/slurmd.pid
SlurmctldLogFile=$scratch/slurmctld.log
SlurmdLogFile=$scratch/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
ReturnToService=2
MpiDefault=none
SchedulerType=sched/backfill
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MinJobAge=600
KillWait=5
InactiveLimit=0
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=prt Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
export SLURM_CONF=$conf

slurmctld -D -f "$conf" >"$scratch/slurmctld.stdout.log" 2>&1 &
pids+=($!)
slurmd -D -f "$conf" -N "$host" >"$scratch/slurmd.stdout.log" 2>&1 &
pids+=($!)

ready=""
for _ in $(seq 60); do
    for p in "${pids[@]}"; do
        kill -0 "$p" 2>/dev/null || fail "a Slurm daemon exited at start (see the logs below)"
    done
    state=$(sinfo -h -N -o '%T' 2>/dev/null | head -n 1 || true)
    case $state in
        idle*) ready=1; break ;;
    esac
    sleep 0.5
done
[ -n "$ready" ] || fail "the one-node cluster did not become idle within 30 s (sinfo state: ${state:-none})"
log "cluster up: node $host, $cpus CPUs, ports $base/$((base + 1))"

# --- the single-process bake -------------------------------------------------------------
single=$scratch/single.prt
t0=$(date +%s.%N)
"$prt" bake transfer --mesh "$mesh" --bands 4 --samples "$samples" --kind shadowed \
    --out "$single" >"$scratch/single.out" 2>&1 || { cat "$scratch/single.out" >&2; fail "single-process bake failed"; }
t1=$(date +%s.%N)

# --- the array job and the merge ---------------------------------------------------------
export PRT_BIN=$prt PRT_MESH=$mesh PRT_OUT_DIR=$scratch/out PRT_BANDS=4 PRT_SAMPLES=$samples \
    PRT_KIND=shadowed PRT_MERGED=$scratch/merged.prt
t2=$(date +%s.%N)
read -r array_job merge_job < <("$repo/deploy/slurm/submit.sh" "$n_shards" --chdir="$scratch") \
    || fail "sbatch refused the jobs"
[ -n "${merge_job:-}" ] || fail "sbatch gave no job ids"
log "submitted array job $array_job ($n_shards tasks) and merge job $merge_job (afterok)"
deadline=$(($(date +%s) + timeout_s))
while [ -n "$(squeue -h -j "$array_job,$merge_job" 2>/dev/null)" ]; do
    if [ "$(date +%s)" -gt "$deadline" ]; then
        squeue -j "$array_job,$merge_job" >&2 || true
        fail "jobs still queued or running after $timeout_s s"
    fi
    sleep 0.5
done
t3=$(date +%s.%N)

for i in $(seq 0 $((n_shards - 1))); do
    [ -f "$scratch/out/shard_$i.prt" ] || fail "array task $i wrote no shard (see $scratch/out/bake_$i.out)"
done
[ -f "$scratch/merged.prt" ] || fail "the merge job wrote no archive (see $scratch/out/merge.out)"
cmp "$single" "$scratch/merged.prt" || fail "the merged archive differs from the single-process bake"
"$prt" inspect "$scratch/merged.prt" >/dev/null || fail "prt inspect refused the merged archive"

single_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
slurm_s=$(awk -v a="$t2" -v b="$t3" 'BEGIN { print b - a }')
printf 'slurm_test: bunny00 (%s), shadowed transfer, 4 bands, %s samples/vertex\n' "$(basename "$mesh")" "$samples"
printf 'slurm_test: single-process bake %.2f s; Slurm %d-task array + merge %.2f s (submit to done)\n' "$single_s" "$n_shards" "$slurm_s"
printf 'slurm_test: merged archive is byte-identical to the single-process bake (%s bytes): ok\n' "$(stat -c %s "$single")"

# --- the all-frequency bake as an array job (same cluster) -------------------------------
af_mesh=${PRT_SLURM_ALLFREQ_MESH:-$data/meshes/elephant.off}
af_face=${PRT_SLURM_ALLFREQ_FACE:-16}
if [ "$af_mesh" = none ]; then
    echo "slurm_test: allfreq case skipped (PRT_SLURM_ALLFREQ_MESH=none)"
    exit 0
fi
[ -f "$af_mesh" ] || fail "no mesh $af_mesh for the allfreq case (set PRT_SLURM_ALLFREQ_MESH, or none)"
af_mesh=$(cd "$(dirname "$af_mesh")" && pwd)/$(basename "$af_mesh")
af_single=$scratch/allfreq_single.prt
t0=$(date +%s.%N)
"$prt" allfreq bake --mesh "$af_mesh" --face-size "$af_face" --out "$af_single" \
    >"$scratch/allfreq_single.out" 2>&1 || { cat "$scratch/allfreq_single.out" >&2; fail "single-process allfreq bake failed"; }
t1=$(date +%s.%N)
mkdir -p "$scratch/af_out"
export PRT_MESH=$af_mesh PRT_OUT_DIR=$scratch/af_out PRT_FACE_SIZE=$af_face PRT_MATERIAL=lambert \
    PRT_MERGED=$scratch/allfreq_merged.prt
t2=$(date +%s.%N)
read -r af_array af_merge < <("$repo/deploy/slurm/submit_allfreq.sh" "$n_shards" --chdir="$scratch") \
    || fail "sbatch refused the allfreq jobs"
[ -n "${af_merge:-}" ] || fail "sbatch gave no allfreq job ids"
log "submitted allfreq array job $af_array ($n_shards tasks) and merge job $af_merge (afterok)"
deadline=$(($(date +%s) + timeout_s))
while [ -n "$(squeue -h -j "$af_array,$af_merge" 2>/dev/null)" ]; do
    if [ "$(date +%s)" -gt "$deadline" ]; then
        squeue -j "$af_array,$af_merge" >&2 || true
        fail "allfreq jobs still queued or running after $timeout_s s"
    fi
    sleep 0.5
done
t3=$(date +%s.%N)
for i in $(seq 0 $((n_shards - 1))); do
    [ -f "$scratch/af_out/shard_$i.prt" ] || { cat "$scratch/af_out/bake_$i.out" >&2 || true; fail "allfreq array task $i wrote no shard"; }
done
[ -f "$scratch/allfreq_merged.prt" ] || { cat "$scratch/af_out/merge.out" >&2 || true; fail "the allfreq merge job wrote no archive"; }
cmp "$af_single" "$scratch/allfreq_merged.prt" || fail "the merged allfreq archive differs from the single-process bake"
"$prt" allfreq compress "$scratch/allfreq_merged.prt" --out "$scratch/allfreq.bic" >"$scratch/allfreq_compress.out" 2>&1 \
    || { cat "$scratch/allfreq_compress.out" >&2; fail "prt allfreq compress refused the merged bake"; }
single_s=$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')
slurm_s=$(awk -v a="$t2" -v b="$t3" 'BEGIN { print b - a }')
printf 'slurm_test: allfreq bake of %s, 6x%sx%s cube, 2x2 rays per texel\n' "$(basename "$af_mesh")" "$af_face" "$af_face"
printf 'slurm_test: single-process allfreq bake %.2f s; Slurm %d-task array + merge %.2f s (submit to done)\n' "$single_s" "$n_shards" "$slurm_s"
printf 'slurm_test: merged allfreq archive is byte-identical to the single-process bake (%s bytes), and compresses losslessly: ok\n' "$(stat -c %s "$af_single")"
