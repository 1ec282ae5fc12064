#!/bin/bash
# One task of a job array: slice K = SLURM_ARRAY_TASK_ID of N = SLURM_ARRAY_TASK_COUNT of
# an `hhra review`, `hhra global` or `hhra frequency --review` run, written into SHARDS as
# review_raw_C_KofN.bin or global_raw_C_KofN.bin (every condition the arguments name), or
# frequency_raw_KofN.bin. A slice is a function of the run's arguments, K and N alone, so
# the tasks may run on any nodes, in any order.
#
#   sbatch --array=1-N slurm/shard.sbatch SHARDS review|global|frequency ARGS...
#
# ARGS are the run's own (--review FILE --condition all --samples 10000 ...), without
# --shard and --out. `slurm/submit.sh` submits the array and its merge together.
#SBATCH --job-name=hhra-shard
#SBATCH --cpus-per-task=2
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
if [ $# -lt 2 ]; then
    echo "usage: sbatch --array=1-N $0 SHARDS review|global|frequency ARGS..." >&2
    exit 2
fi
shards=$1 kind=$2
shift 2
case $kind in
review | global | frequency) ;;
*)
    echo "$0: the run is review, global or frequency, not '$kind'" >&2
    exit 2
    ;;
esac
: "${SLURM_ARRAY_TASK_ID:?submit it as a job array: sbatch --array=1-N}"
# K/N needs the tasks numbered 1..N with none left out
if [ "$SLURM_ARRAY_TASK_MIN" != 1 ] || [ "$SLURM_ARRAY_TASK_MAX" != "$SLURM_ARRAY_TASK_COUNT" ]; then
    echo "$0: the array must be 1-N with no gaps (it is $SLURM_ARRAY_TASK_MIN-$SLURM_ARRAY_TASK_MAX, $SLURM_ARRAY_TASK_COUNT tasks)" >&2
    exit 2
fi
# the task's cores, not the node's (the results do not depend on the thread count)
export RAYON_NUM_THREADS="${SLURM_CPUS_PER_TASK:-1}"
echo "hhra $kind: shard $SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT on $(hostname), $RAYON_NUM_THREADS thread(s)"
exec "${HHRA:-hhra}" "$kind" "$@" --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" --out "$shards"
