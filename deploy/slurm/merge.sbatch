#!/bin/bash
# Joins the shard archives of bake_transfer.sbatch into $PRT_MERGED (bytes equal to a
# single-process bake). Queue it after the array: sbatch --dependency=afterok:<array job id>.
#   PRT_BIN      the prt binary                                   [prt on PATH]
#   PRT_OUT_DIR  the folder of shard_<i>.prt
#   PRT_MERGED   the merged archive                               [$PRT_OUT_DIR/merged.prt]
#SBATCH --job-name=prt-merge
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --output=prt-merge_%j.out
set -euo pipefail
: "${PRT_OUT_DIR:?set PRT_OUT_DIR to the folder of the shard archives}"
shopt -s nullglob
shards=("$PRT_OUT_DIR"/shard_*.prt)
if [ ${#shards[@]} -eq 0 ]; then
    echo "error: no shard archives in $PRT_OUT_DIR" >&2
    exit 2
fi
# prt merge refuses missing, duplicate and mismatched shards by name.
exec "${PRT_BIN:-prt}" merge "${shards[@]}" --out "${PRT_MERGED:-$PRT_OUT_DIR/merged.prt}"
