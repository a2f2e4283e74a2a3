#!/usr/bin/env bash
# The diffusion row's committed runs, from the shipped model (models/diffusion):
#  1. the polish curve on the held-out training objects (results/diffusion_polish/held_out/k<K>/), which
#     chose the default polish length, and on the 21 DexYCB test objects
#     (results/diffusion_polish/k<K>/), both under `bimangrasp`, 16 grasps an object;
#  2. results/ycb_dexycb_diffusion/: the DexYCB objects under bimangrasp, gravity6 and
#     force6, the baseline beside the diffusion row (the baseline's cells are
#     results/ycb_dexycb's, which this spec reproduces, so they are copied, not remade).
# Needs `pipeline fetch-ycb .cache/dexycb --dexycb` and the training runs of
# scripts/train_diffusion.sh (for the held-out objects' meshes).
set -euo pipefail
cd "$(dirname "$0")/.."
P=(cargo run --release --quiet --)
KS=${KS:-0 50 100 200 500 1000 2000}
MODEL=${MODEL:-models/diffusion}
common=(--scaling normalized --scale 0.16 --variants diffusion --batch 16 --validate --protocol bimangrasp --fail-fast --diffusion-model "$MODEL")
held=.cache/train/held_out
mkdir -p "$held"
python3 - "$MODEL" "$held" <<'PY'
import json, os, sys
model, held = sys.argv[1], sys.argv[2]
m = json.load(open(os.path.join(model, "manifest.json")))
names = {o["name"] for o in m["objects"] if o["held_out"]}
for run in m["data"]["runs"]:
    for o in json.load(open(os.path.join(run, "run.json")))["objects"]:
        if o["name"] in names:
            src = os.path.abspath(o["input"])
            dst = os.path.join(held, os.path.basename(src))
            if not os.path.exists(dst):
                os.symlink(os.path.realpath(src), dst)
print(f"held-out objects: {len(names)}")
PY
resume() { [ -f "$1/run.json" ] && echo --resume || true; }
for k in $KS; do
  "${P[@]}" run --objects "$held" "${common[@]}" --polish "$k" --out "results/diffusion_polish/held_out/k$k" $(resume "results/diffusion_polish/held_out/k$k")
done
python3 scripts/polish_curve.py results/diffusion_polish/held_out results/diffusion_polish/held_out/curve.svg "held-out training objects"
for k in $KS; do
  "${P[@]}" run --objects .cache/dexycb "${common[@]}" --polish "$k" --out "results/diffusion_polish/k$k" $(resume "results/diffusion_polish/k$k")
done
python3 scripts/polish_curve.py results/diffusion_polish docs/diffusion_polish.svg "DexYCB test objects (unseen), bimangrasp" --reference results/ycb_dexycb:baseline
out=results/ycb_dexycb_diffusion
args=(--objects .cache/dexycb --scaling normalized --scale 0.16 --variants baseline,diffusion --batch 16 --validate --protocol bimangrasp,gravity6,force6 --fail-fast --diffusion-model "$MODEL" --out "$out")
if [ ! -f "$out/run.json" ]; then
  # Write the spec (the run stops at once: --shard 1/1 is not used, so start it and stop it
  # when run.json is there), then put the baseline's cells in.
  "${P[@]}" run "${args[@]}" --quiet & pid=$!
  while [ ! -f "$out/run.json" ]; do sleep 1; done
  kill "$pid"; wait "$pid" || true
  rm -rf "$out/baseline" "$out/diffusion"
  cp -r results/ycb_dexycb/baseline "$out/baseline"
fi
"${P[@]}" run "${args[@]}" --resume
