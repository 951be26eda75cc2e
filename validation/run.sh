#!/usr/bin/env bash
# Independent validation of prt against Mitsuba 3 (issue 3, item 7).  CI runs: bash validation/run.sh
#
# Scene: assets/meshes/bunny_1839v.obj scaled to height 1, 1 % above a 5 x 5 ground quad at
# y = 0 (one PLY with area-weighted normals that both renderers read), diffuse albedo 0.7,
# direct light only, real Poly Haven environment maps from assets/env.
#   1. Mitsuba self-tests: lat-long orientation, camera convention, closed forms.
#   2. per-vertex shadowed irradiance / pi: prt shade-vertices --method reference-shadowed
#      vs Mitsuba ray_test visibility + envmap emitter (MIS of cosine and emitter sampling).
#   3. 128 x 128 images under two maps: prt render --method reference vs Mitsuba path, max_depth = 2.
#   4. the Cornell box (area light, all bounces): Mitsuba's own cornell_box() (validation/cornell.py)
#      vs prt ifield pathtrace --scene cornell, 128 x 128, 512 spp.
#   5. compare.py: mean ratio within 1 %, relative RMSE (per vertex, 8x8 blocks) <= 2 %.
# Each side runs twice with different seeds so that compare.py knows the Monte Carlo noise.
#
# Environment: PRT_VALIDATION_OUT (default target/validation), PRT_BIN (skip the cargo build),
# PRT_VALIDATION_QUICK=1 (fewer samples, for trying things out; CI uses the default).
# --mitsuba-only: steps 1 and the Mitsuba halves of 2 and 3 (no prt needed).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
target_dir="${CARGO_TARGET_DIR:-$root/target}"
out="${PRT_VALIDATION_OUT:-$target_dir/validation}"
mkdir -p "$out"
mitsuba_only=0
[ "${1:-}" = "--mitsuba-only" ] && mitsuba_only=1

MESH=assets/meshes/bunny_1839v.obj
ENV_VERTICES=assets/env/studio_512x256.exr
# images: the studio (several area lights) and the sky (a sun: sharp shadows, a 2e4 peak)
ENV_IMAGES="assets/env/studio_512x256.exr assets/env/sky_512x256.exr"
W=128 H=128
EYE=0.8,0.9,2.4 TARGET=0,0.45,0 UP=0,1,0 FOV=40
# samples per run (each side runs twice)
PRT_VERTEX_SAMPLES=4096 MTS_VERTEX_SAMPLES=1024
PRT_SPP=512 MTS_SPP=512
# Cornell box (Mitsuba's own cornell_box(); prt ifield pathtrace, area lights, max depth 7 = Mitsuba's 8)
CORNELL_SPP=512
if [ "${PRT_VALIDATION_QUICK:-0}" = 1 ]; then
    PRT_VERTEX_SAMPLES=1024 MTS_VERTEX_SAMPLES=128 PRT_SPP=64 MTS_SPP=32 CORNELL_SPP=64
fi

t_start=$(date +%s)
stamp() { echo "[$(( $(date +%s) - t_start )) s] $*"; }

stamp "setup"
bash validation/setup.sh
PY="$root/validation/.venv/bin/python"
REF="$PY validation/mitsuba_reference.py"

stamp "mitsuba self-tests"
$REF selftest --env "$ENV_VERTICES"

stamp "scene"
$REF scene --mesh "$MESH" --out "$out/scene.ply"

if [ $mitsuba_only = 0 ]; then
    if [ -n "${PRT_BIN:-}" ]; then
        prt="$PRT_BIN"
    else
        stamp "cargo build --release -p prt-cli"
        cargo build --release -p prt-cli
        prt="$target_dir/release/prt"
    fi
    for sub in shade-vertices render; do
        if ! "$prt" "$sub" --help >/dev/null 2>&1; then
            echo "error: '$prt $sub' does not exist yet; run with --mitsuba-only for the reference half" >&2
            exit 1
        fi
    done
    for seed in 1 2; do
        stamp "prt shade-vertices seed $seed ($PRT_VERTEX_SAMPLES samples)"
        "$prt" shade-vertices --mesh "$out/scene.ply" --env "$ENV_VERTICES" --method reference-shadowed \
            --samples "$PRT_VERTEX_SAMPLES" --seed "$seed" --out "$out/prt_vertices_$seed.csv"
        for env in $ENV_IMAGES; do
            name=$(basename "$env" .exr)
            stamp "prt render $name seed $seed ($PRT_SPP spp)"
            "$prt" render --mesh "$out/scene.ply" --env "$env" --method reference --spp "$PRT_SPP" --seed "$seed" \
                --width $W --height $H --eye "$EYE" --target "$TARGET" --up "$UP" --fov "$FOV" \
                --out "$out/prt_${name}_$seed.exr"
        done
        stamp "prt ifield pathtrace cornell seed $seed ($CORNELL_SPP spp)"
        "$prt" ifield pathtrace --scene cornell --spp "$CORNELL_SPP" --seed "$seed" --width $W --height $H \
            --max-depth 7 --out "$out/prt_cornell_$seed.exr"
    done
fi

for seed in 1 2; do
    stamp "mitsuba vertices seed $seed ($MTS_VERTEX_SAMPLES samples)"
    $REF vertices --mesh "$out/scene.ply" --env "$ENV_VERTICES" --samples "$MTS_VERTEX_SAMPLES" --seed "$seed" \
        --out "$out/mitsuba_vertices_$seed.csv"
    for env in $ENV_IMAGES; do
        name=$(basename "$env" .exr)
        stamp "mitsuba render $name seed $seed ($MTS_SPP spp)"
        $REF render --mesh "$out/scene.ply" --env "$env" --spp "$MTS_SPP" --seed "$seed" \
            --width $W --height $H --eye "$EYE" --target "$TARGET" --up "$UP" --fov "$FOV" \
            --out "$out/mitsuba_${name}_$seed.exr"
    done
    stamp "mitsuba cornell_box() seed $seed ($CORNELL_SPP spp)"
    $PY validation/cornell.py render --spp "$CORNELL_SPP" --seed "$seed" --width $W --height $H \
        --max-depth 8 --out "$out/mitsuba_cornell_$seed.exr"
done

if [ $mitsuba_only = 1 ]; then
    stamp "mitsuba-only: the two Mitsuba runs against each other (their noise level; information only)"
    $PY validation/compare.py --prt-vertices "$out/mitsuba_vertices_1.csv" --ref-vertices "$out/mitsuba_vertices_2.csv" || true
    for env in $ENV_IMAGES; do
        name=$(basename "$env" .exr)
        $PY validation/compare.py --prt-image "$out/mitsuba_${name}_1.exr" --ref-image "$out/mitsuba_${name}_2.exr" || true
    done
    stamp "done (mitsuba only; outputs in $out)"
    exit 0
fi

status=0
stamp "compare: per-vertex shadowed irradiance, $(basename "$ENV_VERTICES")"
$PY validation/compare.py \
    --prt-vertices "$out"/prt_vertices_{1,2}.csv --ref-vertices "$out"/mitsuba_vertices_{1,2}.csv || status=1
for env in $ENV_IMAGES; do
    name=$(basename "$env" .exr)
    stamp "compare: image, $name"
    $PY validation/compare.py \
        --prt-image "$out"/prt_"$name"_{1,2}.exr --ref-image "$out"/mitsuba_"$name"_{1,2}.exr \
        --diff-png "$out/compare_$name.png" || status=1
done
stamp "compare: image, cornell box (area light, all bounces)"
$PY validation/compare.py \
    --prt-image "$out"/prt_cornell_{1,2}.exr --ref-image "$out"/mitsuba_cornell_{1,2}.exr \
    --diff-png "$out/compare_cornell.png" || status=1
if [ $status = 0 ]; then
    stamp "validation passed (outputs in $out)"
else
    stamp "validation FAILED (outputs in $out)"
fi
exit $status
