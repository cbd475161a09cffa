#!/usr/bin/env bash
#SBATCH --job-name=3dgh-captures
#SBATCH --cpus-per-task=2
#SBATCH --time=02:00:00
# Synthetic studio captures, one array task per shard of subjects:
#   sbatch --array=0-15 captures.sbatch      (16 shards; subject folders do not depend on the split)
source "$(dirname "$0")/env.sh"
"$TOOLS/make-dataset" capture --out "$CAPTURES" --subjects "$CAPTURE_SUBJECTS" \
  --cameras "$CAPTURE_CAMERAS" --res "$CAPTURE_RES" --seed "$CAPTURE_SEED" \
  --shard "${SLURM_ARRAY_TASK_ID:-0}/${SLURM_ARRAY_TASK_COUNT:-1}" --no-preview
