#!/usr/bin/env bash
# Rebuilds the shipped diffusion model, models/diffusion/, from scratch:
#  1. the training objects: the first 49 procedural shapes (six of each kind and a box:
#     what the shipped model was trained on) and every other one of the 57 YCB objects
#     outside DexYCB (the 21 DexYCB objects are the test set, never trained on);
#  2. their grasps, optimised and validated by ordinary resumable runs (baseline energy,
#     40000 iterations, `bimangrasp` at ρ = 2500, fail-fast);
#  3. `pipeline train` on the grasps that passed.
# Every step resumes: run it again after an interruption. WORK (default .cache/train) holds
# the objects, RUNS (default runs) the two run folders. On 2 cores the runs take about
# 1.5–2 h, the training about 10 min.
set -euo pipefail
cd "$(dirname "$0")/.."
WORK=${WORK:-.cache/train}
RUNS=${RUNS:-runs}
OUT=${OUT:-models/diffusion}
P=(cargo run --release --quiet --)
"${P[@]}" fetch-ycb .cache/ycb
"${P[@]}" shapes --count 49 --out "$WORK/shapes"
mkdir -p "$WORK/ycb_half"
i=0
for f in $(ls .cache/ycb/*.stl | sort); do
  stem=$(basename "$f" .stl)
  if grep -q "\"$stem\"" src/ycb.rs; then continue; fi   # a DexYCB object: test set
  if [ $((i % 2)) -eq 0 ]; then ln -sf "$(readlink -f "$f")" "$WORK/ycb_half/"; fi
  i=$((i + 1))
done
common=(--scaling normalized --scale 0.16 --variants baseline --validate --protocol bimangrasp --rho 2500 --fail-fast)
resume() { [ -f "$1/run.json" ] && echo --resume || true; }
"${P[@]}" run --objects "$WORK/shapes" --batch 48 "${common[@]}" --out "$RUNS/diffusion_shapes" $(resume "$RUNS/diffusion_shapes")
"${P[@]}" run --objects "$WORK/ycb_half" --batch 16 "${common[@]}" --out "$RUNS/diffusion_ycb" $(resume "$RUNS/diffusion_ycb")
"${P[@]}" train --data "$RUNS/diffusion_shapes,$RUNS/diffusion_ycb" --protocol bimangrasp --rho 2500 --out "$OUT" "$@"
