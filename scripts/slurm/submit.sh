#!/usr/bin/env bash
# Submits the whole pipeline to Slurm with its dependencies:
#   templates, captures (array) -> fits (array) -> pca ; teacher shards (array) -> merge
#   -> train (multi-process) -> render / swap / evaluate
# Usage: PROFILE=cpu OUT=/scratch/3dgh scripts/slurm/submit.sh [extra sbatch options]
# Build first (make -f Makefile.pipeline build) on a node with the same OS.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
source "$here/env.sh"
sb() { sbatch --parsable --export=ALL "$@"; }
capture_shards=$(( CAPTURE_SUBJECTS < 16 ? CAPTURE_SUBJECTS : 16 ))
templates=$(sb "$@" "$here/templates.sbatch")
captures=$(sb "$@" --array=0-$((capture_shards - 1)) "$here/captures.sbatch")
fits=$(sb "$@" --dependency=afterok:$templates:$captures --array=0-$((CAPTURE_SUBJECTS - 1)) \
  "$here/fits.sbatch")
pca=$(sb "$@" --dependency=afterok:$fits "$here/pca.sbatch")
teacher=$(sb "$@" --array=0-$((TEACHER_SHARDS - 1)) "$here/teacher.sbatch")
merge=$(sb "$@" --dependency=afterok:$teacher "$here/merge.sbatch")
train=$(sb "$@" --dependency=afterok:$pca:$merge "$here/train.sbatch")
render=$(sb "$@" --dependency=afterok:$train "$here/render.sbatch")
echo "submitted: templates $templates, captures $captures, fits $fits, pca $pca,"
echo "           teacher $teacher, merge $merge, train $train, render $render"
