#!/bin/bash
#SBATCH --job-name=underwater-nav-paper
#SBATCH --array=1-70
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=2-00:00:00
#SBATCH --output=logs/%A_%a.out
set -euo pipefail
cd "$SLURM_SUBMIT_DIR"
cargo xtask reproduce --config configs/paper.toml \
    --shard "${SLURM_ARRAY_TASK_ID}/70" --threads 1 --quiet
