# Pipeline sizes of the `cpu` profile: the best this 2-core machine reaches in a few hours.
# Fits at the quick settings (200 iterations at 96 px; 300 at 128 px took 1m35s per fit: 51 min);
# one view per teacher subject, as the quick profile measured better than several.
TEMPLATE_TEXTURE_RES := 256
CAPTURE_SUBJECTS := 32
CAPTURE_CAMERAS := 24
CAPTURE_RES := 128
FIT_ITERATIONS := 200
PCA_COMPONENTS := 32
TEACHER_SUBJECTS := 8192
TEACHER_VIEWS := 1
TEACHER_RES := 128
TEACHER_SHARDS := 8
TRAIN_PROFILE := cpu
CAPTURE_SEED := 1000
TEACHER_SEED := 0
FIT_RENDER_SIZE := 96
RENDER_SEEDS := 0-7
RENDER_RES := 256
TURNTABLE_FRAMES := 72
EVAL_SAMPLES := 1000
# Slurm (configs/pipeline/slurm.mk): train as 2 ranks of 8 CPUs (batch 4 splits into 2 x 2).
SLURM_CPUS_templates := 2
SLURM_CPUS_captures := 2
SLURM_CPUS_teacher := 2
SLURM_TIME_teacher := 04:00:00
SLURM_CPUS_pca := 2
SLURM_CPUS_train := 8
SLURM_TASKS_train := 2
SLURM_MEM_train := 16000
SLURM_TIME_train := 12:00:00
SLURM_CPUS_render := 4
SLURM_CPUS_swap := 4
SLURM_CPUS_evaluate := 4
SLURM_MEM_evaluate := 8000
SLURM_TIME_evaluate := 04:00:00
