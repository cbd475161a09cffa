#!/usr/bin/env bash
#SBATCH --job-name=3dgh-teacher
#SBATCH --cpus-per-task=2
#SBATCH --time=04:00:00
# The teacher's training set, one array task per shard: sbatch --array=0-$((TEACHER_SHARDS-1))
source "$(dirname "$0")/env.sh"
i="${SLURM_ARRAY_TASK_ID:?run as an array job}"
rm -rf "$SHARDS_DIR/shard_$i"
"$TOOLS/make-dataset" teacher --out "$SHARDS_DIR/shard_$i" --subjects "$TEACHER_SUBJECTS" \
  --views "$TEACHER_VIEWS" --res "$TEACHER_RES" --seed "$TEACHER_SEED" \
  --shard "$i/$TEACHER_SHARDS" --no-preview
