#!/bin/bash
# Joins the shards of an `hhra review`, `hhra global` or `hhra frequency --review` job
# array into the single run's tables and figures in RESULTS, byte for byte: `hhra review
# merge SHARDS ARGS --out RESULTS` (likewise `hhra frequency merge`: these merges are given
# the run's arguments and check them against the shards'), or `hhra global merge SHARDS
# --out RESULTS` (the global shards carry theirs).
#
#   sbatch --dependency=afterok:ARRAY_JOB slurm/merge.sbatch SHARDS RESULTS review|global|frequency ARGS...
#SBATCH --job-name=hhra-merge
#SBATCH --cpus-per-task=2
#SBATCH --output=%x-%j.out
set -euo pipefail
if [ $# -lt 3 ]; then
    echo "usage: sbatch $0 SHARDS RESULTS review|global|frequency ARGS..." >&2
    exit 2
fi
shards=$1 results=$2 kind=$3
shift 3
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
case $kind in
review | frequency) exec "${HHRA:-hhra}" "$kind" merge "$shards" "$@" --out "$results" ;;
global) exec "${HHRA:-hhra}" global merge "$shards" --out "$results" ;;
*)
    echo "$0: the run is review, global or frequency, not '$kind'" >&2
    exit 2
    ;;
esac
