#!/bin/bash
# Joins the shards of a hexad campaign once every task of its job array has succeeded
# (submit it with --dependency=afterok:<array job id>): OUT/shard-0 … OUT/shard-(N-1) into
# OUT/merged, whose runs.jsonl and summary.json are the unsharded campaign's byte for byte.
# The merge refuses a campaign with a run missing or flown twice.
#
# Arguments: the output folder of the shards, the number of shards.
#SBATCH --job-name=hexad-campaign-merge
#SBATCH --output=%x-%j.out
set -euo pipefail
out=${1:?usage: merge.sbatch OUT SHARDS}
shards=${2:?usage: merge.sbatch OUT SHARDS}
supervisor=${HEXAD_SUPERVISOR:-supervisor}
dirs=()
for ((i = 0; i < shards; i++)); do dirs+=("$out/shard-$i"); done
exec "$supervisor" campaign merge "${dirs[@]}" --out "$out/merged"
