#!/bin/bash
# scenegen: one @WHAT@ per SLURM array task. Written by `scenegen submit` (shards) or
# `scenegen models ingest --backend slurm` (catalog chunks) from the template
# render_jobs/slurm_array.sbatch (its at-sign fields are filled in).
#SBATCH --job-name=@JOB_NAME@
#SBATCH --array=@ARRAY@
#SBATCH --cpus-per-task=@CPUS@
#SBATCH --time=@TIME@
#SBATCH --output=@LOGS@/@LOG_NAME@-%A_%a.out
@EXTRA_SBATCH@
set -euo pipefail
# a task's threads (Cycles', the readers') are its CPUs, no more (several tasks share a
# node); with --gpus-per-task it renders on the task's own GPUs (CUDA_VISIBLE_DEVICES)
export SCENEGEN_THREADS="${SLURM_CPUS_PER_TASK:-@CPUS@}"
export OMP_NUM_THREADS="$SCENEGEN_THREADS"
@EXPORTS@
# the task's index is SLURM_ARRAY_TASK_ID; one already complete is skipped
exec @SCENEGEN@ @ARGS@
