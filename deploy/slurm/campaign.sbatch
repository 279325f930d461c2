#!/usr/bin/env bash
#SBATCH --job-name=cayley-campaign
#SBATCH --cpus-per-task=2
#SBATCH --time=01:00:00
# One shard of a campaign per array task; submitted by submit.sh (which sets CAMPAIGN_SCENARIO,
# CAMPAIGN_OUT, CAMPAIGN_ARGS and --array=0-(N-1)). A re-run (requeue after pre-emption)
# resumes the shard instead of starting it again.
set -euo pipefail
k=$SLURM_ARRAY_TASK_ID
n=$SLURM_ARRAY_TASK_COUNT
dir="$CAMPAIGN_OUT/shard-$k"
resume=()
[ -f "$dir/campaign.json" ] && resume=(--resume)
# shellcheck disable=SC2086  # CAMPAIGN_ARGS is a list of options
"$CAYLEY" campaign "$CAMPAIGN_SCENARIO" --shard "$k/$n" --threads "${SLURM_CPUS_PER_TASK:-1}" \
    --out "$dir" "${resume[@]}" $CAMPAIGN_ARGS
