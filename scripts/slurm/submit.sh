#!/usr/bin/env bash
# Submits a dualgrasp run to Slurm: a job array of N shards (scripts/slurm/array.sbatch,
# each task `pipeline run … --shard K/N --resume`) and the report as a job that runs once
# all of them have succeeded (scripts/slurm/report.sbatch, --dependency=afterok:).
#
#   scripts/slurm/submit.sh --shards N [--cpus C] [--tasks LIST] [--after JOBS] -- RUN OPTIONS…
#
#   --shards N     how many shards (array tasks) the run is split into
#   --cpus C       CPUs per task (sbatch --cpus-per-task; the shard runs C threads), default 1
#   --tasks LIST   submit only these array tasks (e.g. 3,5-6): to resubmit shards that were
#                  cancelled or failed; they resume their cells
#   --after JOBS   the report also waits for these jobs to succeed (colon-separated job
#                  ids, e.g. the shards of an earlier submission still running: 1234_1:1234_2)
#   RUN OPTIONS    `pipeline run`'s options, the same for every submission of a run
#                  (--shard, --resume and --quiet are added)
#
# Run from the repository root on a login node whose file system the compute nodes share.
# Outputs: the run folder (--out, default runs/run); Slurm's logs in <out>/logs/.
# Other sbatch settings through sbatch's environment variables, e.g.
# SBATCH_PARTITION=cpu SBATCH_TIMELIMIT=12:00:00 SBATCH_ACCOUNT=… SBATCH_QOS=….
set -euo pipefail

usage() { echo "usage: $0 --shards N [--cpus C] [--tasks LIST] [--after JOBS] -- RUN OPTIONS…" >&2; exit 2; }
shards="" tasks="" after="" cpus=1
while [ $# -gt 0 ]; do
  case "$1" in
    --shards) shards="${2:-}"; shift 2 || usage ;;
    --tasks) tasks="${2:-}"; shift 2 || usage ;;
    --cpus) cpus="${2:-}"; shift 2 || usage ;;
    --after) after="${2:-}"; shift 2 || usage ;;
    --) shift; break ;;
    *) echo "submit: unknown option $1 (run options go after --)" >&2; usage ;;
  esac
done
case "$shards" in ''|*[!0-9]*|0) echo "submit: --shards takes a whole number ≥ 1, got '${shards}'" >&2; exit 2 ;; esac
case "$cpus" in ''|*[!0-9]*|0) echo "submit: --cpus takes a whole number ≥ 1, got '${cpus}'" >&2; exit 2 ;; esac
if [ -z "$tasks" ]; then tasks="1-$shards"; fi

out="runs/run"
prev=""
for a in "$@"; do
  if [ "$prev" = "--out" ]; then out="$a"; fi
  case "$a" in --out=*) out="${a#--out=}" ;; --shard|--shard=*|--resume) echo "submit: give the run options without $a (the array script adds it)" >&2; exit 2 ;; esac
  prev="$a"
done

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
pipeline="${DUALGRASP_PIPELINE:-$PWD/target/release/pipeline}"
case "$pipeline" in /*) ;; *) pipeline="$PWD/$pipeline" ;; esac
if [ ! -x "$pipeline" ]; then
  echo "submit: no pipeline binary at $pipeline: build it first (cargo build --release) or set DUALGRASP_PIPELINE" >&2
  exit 2
fi
mkdir -p "$out/logs"

array=$(sbatch --parsable --array="$tasks" --cpus-per-task="$cpus" --chdir="$PWD" \
  --output="$out/logs/shard_%A_%a.out" \
  --export="ALL,DUALGRASP_SHARDS=$shards,DUALGRASP_PIPELINE=$pipeline" \
  "$here/array.sbatch" "$@")
array="${array%%;*}"
dependency="afterok:$array"
if [ -n "$after" ]; then dependency="$dependency:$after"; fi
report=$(sbatch --parsable --dependency="$dependency" --chdir="$PWD" \
  --output="$out/logs/report_%j.out" \
  --export="ALL,DUALGRASP_PIPELINE=$pipeline" \
  "$here/report.sbatch" "$out")
report="${report%%;*}"

echo "array job: $array (tasks $tasks of $shards shards)"
echo "report job: $report (after $dependency)"
echo "outputs: $out/ (one folder per variant × object, then summary.md, summary.json, report.html); logs: $out/logs/"
echo "check: squeue -j $array,$report; $pipeline report $out (lists the missing cells and their shards)"
