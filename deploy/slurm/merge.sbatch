#!/usr/bin/env bash
#SBATCH --job-name=cayley-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
# Joins the shard directories written by campaign.sbatch (CAMPAIGN_OUT/shard-0 … shard-(N-1)).
set -euo pipefail
dirs=()
for ((k = 0; k < CAMPAIGN_SHARDS; k++)); do dirs+=("$CAMPAIGN_OUT/shard-$k"); done
"$CAYLEY" merge "${dirs[@]}" --out "$CAMPAIGN_OUT/merged"
