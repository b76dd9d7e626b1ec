#!/bin/bash
#SBATCH --job-name=facl-run
#SBATCH --cpus-per-task=16
#SBATCH --mem=24G                   # facl refuses up front a run that does not fit
#SBATCH --time=04:00:00
#SBATCH --signal=TERM@300           # SIGTERM to the job step 5 minutes before the time limit
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --output=logs/%x-%j.out
set -uo pipefail

# srun makes facl a job step, which --signal reaches (the batch shell is not signalled).
srun facl run configs/pursuit_1v3.toml --trials 1024 --out runs/pursuit_1v3_big \
  --threads "${SLURM_CPUS_PER_TASK}" --checkpoint-every 15m --resume
status=$?
if [ "$status" -eq 75 ]; then
  scontrol requeue "${SLURM_JOB_ID}"  # stopped at the time limit: go on in a new allocation
fi
exit "$status"
