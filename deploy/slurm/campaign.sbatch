#!/bin/bash
# One shard of a hexad Monte Carlo campaign, as a task of a Slurm job array: task I of an
# array of N flies the runs r with r mod N = I (supervisor campaign reads
# SLURM_ARRAY_TASK_ID and SLURM_ARRAY_TASK_COUNT), on every CPU Slurm gives it.
#
#   deploy/slurm/submit CAMPAIGN.toml OUT SHARDS   # the array and the merge that waits for it
#
# or by hand:
#   jid=$(sbatch --parsable --array=0-$((SHARDS - 1)) deploy/slurm/campaign.sbatch CAMPAIGN.toml OUT)
#   sbatch --dependency=afterok:$jid deploy/slurm/merge.sbatch OUT SHARDS
#
# Arguments: the campaign file, the output folder (shard I writes OUT/shard-I). The
# supervisor is taken from HEXAD_SUPERVISOR, else from PATH.
#SBATCH --job-name=hexad-campaign
#SBATCH --output=%x-%A_%a.out
#SBATCH --cpus-per-task=1
set -euo pipefail
campaign=${1:?usage: campaign.sbatch CAMPAIGN.toml OUT}
out=${2:?usage: campaign.sbatch CAMPAIGN.toml OUT}
supervisor=${HEXAD_SUPERVISOR:-supervisor}
: "${SLURM_ARRAY_TASK_ID:?run as a task of a job array (sbatch --array=0-N)}"
exec "$supervisor" campaign "$campaign" --out "$out/shard-$SLURM_ARRAY_TASK_ID" --jobs "${SLURM_CPUS_PER_TASK:-1}" --quiet
