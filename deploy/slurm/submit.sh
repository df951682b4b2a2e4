#!/usr/bin/env bash
# Submits a study as a Slurm job array of N shards and a merge that runs
# once every shard succeeded:
#   deploy/slurm/submit.sh STUDY.toml N OUT_DIR
# The merged tables are OUT_DIR/merged/<study>.targets.parquet and .points.parquet.
set -euo pipefail
study=${1:?usage: submit.sh STUDY.toml N OUT_DIR}
n=${2:?usage: submit.sh STUDY.toml N OUT_DIR}
out=${3:?usage: submit.sh STUDY.toml N OUT_DIR}
here=$(cd "$(dirname "$0")" && pwd)
bin=${NEEDLE_TWIN:-needle-twin}
stem=$(basename "$study" .toml)
array=$(sbatch --parsable --array="1-$n" --export=ALL "$here/study.sbatch" "$study" "$out")
shards=()
for i in $(seq 1 "$n"); do shards+=("$out/$stem.shard-$i-of-$n.targets.parquet"); done
merge=$(sbatch --parsable --dependency="afterok:$array" --job-name=needle-twin-merge \
  --output="needle-twin-merge-%j.log" --wrap="$bin merge ${shards[*]} --out $out/merged")
echo "shards: job $array (array 1-$n); merge: job $merge"
