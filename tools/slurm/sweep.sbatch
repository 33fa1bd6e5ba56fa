#!/usr/bin/env bash
# One task of a sweep's job array: shard (task id + 1) of the array's task count.
#
#   sbatch --array=0-3 --cpus-per-task=8 tools/slurm/sweep.sbatch CONFIG ROOT
#
# writes ROOT/shard-K-of-N. Each shard runs its cells on the task's SLURM_CPUS_PER_TASK
# cores (xpdcs reads it), and --resume makes a requeued or preempted task run only the
# cells its earlier attempt did not finish. tools/slurm/submit adds the merge job.
#SBATCH --job-name=xpdcs-shard
#SBATCH --requeue
#SBATCH --output=%x-%A_%a.out
set -euo pipefail
config=${1:?usage: sweep.sbatch CONFIG ROOT}
root=${2:?usage: sweep.sbatch CONFIG ROOT}
xpdcs=${XPDCS:-xpdcs}
k=$((SLURM_ARRAY_TASK_ID + 1))
n=$SLURM_ARRAY_TASK_COUNT
exec "$xpdcs" sweep "$config" --shard "$k/$n" --out "$root/shard-$k-of-$n" --resume
