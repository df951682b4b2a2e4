#!/usr/bin/env bash
# One shard of a needle-twin study per array task (deploy/README.md):
#   sbatch --array=1-N deploy/slurm/study.sbatch STUDY.toml OUT_DIR
# Task I of N runs `sweep --shard I/N`; deploy/slurm/submit.sh adds the merge.
#SBATCH --job-name=needle-twin-shard
#SBATCH --cpus-per-task=2
#SBATCH --output=needle-twin-shard-%A_%a.log
#SBATCH --open-mode=append
# Preempted or failed on its node, a task goes back to the queue and runs
# again: each finished point is in the shard's journal (OUT_DIR/
# STEM.shard-I-of-N.journal/), so the rerun computes only the points the
# killed run had not finished, and writes the same bytes. A preempted task
# gets SIGTERM (then SIGKILL after the cluster's KillWait), a task at its
# time limit SIGTERM 60 s before it (--signal); either way the point in
# progress is dropped, never half-written.
#SBATCH --requeue
#SBATCH --signal=B:TERM@60
set -euo pipefail
study=${1:?usage: sbatch --array=1-N study.sbatch STUDY.toml OUT_DIR}
out=${2:?usage: sbatch --array=1-N study.sbatch STUDY.toml OUT_DIR}
bin=${NEEDLE_TWIN:-needle-twin}
# rayon uses the CPUs Slurm gave the task, not the node's.
export RAYON_NUM_THREADS=${SLURM_CPUS_PER_TASK:-1}
# N is the array's size, or SHARDS when one task is submitted again alone
# (deploy/README.md, "Preemption and resuming").
n=${SHARDS:-${SLURM_ARRAY_TASK_COUNT}}
exec "$bin" sweep "$study" --shard "${SLURM_ARRAY_TASK_ID}/${n}" --out "$out"
