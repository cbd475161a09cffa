#!/usr/bin/env bash
#SBATCH --job-name=3dgh-fit-hair
#SBATCH --cpus-per-task=1
#SBATCH --time=01:00:00
# One hair fit per array task (one subject, one core):
#   sbatch --array=0-$((CAPTURE_SUBJECTS-1)) fits.sbatch
source "$(dirname "$0")/env.sh"
subject=$(printf '%03d' "${SLURM_ARRAY_TASK_ID:?run as an array job}")
mkdir -p "$FITS_DIR"
"$TOOLS/fit-hair" --capture "$CAPTURES/subject_$subject" --template "$TEMPLATES/hair.obj" \
  --out "$FITS_DIR/subject_$subject.ply" --iterations "$FIT_ITERATIONS" \
  --render-size "$FIT_RENDER_SIZE" --threads "${SLURM_CPUS_PER_TASK:-1}"
