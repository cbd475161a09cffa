# Pipeline sizes of the `quick` profile: the whole pipeline in under 20 minutes on 2 cores.
# Many subjects, one view each: the student must learn what the latent decides (hair colour and
# length, skin). Held-out PSNR after the quick training (baseline: per-camera mean image, 13.81 dB):
# 2048 subjects x 1 view 14.81 dB, 1024 x 2 14.33 dB (the same 2048 images in all).
TEMPLATE_TEXTURE_RES := 256
CAPTURE_SUBJECTS := 8
CAPTURE_CAMERAS := 16
CAPTURE_RES := 128
FIT_ITERATIONS := 200
PCA_COMPONENTS := 32
TEACHER_SUBJECTS := 2048
TEACHER_VIEWS := 1
TEACHER_RES := 64
TEACHER_SHARDS := 2
TRAIN_PROFILE := quick
CAPTURE_SEED := 1000
TEACHER_SEED := 0
FIT_RENDER_SIZE := 96
RENDER_SEEDS := 0-3
RENDER_RES := 128
TURNTABLE_FRAMES := 24
EVAL_SAMPLES := 128
# Slurm (configs/pipeline/slurm.mk): per-stage requests for a small cluster.
SLURM_CPUS_templates := 2
SLURM_CPUS_captures := 2
SLURM_CPUS_teacher := 2
SLURM_CPUS_pca := 2
SLURM_CPUS_train := 2
SLURM_MEM_train := 4000
SLURM_TIME_train := 02:00:00
SLURM_CPUS_render := 2
SLURM_CPUS_swap := 2
SLURM_CPUS_evaluate := 2
