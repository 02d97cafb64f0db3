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
# (rayon uses the CPUs Slurm gives it). A task that fails can be rerun alone:
#   sbatch --array=7 --export=ALL,STUDY=…,OUT=…,SHARDS=16,BACKEND=cpu \
#     deploy/slurm/valvetol-array.sbatch
# (it resumes from its finished chunks), then the merge job again.
#
#SBATCH --job-name=valvetol-shard
#SBATCH --cpus-per-task=16
#SBATCH --mem=16G
#SBATCH --time=04:00:00
#SBATCH --output=valvetol-%A_%a.log

set -euo pipefail

VALVETOL=${VALVETOL:-valvetol}
: "${STUDY:?set STUDY to the study file}"
: "${OUT:?set OUT to the run folder (shards go in OUT/shard_I, the merged run in OUT/merged)}"
: "${SHARDS:?set SHARDS to the number of shards}"
BACKEND=${BACKEND:-cpu}
SCRIPT=${SCRIPT:-$(readlink -f "${BASH_SOURCE[0]}")}

case "${1:-task}" in
submit)
    mkdir -p "$OUT"
    gres=()
    if [ "$BACKEND" = gpu ]; then gres=(--gres=gpu:1); fi
    array=$(sbatch --parsable ${gres[@]+"${gres[@]}"} --array="1-${SHARDS}" \
        --export=ALL,STUDY="$STUDY",OUT="$OUT",SHARDS="$SHARDS",BACKEND="$BACKEND",SCRIPT="$SCRIPT" \
        "$SCRIPT" task)
    merge=$(sbatch --parsable --job-name=valvetol-merge \
        --dependency=afterok:"${array%%;*}" \
        --export=ALL,STUDY="$STUDY",OUT="$OUT",SHARDS="$SHARDS",BACKEND="$BACKEND",SCRIPT="$SCRIPT" \
        "$SCRIPT" merge)
    echo "shards: job $array (array 1-$SHARDS); merge: job $merge (after all shards succeed)"
    ;;
task)
    i=${SLURM_ARRAY_TASK_ID:?run as an array task (see the header)}
    dir="$OUT/shard_$i"
    # A finished shard is left as it is; an interrupted one resumes from its chunks.
    if [ -f "$dir/shard.json" ]; then
        echo "shard $i/$SHARDS already finished in $dir"
        exit 0
    fi
    exec "$VALVETOL" run "$STUDY" --shard "$i/$SHARDS" --out "$dir" \
        --backend "$BACKEND" --quiet --resume
    ;;
merge)
    dirs=()
    for i in $(seq 1 "$SHARDS"); do dirs+=("$OUT/shard_$i"); done
    # --strict: the job fails (exit 2) unless every criterion passes.
    exec "$VALVETOL" merge "${dirs[@]}" --out "$OUT/merged" --force --strict
    ;;
*)
    echo "usage: $0 submit | task | merge" >&2
    exit 1
    ;;
esac
