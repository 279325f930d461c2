#!/usr/bin/env bash
# Submits a sharded campaign and its merge:
#   deploy/slurm/submit.sh SCENARIO.toml SHARDS OUTDIR [extra cayley campaign options]
# e.g. deploy/slurm/submit.sh models/scenarios/spacecraft-dispersed.toml 4 /shared/camp --samples 10000
# Shard K writes OUTDIR/shard-K; the merge writes OUTDIR/merged. CAYLEY (default: cayley on PATH,
# else target/release/cayley) must be reachable from every node.
set -euo pipefail
[ $# -ge 3 ] || { echo "usage: $0 SCENARIO.toml SHARDS OUTDIR [campaign options]" >&2; exit 2; }
scenario=$1 shards=$2 outdir=$3
shift 3
here=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$outdir"
export CAYLEY=${CAYLEY:-$(command -v cayley || echo "$PWD/target/release/cayley")}
array=$(sbatch --parsable --array=0-$((shards - 1)) --output="$outdir/shard-%a.log" \
    --export=ALL,CAMPAIGN_SCENARIO="$scenario",CAMPAIGN_OUT="$outdir",CAMPAIGN_ARGS="$*" \
    "$here/campaign.sbatch")
merge=$(sbatch --parsable --dependency=afterok:"$array" --output="$outdir/merge.log" \
    --export=ALL,CAMPAIGN_OUT="$outdir",CAMPAIGN_SHARDS="$shards" "$here/merge.sbatch")
echo "campaign array job $array, merge job $merge; result in $outdir/merged"
