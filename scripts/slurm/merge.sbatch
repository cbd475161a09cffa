#!/usr/bin/env bash
#SBATCH --job-name=3dgh-merge
#SBATCH --cpus-per-task=1
#SBATCH --time=00:30:00
# Joins the teacher shards (checks they are disjoint, complete and agree) into one data set.
source "$(dirname "$0")/env.sh"
rm -rf "$DATASET"
"$TOOLS/make-dataset" merge --inputs "$SHARDS_DIR"/shard_* --out "$DATASET"
