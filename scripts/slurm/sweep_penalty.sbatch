#!/bin/bash
#SBATCH --job-name=facl-sweep
#SBATCH --array=0-5                 # N tasks, N ≤ the number of chunks the plan prints
#SBATCH --cpus-per-task=16
#SBATCH --mem=8G
#SBATCH --time=02:00:00
#SBATCH --requeue
#SBATCH --output=logs/%x-%A_%a.out
set -euo pipefail

# Arguments after the script's name go to facl sweep (`sbatch sweep_penalty.sbatch --trials 8`).
facl sweep configs/sweep_penalty.toml "$@" --threads "${SLURM_CPUS_PER_TASK}" \
  --out runs/sweep_penalty/shard-${SLURM_ARRAY_TASK_ID} \
  --shard ${SLURM_ARRAY_TASK_ID}/${SLURM_ARRAY_TASK_COUNT} \
  --checkpoint-every 15m --resume
