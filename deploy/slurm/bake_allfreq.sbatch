#!/bin/bash
# One array task per shard of `prt allfreq bake`: task i of N bakes the contiguous vertex
# range i of N (`--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`) into
# $PRT_OUT_DIR/shard_<i>.prt. Submit with submit_allfreq.sh (which also queues the merge), or:
#   sbatch --array=0-3 --export=ALL,PRT_BIN=...,PRT_MESH=...,PRT_OUT_DIR=... bake_allfreq.sbatch
# The shards join with merge.sbatch (`prt merge`), byte-identical to a single-process bake.
#
# Environment (all but PRT_MESH and PRT_OUT_DIR have defaults):
#   PRT_BIN        the prt binary, reachable from every node        [prt on PATH]
#   PRT_MESH       the mesh file, reachable from every node
#   PRT_OUT_DIR    a shared folder for the shard archives
#   PRT_MATERIAL   lambert | phong:N                                [lambert]
#   PRT_FACE_SIZE  cube-map edge N (6 N^2 global directions)        [32]
#SBATCH --job-name=prt-allfreq
#SBATCH --array=0-3
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=prt-allfreq_%A_%a.out
set -euo pipefail
: "${PRT_MESH:?set PRT_MESH to the mesh file}"
: "${PRT_OUT_DIR:?set PRT_OUT_DIR to a shared output folder}"
: "${SLURM_ARRAY_TASK_ID:?run this as a Slurm array job (sbatch --array=0-N)}"
count=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))}
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ]; then
    echo "error: the array must start at 0 (got ${SLURM_ARRAY_TASK_MIN})" >&2
    exit 2
fi
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
mkdir -p "$PRT_OUT_DIR"
exec "${PRT_BIN:-prt}" allfreq bake \
    --mesh "$PRT_MESH" \
    --material "${PRT_MATERIAL:-lambert}" \
    --face-size "${PRT_FACE_SIZE:-32}" \
    --shard "$SLURM_ARRAY_TASK_ID/$count" \
    --out "$PRT_OUT_DIR/shard_$SLURM_ARRAY_TASK_ID.prt"
