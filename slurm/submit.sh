#!/bin/bash
# Submits an `hhra review`, `hhra global` or `hhra frequency --review` run to Slurm as a
# job array of N shards and a merge that starts when every shard has succeeded (and is
# cancelled if one fails):
#
#   slurm/submit.sh [--wait] N SHARDS RESULTS review|global|frequency ARGS...
#
# e.g. slurm/submit.sh 32 shards/ results/ global --review my-review.toml \
#          --params my-actuator.toml --condition all --base-samples 16384
#
# ARGS are the run's own, without --shard and --out. The jobs' logs go to the directory it
# is run from; options for both jobs go in SBATCH_* variables (SBATCH_PARTITION,
# SBATCH_TIMELIMIT, ...), and HHRA names the hhra binary if it is not on the nodes' PATH.
# With --wait it returns when the merge has ended, with the merge's exit status.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
wait=()
if [ "${1:-}" = --wait ]; then
    wait=(--wait)
    shift
fi
if [ $# -lt 4 ] || ! [[ $1 =~ ^[1-9][0-9]*$ ]]; then
    echo "usage: $0 [--wait] N SHARDS RESULTS review|global|frequency ARGS..." >&2
    exit 2
fi
n=$1 shards=$2 results=$3 kind=$4
shift 4
mkdir -p "$shards"
array=$(sbatch --parsable --array="1-$n" "$here/shard.sbatch" "$shards" "$kind" "$@")
array=${array%%;*}
echo "submitted job array $array: $n shards of hhra $kind into $shards"
merge_job=(--dependency="afterok:$array" --kill-on-invalid-dep=yes
    "$here/merge.sbatch" "$shards" "$results" "$kind" "$@")
if [ ${#wait[@]} -eq 0 ]; then
    merge=$(sbatch --parsable "${merge_job[@]}")
    echo "merge job ${merge%%;*}: into $results once every shard has succeeded"
else
    echo "waiting for the merge into $results (once every shard has succeeded)"
    status=0
    merge=$(sbatch --parsable --wait "${merge_job[@]}") || status=$?
    merge=${merge%%;*}
    # a merge cancelled because a shard failed never ran, and sbatch --wait returns 0 for
    # it: the job's state says what happened (while the controller still holds it)
    state=$(scontrol --oneliner show job "$merge" 2>/dev/null | grep -o 'JobState=[A-Z_]*' || true)
    state=${state#JobState=}
    if [ -n "$state" ] && [ "$state" != COMPLETED ] && [ "$status" = 0 ]; then
        status=1
    fi
    echo "merge job $merge: ended ${state:-(state no longer known)} with exit status $status"
    exit "$status"
fi
