# Pipeline sizes of the `quick` profile: the whole pipeline in under 20 minutes on 2 cores.
# Many subjects with few views each: the student must learn what the latent decides (hair colour,
# length, skin), which 256 subjects of 8 views taught it no better than the per-camera mean image.
TEMPLATE_TEXTURE_RES := 256
CAPTURE_SUBJECTS := 8
CAPTURE_CAMERAS := 16
CAPTURE_RES := 128
FIT_ITERATIONS := 200
PCA_COMPONENTS := 32
TEACHER_SUBJECTS := 1024
TEACHER_VIEWS := 2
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
