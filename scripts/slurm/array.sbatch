#!/usr/bin/env bash
# One task of a dualgrasp run split over a Slurm job array: array task K (of N) runs
#   pipeline run <run options> --shard K/N --resume --quiet
# in the submission directory. Every task shares the run folder (--out, on a file system
# all nodes see); `--resume` makes a requeued or preempted task continue where it stopped
# (finished cells are on disk) and a resubmitted task pick up its remaining cells.
#
# Submit through scripts/slurm/submit.sh (it also queues the report), or by hand with
# array indices 1..N:
#   sbatch --array=1-8 scripts/slurm/array.sbatch --objects .cache/ycb --validate --out runs/ycb
# N is $DUALGRASP_SHARDS if set (submit.sh sets it, so that a resubmission of some tasks
# keeps the run's N), else the array's task count. The binary is $DUALGRASP_PIPELINE
# (default target/release/pipeline). Threads: --threads from the run options, else
# $SLURM_CPUS_PER_TASK (1 when not given); results do not depend on it.
#
# Exit code: pipeline's, except that 1 (some objects failed; recorded in their error.txt
# and in the tables) ends the task successfully, so that the dependent report runs and
# lists them. 2 (bad options, a folder with other settings) fails the task.
#SBATCH --job-name=dualgrasp
#SBATCH --requeue
#SBATCH --open-mode=append
set -uo pipefail

k="${SLURM_ARRAY_TASK_ID:?not a Slurm array task: submit with sbatch --array=1-N}"
n="${DUALGRASP_SHARDS:-${SLURM_ARRAY_TASK_COUNT:?}}"
pipeline="${DUALGRASP_PIPELINE:-target/release/pipeline}"
threads=()
case " $* " in
  *" --threads "* | *" --threads="*) ;;
  *) threads=(--threads "${SLURM_CPUS_PER_TASK:-1}") ;;
esac

echo "dualgrasp: job ${SLURM_ARRAY_JOB_ID:-?}_${k} (restart ${SLURM_RESTART_COUNT:-0}) on $(hostname) at $(date -Is): shard $k/$n"
"$pipeline" run "$@" "${threads[@]}" --shard "$k/$n" --resume --quiet
code=$?
echo "dualgrasp: shard $k/$n ended with exit code $code at $(date -Is)"
if [ "$code" = 1 ]; then
  echo "dualgrasp: some cells of shard $k/$n failed (see above and their error.txt); the report lists them"
  exit 0
fi
exit "$code"
