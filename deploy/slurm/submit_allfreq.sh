#!/bin/bash
# Submits the sharded all-frequency bake (bake_allfreq.sbatch) as an array job of N tasks
# and the merge (merge.sbatch) as a job that runs only if every task succeeded
# (--dependency=afterok). Prints "ARRAY_JOB_ID MERGE_JOB_ID".
#   submit_allfreq.sh N [extra sbatch options...]
# with PRT_BIN, PRT_MESH, PRT_OUT_DIR (and optionally PRT_MATERIAL, PRT_FACE_SIZE,
# PRT_MERGED) in the environment; sbatch passes them on (--export=ALL).
# Then: prt allfreq compress "$PRT_MERGED" --out T.bic
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
n=${1:?usage: submit_allfreq.sh N_SHARDS [sbatch options...]}
shift
case $n in
    '' | *[!0-9]*) echo "error: N_SHARDS must be a positive integer, got $n" >&2; exit 2 ;;
esac
if [ "$n" -lt 1 ]; then echo "error: N_SHARDS must be at least 1" >&2; exit 2; fi
: "${PRT_MESH:?set PRT_MESH}" "${PRT_OUT_DIR:?set PRT_OUT_DIR}"
mkdir -p "$PRT_OUT_DIR"
array=$(sbatch --parsable --export=ALL --array="0-$((n - 1))" \
    --output="$PRT_OUT_DIR/bake_%a.out" "$@" "$here/bake_allfreq.sbatch")
array=${array%%;*}
merge=$(sbatch --parsable --export=ALL --dependency="afterok:$array" \
    --output="$PRT_OUT_DIR/merge.out" "$@" "$here/merge.sbatch")
merge=${merge%%;*}
echo "$array $merge"
