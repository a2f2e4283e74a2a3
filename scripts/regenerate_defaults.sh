#!/usr/bin/env bash
# The committed runs that follow the program's defaults, made again after a change that
# moves grasps or outcomes, and the estimate's models fitted again to them:
#
#   1. results/ycb_dexycb       the 21 normalised DexYCB objects, seven variants, three
#                               protocols, --fail-fast (seed 0)
#   2. results/embedded         the README's main job (seed 0)
#   3. results/calibration/     the same two with --seed 1 (the embedded one under three
#                               protocols too), kept lean: run.json, the tables, per cell
#                               grasps.json and tests*.csv, the baseline's validation.json
#   4. models/estimate_calibration.json   `pipeline calibrate` on the two seed-1 runs
#   5. the tables and report.html of 1 and 2 rebuilt with the new models (`pipeline report`)
#
#   scripts/regenerate_defaults.sh WORK_DIR
#
# The runs go to WORK_DIR first (whole, resumable: run the script again after an
# interruption and finished runs are skipped, unfinished ones resumed), and only a finished
# run replaces its results/ folder. On a 2-core AMD EPYC VM at the 40000-iteration
# default: about 57 + 8.5 + 50 + 15.5 minutes (measured 2026-12-18, partly shared).
#
# PIPELINE: a built binary to use instead of `cargo run --release` (copy one aside so that
# a rebuild during the hours this takes does not change it halfway).
set -euo pipefail
cd "$(dirname "$0")/.."
work="${1:?usage: $0 WORK_DIR}"
mkdir -p "$work"
pipeline() { if [ -n "${PIPELINE:-}" ]; then "$PIPELINE" "$@"; else cargo run --release --quiet -- "$@"; fi; }
[ -d .cache/dexycb ] || pipeline fetch-ycb .cache/dexycb --dexycb

# A run into $work/$name unless finished (its summary.json written), resuming a partial one.
run() {
  local name=$1; shift
  local out=$work/$name
  if [ -f "$out/summary.json" ]; then echo "regenerate: $name finished, kept"; return; fi
  local resume=(); [ -d "$out" ] && resume=(--resume)
  echo "regenerate: $name: pipeline run $* --out $out ${resume[*]}"
  pipeline run "$@" --quiet --out "$out" "${resume[@]}" || [ $? -eq 1 ]
  [ -f "$out/summary.json" ] || { echo "regenerate: $name did not finish" >&2; exit 1; }
}
ycb=(--objects .cache/dexycb --validate --batch 16 --scaling normalized --scale 0.16 --protocol bimangrasp,gravity6,force6 --fail-fast)
run ycb_dexycb "${ycb[@]}"
run embedded --validate --batch 16
run dexycb_seed1 "${ycb[@]}" --seed 1
run embedded_seed1 --validate --batch 16 --seed 1 --protocol gravity6,force6,bimangrasp --fail-fast

# A finished run in the place of a committed one: whole for the seed-0 runs, lean for the
# calibration runs.
replace_whole() { rm -rf "results/$2"; mkdir -p "results/$2"; cp -r "$work/$1/." "results/$2/"; }
replace_lean() {
  local src=$work/$1 dst=results/calibration/$1
  rm -rf "$dst"; mkdir -p "$dst"
  cp "$src"/run.json "$src"/summary.md "$src"/summary.csv "$src"/summary.json "$dst"/
  for cell in "$src"/*/*/; do
    local rel=${cell#"$src"/}
    mkdir -p "$dst/$rel"
    cp "$cell"grasps.json "$cell"tests*.csv "$dst/$rel"
    [ -f "$cell"error.txt ] && cp "$cell"error.txt "$dst/$rel"
    case "$rel" in baseline/*) cp "$cell"validation.json "$dst/$rel" ;; esac
  done
}
replace_whole ycb_dexycb ycb_dexycb
replace_whole embedded embedded
replace_lean dexycb_seed1
replace_lean embedded_seed1
pipeline calibrate results/calibration/dexycb_seed1 results/calibration/embedded_seed1 --out models/estimate_calibration.json
# The binary embeds the models: the reports below must be written by one that has the new
# file, so rebuild unless a binary was given (then rerun the two reports by hand).
if [ -z "${PIPELINE:-}" ]; then
  pipeline report results/ycb_dexycb > /dev/null
  pipeline report results/embedded > /dev/null
else
  echo "regenerate: models refitted; rebuild, then: pipeline report results/ycb_dexycb; pipeline report results/embedded"
fi
echo "regenerate: done; README.md, docs/ and results/README.md want the new figures (cargo test --release --test it docs checks README's tables)"
