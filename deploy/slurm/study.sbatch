#!/usr/bin/env bash
#SBATCH --job-name=carvib-study
#SBATCH --cpus-per-task=1
# A carvib parameter study as a Slurm job array, and its collect job (docs/studies.md).
#
#   id=$(sbatch --parsable --array=0-15 deploy/slurm/study.sbatch run STUDY.toml OUT_DIR)
#   sbatch --dependency=afterok:$id --kill-on-invalid-dep=yes deploy/slurm/study.sbatch collect OUT_DIR
#
# (deploy/slurm/submit.sh does both.) Each array task runs its shard: carvib takes K and N
# from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT, writes OUT_DIR/shard-K-of-N.csv and
# skips samples already there (resubmitting a failed task resumes it). OUT_DIR must be on
# a file system every node sees. CARVIB names the binary (default: carvib on PATH); each
# task evaluates --cpus-per-task samples at once.
set -euo pipefail
CARVIB=${CARVIB:-carvib}
mode=${1:?usage: study.sbatch run STUDY OUT_DIR | collect OUT_DIR}
case "$mode" in
run)
  study=${2:?study file}; out=${3:?output folder}
  exec "$CARVIB" study "$study" --out "$out" --jobs "${SLURM_CPUS_PER_TASK:-1}"
  ;;
collect)
  out=${2:?output folder}
  exec "$CARVIB" study collect "$out"
  ;;
*)
  echo "study.sbatch: expected run or collect, found $mode" >&2; exit 2 ;;
esac
