#!/usr/bin/env bash
# The merge after a sweep's job array (submit it with --dependency=afterok:ARRAY_JOB):
#
#   sbatch --dependency=afterok:1234 tools/slurm/merge.sbatch ROOT N OUT
#
# checks that ROOT/shard-1-of-N .. ROOT/shard-N-of-N are one whole sweep and writes its
# results.csv, results.md and figures into OUT, byte for byte the one-machine sweep's. It
# prints the study's CPU time and its longest shard, to size the next allocation.
#SBATCH --job-name=xpdcs-merge
#SBATCH --cpus-per-task=1
#SBATCH --output=%x-%j.out
set -euo pipefail
root=${1:?usage: merge.sbatch ROOT N OUT}
n=${2:?usage: merge.sbatch ROOT N OUT}
out=${3:?usage: merge.sbatch ROOT N OUT}
xpdcs=${XPDCS:-xpdcs}
shards=()
for k in $(seq 1 "$n"); do shards+=("$root/shard-$k-of-$n"); done
exec "$xpdcs" sweep merge "${shards[@]}" --out "$out"
