#pragma once
// `make-dataset teacher`: the GAN's training set in the EG3D layout (io/dataset.h), rendered by
// the procedural teacher, optionally one shard of it. The folder is built beside `out` and swapped
// in at the end (io/staging_dir.h).
#include <cstdint>
#include <string>

#include "base/options.h"

namespace gh::stages {

#define GH_TEACHER_OPTIONS(X)                                                                 \
  X(std::string, out, "out/dataset", "", "output folder")                                     \
  X(int, subjects, 100, "", "subjects in the whole data set (subject i uses seed + i)")       \
  X(int, views, 8, "", "camera poses per subject (360-degree sampler)")                       \
  X(int, res, 512, "px", "image width and height")                                            \
  X(uint32_t, seed, 0, "", "seed of subject 0 (its latent and its poses)")                    \
  X(std::string, shard, "", "", "I/N: render only shard I of N (contiguous subject ranges)")  \
  X(double, pitch_mean_deg, 0.0, "deg", "mean camera pitch (positive looks from below)")      \
  X(double, pitch_std_deg, 10.0, "deg", "std of the normal pitch distribution")               \
  X(double, pitch_max_deg, 30.0, "deg", "|pitch| bound")                                      \
  X(bool, pitch_uniform, false, "", "uniform pitch in [-max, max] instead of the normal")     \
  X(bool, antialias, true, "", "supersample pixels at material and depth edges")              \
  X(bool, preview, true, "", "write preview.png (rows = subjects, yaw 0..180, segmentation)") \
  X(int, preview_subjects, 6, "", "rows of the preview")

GH_OPTIONS_STRUCT(TeacherOptions, GH_TEACHER_OPTIONS);

struct Teacher {
  GH_STAGE(TeacherOptions, "teacher", "the GAN's training set (EG3D layout)");
  static void Run(const Options& options);
};

}  // namespace gh::stages
