#!/usr/bin/env bash
#SBATCH --job-name=3dgh-build-pca
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
# PCA blend shapes over every fit (one job, after all fits).
source "$(dirname "$0")/env.sh"
"$TOOLS/build-pca" --fits "$FITS_DIR" --template "$TEMPLATES/hair.obj" --out "$PCA" \
  --components "$PCA_COMPONENTS"
