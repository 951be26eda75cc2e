#!/bin/bash
# One array task per shard of `prt bake transfer`: task i of N bakes the contiguous vertex
# range i of N (`--shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT`) into
# $PRT_OUT_DIR/shard_<i>.prt. Submit with submit.sh (which also queues the merge), or:
#   sbatch --array=0-3 --export=ALL,PRT_BIN=...,PRT_MESH=...,PRT_OUT_DIR=... bake_transfer.sbatch
#
# Environment (all but PRT_MESH and PRT_OUT_DIR have defaults):
#   PRT_BIN      the prt binary, reachable from every node        [prt on PATH]
#   PRT_MESH     the mesh file, reachable from every node
#   PRT_OUT_DIR  a shared folder for the shard archives
#   PRT_BANDS    SH bands                                         [4]
#   PRT_SAMPLES  ray samples per vertex                           [256]
#   PRT_KIND     unshadowed | shadowed (interreflected is not shardable) [shadowed]
#   PRT_SEED     seed of the per-vertex streams                   [0]
#SBATCH --job-name=prt-bake
#SBATCH --array=0-3
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=prt-bake_%A_%a.out
set -euo pipefail
: "${PRT_MESH:?set PRT_MESH to the mesh file}"
: "${PRT_OUT_DIR:?set PRT_OUT_DIR to a shared output folder}"
: "${SLURM_ARRAY_TASK_ID:?run this as a Slurm array job (sbatch --array=0-N)}"
# Slurm < 20.11 has no SLURM_ARRAY_TASK_COUNT: derive it from the array bounds (0-based).
count=${SLURM_ARRAY_TASK_COUNT:-$((SLURM_ARRAY_TASK_MAX - SLURM_ARRAY_TASK_MIN + 1))}
# The shards are contiguous ranges indexed from 0: the array must be 0-(count-1).
if [ "${SLURM_ARRAY_TASK_MIN:-0}" != 0 ]; then
    echo "error: the array must start at 0 (got ${SLURM_ARRAY_TASK_MIN})" >&2
    exit 2
fi
# One rayon thread per allocated CPU (task/none does not bind threads).
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
mkdir -p "$PRT_OUT_DIR"
exec "${PRT_BIN:-prt}" bake transfer \
    --mesh "$PRT_MESH" \
    --bands "${PRT_BANDS:-4}" \
    --samples "${PRT_SAMPLES:-256}" \
    --kind "${PRT_KIND:-shadowed}" \
    --seed "${PRT_SEED:-0}" \
    --shard "$SLURM_ARRAY_TASK_ID/$count" \
    --out "$PRT_OUT_DIR/shard_$SLURM_ARRAY_TASK_ID.prt"
