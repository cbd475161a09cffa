#!/usr/bin/env bash
#SBATCH --job-name=3dgh-train
#SBATCH --nodes=1
#SBATCH --ntasks-per-node=2
#SBATCH --cpus-per-task=8
#SBATCH --time=48:00:00
#SBATCH --requeue
# Data-parallel training: one process per task; `train` reads SLURM_PROCID, SLURM_NTASKS and
# MASTER_ADDR / MASTER_PORT (set here) to join one process group (Gloo on CPU, NCCL with CUDA).
# A requeued or resubmitted job continues from the newest snapshot (--resume).
source "$(dirname "$0")/env.sh"
export MASTER_ADDR="$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)"
export MASTER_PORT="${MASTER_PORT:-29500}"
resume=()
compgen -G "$RUN/network-snapshot-*.pt" >/dev/null && resume=(--resume)
srun "$TOOLS/train" --data "$DATASET" --templates "$TEMPLATES" --pca "$PCA" --out "$RUN" \
  --profile "$TRAIN_PROFILE" --threads "${SLURM_CPUS_PER_TASK:-2}" "${resume[@]}"
