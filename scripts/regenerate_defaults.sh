#!/usr/bin/env bash
# The committed runs that follow the program's defaults, made again after a change that
# moves grasps or outcomes, and the estimate's models fitted again to them:
#
#   1. results/ycb_dexycb       the 21 normalised DexYCB objects, eight variants, three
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
# SEED=1: a new run folder starts with the committed run's optimised grasps (grasps.json of
# every cell, the `stability` cells' from the sweep that ran that energy,
# results/sweeps/dexycb40000/vs_w20, with the variant named) and with the files of the
# protocols named in KEEP (e.g. KEEP=gravity6: validation*.json / tests*.csv under that
# protocol), so only what changed is computed. The optimiser and the validator are
# deterministic, so the run ends with the files a run from scratch writes (SEED_SKIP="left
# right uni2bim" leaves those variants' cells out, to be optimised again); `check_kept`
# below refuses a kept protocol whose settings changed.
seed() {
  local name=$1 from=$2 out=$work/$1
  [ "${SEED:-0}" = 1 ] && [ ! -d "$out" ] && [ -d "$from" ] || return 0
  echo "regenerate: $name: seeded with the grasps of $from (kept protocols: ${KEEP:-none})"
  local first; first=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['validation']['protocol'])" "$from/run.json")
  for cell in "$from"/*/*/; do
    local rel=${cell#"$from"/}
    [ -f "$cell"grasps.json ] || continue
    # SEED_SKIP: variants whose energy changed, made anew rather than seeded.
    case " ${SEED_SKIP:-} " in *" ${rel%%/*} "*) continue ;; esac
    mkdir -p "$out/$rel"
    cp "$cell"grasps.json "$out/$rel"
    [ -f "$cell"history.csv ] && cp "$cell"history.csv "$out/$rel"
    for p in ${KEEP:-}; do
      if [ "$p" = "$first" ]; then
        [ -f "$cell"validation.json ] && cp "$cell"validation.json "$cell"tests.csv "$out/$rel"
      else
        [ -f "$cell"validation.$p.json ] && cp "$cell"validation.$p.json "$cell"tests.$p.csv "$out/$rel"
      fi
    done
  done
  local vs=results/sweeps/dexycb40000/vs_w20/gravity
  if [ "$name" = ycb_dexycb ] && [ -d "$vs" ]; then
    for cell in "$vs"/*/; do
      local obj; obj=$(basename "$cell")
      mkdir -p "$out/stability/$obj"
      python3 -c "import json,sys; d=json.load(open(sys.argv[1])); d['variant']='stability'; open(sys.argv[2],'w').write(json.dumps(d,separators=(',',':')))" "$cell"grasps.json "$out/stability/$obj/grasps.json"
    done
  fi
}
# A kept protocol's settings in the new run must be those of the run it came from.
check_kept() {
  local name=$1 from=$2
  [ "${SEED:-0}" = 1 ] || return 0
  for p in ${KEEP:-}; do
    python3 - "$from/run.json" "$work/$name/run.json" "$p" <<'PY' || { echo "regenerate: $name: protocol $p changed settings; rerun without KEEP=$p" >&2; exit 1; }
import json, sys
def config(path, p):
    s = json.load(open(path))
    for v in [s['validation']] + s.get('more_validations', []):
        if v['protocol'] == p:
            v = dict(v); v['criteria'] = {k: x for k, x in v['criteria'].items() if k != 'stop_at_first_failure'}
            return v
sys.exit(0 if config(sys.argv[1], sys.argv[3]) == config(sys.argv[2], sys.argv[3]) else 1)
PY
  done
}
# The diffusion variant's YCB run is results/ycb_dexycb_diffusion (scripts/diffusion_eval.sh).
eight=(--variants baseline,sep,gravity,all,stability,left,right,uni2bim)
ycb=(--objects .cache/dexycb --validate --batch 16 --scaling normalized --scale 0.16 --protocol bimangrasp,gravity6,force6 --fail-fast)
# CAL_ONLY=1: only the calibration runs and the refit (the seed-0 runs stay as committed).
if [ "${CAL_ONLY:-0}" != 1 ]; then
seed ycb_dexycb results/ycb_dexycb
run ycb_dexycb "${ycb[@]}" "${eight[@]}"
check_kept ycb_dexycb results/ycb_dexycb
seed embedded results/embedded
run embedded --validate --batch 16
check_kept embedded results/embedded
fi
# The calibration runs: CAL_PROTOCOLS (default all three) on the seven paper variants. With
# CAL_PROTOCOLS=bimangrasp,force6 and CAL_SUFFIX=_new_protocols, a protocol change refits
# only those protocols' models: the new runs go beside the committed ones, which keep
# giving the gravity6 model, and `pipeline calibrate` reads all four.
cal_protocols=${CAL_PROTOCOLS:-bimangrasp,gravity6,force6}
cal_suffix=${CAL_SUFFIX:-}
seven=(--variants baseline,sep,gravity,all,left,right,uni2bim)
# CAL_RUNS: which calibration runs to make (default both; "embedded_seed1" alone is the
# quick one, about 10 minutes for two protocols). The models of 2026-12-20 came from
#   CAL_PROTOCOLS=bimangrasp,force6 CAL_SUFFIX=_new_protocols CAL_RUNS=embedded_seed1
#   CAL_PROTOCOLS=force6 CAL_SUFFIX=_force6 CAL_RUNS=dexycb_seed1
# and the `bimangrasp` YCB run of 2026-12-24 (its single-hand cells optimised without E_vew):
#   SEED=1 SEED_SKIP="left right uni2bim" CAL_ONLY=1 CAL_PROTOCOLS=bimangrasp CAL_SUFFIX=_bimangrasp CAL_RUNS=dexycb_seed1
cal_runs_made=${CAL_RUNS:-embedded_seed1 dexycb_seed1}
for c in $cal_runs_made; do
  KEEP= seed "$c$cal_suffix" "results/calibration/$c"
  case $c in
    embedded_seed1) run "$c$cal_suffix" --validate --batch 16 --seed 1 --protocol "$cal_protocols" --fail-fast "${seven[@]}" ;;
    dexycb_seed1) run "$c$cal_suffix" "${ycb[@]/bimangrasp,gravity6,force6/$cal_protocols}" --seed 1 "${seven[@]}" ;;
  esac
done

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
if [ "${CAL_ONLY:-0}" != 1 ]; then
  replace_whole ycb_dexycb ycb_dexycb
  replace_whole embedded embedded
fi
for c in $cal_runs_made; do
  replace_lean "$c$cal_suffix"
done
# Every committed calibration run, in name order: each protocol's model learns from every
# run validated with its settings.
cal_runs=()
for d in results/calibration/*; do [ -d "$d" ] && cal_runs+=("$d"); done
pipeline calibrate "${cal_runs[@]}" --out models/estimate_calibration.json
# The binary embeds the models: the reports below must be written by one that has the new
# file, so rebuild unless a binary was given (then rerun the two reports by hand).
if [ -z "${PIPELINE:-}" ]; then
  pipeline report results/ycb_dexycb > /dev/null
  pipeline report results/embedded > /dev/null
else
  echo "regenerate: models refitted; rebuild, then: pipeline report results/ycb_dexycb; pipeline report results/embedded"
fi
echo "regenerate: done; README.md, docs/ and results/README.md want the new figures (cargo test --release --test it docs checks README's tables)"
