#!/bin/bash
# scenegen: one shard per SLURM array task. Written by `scenegen submit --backend slurm` from
# the template render_jobs/slurm_array.sbatch (its at-sign fields are filled in).
#SBATCH --job-name=@JOB_NAME@
#SBATCH --array=@ARRAY@
#SBATCH --cpus-per-task=@CPUS@
#SBATCH --time=@TIME@
#SBATCH --output=@LOGS@/slurm-%A_%a.out
@EXTRA_SBATCH@
set -euo pipefail
# Cycles' threads are the task's CPUs, no more (several tasks share a node); with
# submit --gpus-per-task it renders on the task's own GPUs (CUDA_VISIBLE_DEVICES)
export SCENEGEN_THREADS="${SLURM_CPUS_PER_TASK:-@CPUS@}"
export OMP_NUM_THREADS="$SCENEGEN_THREADS"
# the plan this job was submitted for: a task finding OUT re-planned since builds nothing
export SCENEGEN_PLAN_CONFIG=@CONFIG_HASH@
# the task's shard comes from SLURM_ARRAY_TASK_ID; a shard already complete is skipped
exec @SCENEGEN@ run-shard @OUT@
