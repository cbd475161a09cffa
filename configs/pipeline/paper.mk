# Pipeline sizes of the `paper` profile (3DGH, TOG 2025): 283 hair fits, 512x512 teacher images.
# Meant for a farm and a GPU machine; see scripts/slurm/.
TEMPLATE_TEXTURE_RES := 256
CAPTURE_SUBJECTS := 283
CAPTURE_CAMERAS := 40
CAPTURE_RES := 512
FIT_ITERATIONS := 500
PCA_COMPONENTS := 32
TEACHER_SUBJECTS := 50000
TEACHER_VIEWS := 10
TEACHER_RES := 512
TEACHER_SHARDS := 64
TRAIN_PROFILE := paper
