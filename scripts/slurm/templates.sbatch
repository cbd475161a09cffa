#!/usr/bin/env bash
#SBATCH --job-name=3dgh-templates
#SBATCH --cpus-per-task=2
#SBATCH --time=00:30:00
# Procedural face and hair templates (one job).
source "$(dirname "$0")/env.sh"
"$TOOLS/make-dataset" templates --out "$TEMPLATES" --texture-res "$TEMPLATE_TEXTURE_RES"
