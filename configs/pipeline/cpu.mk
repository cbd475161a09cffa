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
