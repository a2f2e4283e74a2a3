#!/usr/bin/env bash
# The proposal's terms swept: one `pipeline run` per setting, each a single
# variant whose energy is the baseline's plus the setting's changes
# (results/sweeps/configs/<setting>.json), on the same objects, optimiser settings, seed
# and protocols as a committed base run, so every grasp pairs with the base run's
# baseline grasp of the same object and index. `pipeline sweep` then writes the table of
# every setting against that baseline (intervals, bootstrap difference, McNemar).
#
#   scripts/sweep_seed_terms.sh dexycb     # 21 normalised DexYCB objects
#   scripts/sweep_seed_terms.sh embedded   # the embedded objects
#   scripts/sweep_seed_terms.sh dexycb64   # the two settings that point to a gain, at 64 grasps
#                                          # an object, with --fail-fast (success is all the
#                                          # sweep reads)
#   scripts/sweep_seed_terms.sh dexycb40000  # vertical stability alone against results/ycb_dexycb
#                                            # at the default 40000 iterations
#   scripts/sweep_seed_terms.sh wrench_qp    # the proposal's terms on top of BODex's force-closure
#                                            # QP, against results/ycb_dexycb_wrench_qp
#
# Every sweep but dexycb40000 runs 5000 iterations (`--iters 5000`: the proposal's per-iteration
# schedule, the default until 2026-12-17) against a base run of its own in the sweep's
# folder, made here first when it is missing: dexycb's `ycb_dexycb_5000/` and embedded's `embedded_5000/` are
# the baseline, sep, gravity and all variants of `results/ycb_dexycb` and
# `results/embedded` as they were at 5000 iterations (grasp for grasp the same as that
# command makes), dexycb64's `base/` a baseline run at 64 grasps an object.
#
# Interrupted, it resumes: a finished setting is skipped, an unfinished one continues.
# Each finished setting keeps its tables, run.json, grasps.json and tests*.csv: history.csv
# (repeated in grasps.json), validation*.json (3 MB a setting; `pipeline sweep` reads the
# outcomes from tests*.csv, and a --resume of the setting's run rebuilds them) and
# report.html are removed to keep results/ small.
set -euo pipefail
cd "$(dirname "$0")/.."
which="${1:-dexycb}"
# PIPELINE: a built binary to use instead of `cargo run --release` (e.g. one copied aside,
# so that rebuilding during a long sweep does not change it halfway).
pipeline() { if [ -n "${PIPELINE:-}" ]; then "$PIPELINE" "$@"; else cargo run --release --quiet -- "$@"; fi; }
configs=results/sweeps/configs

case "$which" in
  dexycb)
    [ -d .cache/dexycb ] || pipeline fetch-ycb .cache/dexycb --dexycb
    out=results/sweeps/dexycb
    base=$out/ycb_dexycb_5000
    settings="sep_w5_d05 sep_w50_d05 sep_w500_d05 sep_w50_d10 sep_w500_d10 div_w1 div_w10 div_w10_a10 gs_w10 gs_w50 gs_w10_t2 vs_w20 vs_w100"
    run_options=(--objects .cache/dexycb --batch 16 --iters 5000 --scaling normalized --scale 0.16 --protocol bimangrasp,force6)
    base_options=(--objects .cache/dexycb --batch 16 --iters 5000 --scaling normalized --scale 0.16 --protocol bimangrasp,gravity6,force6 --variants baseline,sep,gravity,all)
    ;;
  dexycb64)
    [ -d .cache/dexycb ] || pipeline fetch-ycb .cache/dexycb --dexycb
    base=results/sweeps/dexycb64/base
    out=results/sweeps/dexycb64
    settings="vs_w20 div_w10"
    run_options=(--objects .cache/dexycb --batch 64 --iters 5000 --scaling normalized --scale 0.16 --protocol bimangrasp,force6 --fail-fast)
    base_options=("${run_options[@]}" --variants baseline)
    ;;
  dexycb40000)
    # Against the committed default run itself (40000 iterations, seed 0, three protocols):
    # the base is results/ycb_dexycb, remade here (by its own command) only if it is missing.
    [ -d .cache/dexycb ] || pipeline fetch-ycb .cache/dexycb --dexycb
    base=results/ycb_dexycb
    out=results/sweeps/dexycb40000
    settings="vs_w20"
    run_options=(--objects .cache/dexycb --batch 16 --iters 40000 --scaling normalized --scale 0.16 --protocol bimangrasp,gravity6,force6 --fail-fast)
    base_options=("${run_options[@]}")
    ;;
  wrench_qp)
    # The proposal's terms on top of BODex's force-closure QP (fc_form wrench_qp, w_fc 100),
    # against results/ycb_dexycb_wrench_qp (its baseline, 4 grasps an object; its
    # wrench_qp row is the QP alone).
    [ -d .cache/dexycb ] || pipeline fetch-ycb .cache/dexycb --dexycb
    base=results/ycb_dexycb_wrench_qp
    out=results/sweeps/dexycb_wrench_qp
    settings="qp_sep_w5 qp_gs_w10_vs_w20 qp_vs_w20"
    run_options=(--objects .cache/dexycb --batch 4 --scaling normalized --scale 0.16 --protocol bimangrasp,force6)
    base_options=("${run_options[@]}" --variants baseline,wrench_qp)
    ;;
  embedded)
    out=results/sweeps/embedded
    base=$out/embedded_5000
    settings="sep_w50_d02 sep_w500_d02 sep_w50_d05 sep_w500_d05 div_w10 gs_w10 vs_w20"
    run_options=(--batch 16 --iters 5000)
    base_options=(--batch 16 --iters 5000 --variants baseline,sep,gravity,all)
    ;;
  *) echo "usage: $0 dexycb|embedded|dexycb64|dexycb40000|wrench_qp" >&2; exit 2 ;;
esac

mkdir -p "$out"
# slim DIR: what a committed setting keeps (see above).
slim() {
  find "$1" \( -name history.csv -o -name 'validation*.json' \) -delete
  rm -f "$1/report.html"
}
# The base is complete once its grasps are all there (a committed base keeps no summary).
marker="$out/.${base##*/}.unfinished"
if [ ! -f "$base/run.json" ] || [ -f "$marker" ]; then
  resume=()
  [ -f "$base/run.json" ] && resume=(--resume)
  touch "$marker"
  echo "sweep: base ($base)"
  pipeline run "${base_options[@]}" --validate --out "$base" --quiet "${resume[@]}" || echo "sweep: base ended with failures (see $base/summary.md)"
  slim "$base"
  rm -f "$marker"
fi
for s in $settings; do
  variant=$(python3 -c 'import json,sys; print(*json.load(open(sys.argv[1]))["energy"])' "$configs/$s.json")
  resume=()
  [ -f "$out/$s/run.json" ] && resume=(--resume)
  if [ -f "$out/$s/summary.json" ]; then echo "sweep: $s done"; continue; fi
  echo "sweep: $s ($variant)"
  pipeline run "${run_options[@]}" --validate --variants "$variant" --config "$configs/$s.json" --out "$out/$s" --quiet "${resume[@]}" || echo "sweep: $s ended with failures (see $out/$s/summary.md)"
  slim "$out/$s"
done
pipeline sweep --base "$base" --out "$out" $(for s in $settings; do echo "$out/$s"; done)
