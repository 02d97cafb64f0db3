#!/bin/bash
# valvetol on Slurm: one shard per array task, then one merge job that waits for all.
#
# Submit with the wrapper mode of this same script (it submits the array and the
# dependent merge, and prints both job ids):
#
#   STUDY=/shared/studies/train.toml OUT=/shared/runs/train SHARDS=16 \
#     BACKEND=cpu bash deploy/slurm/valvetol-array.sbatch submit
#
# Every path must be on a file system all nodes see (the study, its lift table, OUT).
# BACKEND=gpu asks each task for one GPU (--gres=gpu:1); cpu runs on the task's cores
# (rayon uses the CPUs Slurm gives it). Optional: SAMPLES (overrides the study's sample
# count; required for `samples = "auto"`), CHUNK_VARIANTS (variants per checkpoint chunk:
# what a killed or requeued task loses at most), VALVETOL (the binary, if not on PATH),
# EXTRA_SBATCH (more sbatch options for every job, e.g. "--partition=cpu --cpus-per-task=8";
# they override the #SBATCH header below). Logs go to OUT/logs/.
#
# A task that was cancelled or failed is run again alone, with a new merge after it:
#   STUDY=… OUT=… SHARDS=16 bash deploy/slurm/valvetol-array.sbatch retry 7 [9 …]
# (it resumes from its finished chunks). A requeued task (scontrol requeue, preemption,
# node failure) resumes the same way by itself. The first merge job is cancelled by Slurm
# when a task it waits for does not succeed (--kill-on-invalid-dep), so it never waits
# forever on a cancelled task.
#
#SBATCH --job-name=valvetol-shard
#SBATCH --cpus-per-task=16
#SBATCH --mem=16G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --output=valvetol-%A_%a.log

set -euo pipefail

VALVETOL=${VALVETOL:-valvetol}
: "${STUDY:?set STUDY to the study file}"
: "${OUT:?set OUT to the run folder (shards go in OUT/shard_I, the merged run in OUT/merged)}"
: "${SHARDS:?set SHARDS to the number of shards}"
BACKEND=${BACKEND:-cpu}
SAMPLES=${SAMPLES:-}
CHUNK_VARIANTS=${CHUNK_VARIANTS:-}
EXTRA_SBATCH=${EXTRA_SBATCH:-}
SCRIPT=${SCRIPT:-$(readlink -f "${BASH_SOURCE[0]}")}

# What every job of the run is given (the jobs see the submitting environment too).
export_list="ALL,STUDY=$STUDY,OUT=$OUT,SHARDS=$SHARDS,BACKEND=$BACKEND,SAMPLES=$SAMPLES"
export_list+=",CHUNK_VARIANTS=$CHUNK_VARIANTS,VALVETOL=$VALVETOL,SCRIPT=$SCRIPT"

# Submits the shard tasks with array spec $1; prints the array's job id.
submit_tasks() {
    local gres=() extra=()
    if [ "$BACKEND" = gpu ]; then gres=(--gres=gpu:1); fi
    # shellcheck disable=SC2206 # EXTRA_SBATCH is a list of options: split on purpose.
    extra=($EXTRA_SBATCH)
    mkdir -p "$OUT/logs"
    # --open-mode=append: a requeued task's log keeps the interrupted attempt's lines.
    sbatch --parsable ${gres[@]+"${gres[@]}"} --array="$1" \
        --output="$OUT/logs/shard-%A_%a.log" --open-mode=append \
        --export="$export_list" ${extra[@]+"${extra[@]}"} "$SCRIPT" task | cut -d';' -f1
}

# Submits the merge after job $1 succeeds (cancelled if it cannot); prints its job id.
submit_merge() {
    local extra=()
    # shellcheck disable=SC2206
    extra=($EXTRA_SBATCH)
    sbatch --parsable --job-name=valvetol-merge --dependency=afterok:"$1" \
        --kill-on-invalid-dep=yes --output="$OUT/logs/merge-%j.log" \
        --export="$export_list" ${extra[@]+"${extra[@]}"} "$SCRIPT" merge | cut -d';' -f1
}

case "${1:-task}" in
submit)
    array=$(submit_tasks "1-$SHARDS")
    merge=$(submit_merge "$array")
    echo "shards: job $array (array 1-$SHARDS); merge: job $merge (after all shards succeed)"
    ;;
retry)
    shift
    if [ $# -eq 0 ]; then
        echo "usage: $0 retry I [J …]  (the shard numbers to run again, 1..$SHARDS)" >&2
        exit 1
    fi
    for i in "$@"; do
        if ! [[ "$i" =~ ^[0-9]+$ ]] || [ "$i" -lt 1 ] || [ "$i" -gt "$SHARDS" ]; then
            echo "error: retry: shard '$i' is not a number from 1 to SHARDS=$SHARDS" >&2
            exit 1
        fi
    done
    indices=$(IFS=,; echo "$*")
    array=$(submit_tasks "$indices")
    merge=$(submit_merge "$array")
    echo "shards: job $array (array $indices); merge: job $merge (after those succeed)"
    ;;
task)
    i=${SLURM_ARRAY_TASK_ID:?run as an array task (see the header)}
    dir="$OUT/shard_$i"
    # A finished shard is left as it is; an interrupted one resumes from its chunks.
    if [ -f "$dir/shard.json" ]; then
        echo "shard $i/$SHARDS already finished in $dir"
        exit 0
    fi
    args=(run "$STUDY" --shard "$i/$SHARDS" --out "$dir" --backend "$BACKEND" --quiet --resume)
    if [ -n "$SAMPLES" ]; then args+=(--samples "$SAMPLES"); fi
    if [ -n "$CHUNK_VARIANTS" ]; then args+=(--chunk-variants "$CHUNK_VARIANTS"); fi
    exec "$VALVETOL" "${args[@]}"
    ;;
merge)
    dirs=()
    for i in $(seq 1 "$SHARDS"); do dirs+=("$OUT/shard_$i"); done
    # --strict: the job fails (exit 2) unless every criterion passes.
    exec "$VALVETOL" merge "${dirs[@]}" --out "$OUT/merged" --force --strict
    ;;
*)
    echo "usage: $0 submit | retry I [J …] | task | merge" >&2
    exit 1
    ;;
esac
