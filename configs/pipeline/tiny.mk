# Pipeline sizes of the `tiny` profile: a smoke test of every stage in a few minutes (the CTest
# end-to-end test runs it). Its model learns nothing worth looking at; use `quick` for that.
TEMPLATE_TEXTURE_RES := 64
TEMPLATE_PREVIEW_RES := 96
CAPTURE_SUBJECTS := 3
CAPTURE_CAMERAS := 16
CAPTURE_RES := 64
FIT_ITERATIONS := 30
PCA_COMPONENTS := 32
TEACHER_SUBJECTS := 12
TEACHER_VIEWS := 2
TEACHER_RES := 32
TEACHER_SHARDS := 2
TRAIN_PROFILE := tiny
CAPTURE_SEED := 1000
TEACHER_SEED := 0
FIT_RENDER_SIZE := 64
RENDER_SEEDS := 0-1
RENDER_RES := 64
TURNTABLE_FRAMES := 4
EVAL_SAMPLES := 8
# Slurm (configs/pipeline/slurm.mk): fits a one-node cluster of 2 CPUs; train runs 2 ranks.
SLURM_TASKS_train := 2
SLURM_MEM_train := 3000
SLURM_TIME_train := 00:15:00
SLURM_SIGNAL_train := USR1@30
