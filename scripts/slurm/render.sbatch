#!/usr/bin/env bash
#SBATCH --job-name=3dgh-render
#SBATCH --cpus-per-task=4
#SBATCH --time=04:00:00
# Renders, hair swaps and evaluation of the trained generator.
source "$(dirname "$0")/env.sh"
"$TOOLS/render" --network "$RUN" --seeds "$RENDER_SEEDS" --out "$RENDER" --res "$RENDER_RES" \
  --turntable "$TURNTABLE_FRAMES" --ply --mesh --threads "${SLURM_CPUS_PER_TASK:-2}"
"$TOOLS/swap" --network "$RUN" --face-seed "$SWAP_FACE_SEED" --hair-seed "$SWAP_HAIR_SEED" --cfg 0,0.5,1 --out "$SWAP" \
  --res "$RENDER_RES" --interpolate hair --threads "${SLURM_CPUS_PER_TASK:-2}"
"$TOOLS/render" --network "$RUN" --seeds 0 --yaws 0 --out "$OUT/eval" --no-normals \
  --metrics fid,fid_swap,fidelity,id --data "$DATASET" --num-samples "$EVAL_SAMPLES" \
  --metric-res "$TEACHER_RES" ${FEATURE_NET:+--feature-net "$FEATURE_NET"} \
  ${ID_NET:+--id-net "$ID_NET"} --threads "${SLURM_CPUS_PER_TASK:-2}"
