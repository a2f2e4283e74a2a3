#!/usr/bin/env bash
# The report of a sharded run: `pipeline report RUN_DIR` builds summary.{md,csv,json} and
# report.html once every cell is in, and otherwise lists the missing cells with the shards
# that own them (exit 1). submit.sh queues it after the array (--dependency=afterok:).
#SBATCH --job-name=dualgrasp-report
#SBATCH --open-mode=append
set -euo pipefail
exec "${DUALGRASP_PIPELINE:-target/release/pipeline}" report "${1:?usage: report.sbatch RUN_DIR}"
