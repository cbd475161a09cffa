#pragma once
// `make-dataset capture`: synthetic studio captures for fit-hair, rendered by the procedural
// teacher. Per subject a folder (io/capture.h: cameras.krt of a capture dome, seg/<camera>.png,
// head.obj, manifest.json); the folder's manifest.json lists every subject; preview.png, a contact
// sheet. Resumable: complete subjects are kept.
#include <cstdint>
#include <string>

#include "base/options.h"

namespace gh::stages {

#define GH_CAPTURE_OPTIONS(X)                                                             \
  X(std::string, out, "out/capture", "", "output folder, one sub-folder per subject")     \
  X(int, subjects, 4, "", "number of subjects (subject i uses seed + i)")                 \
  X(int, cameras, 24, "", "cameras in the dome (>= 16): rings around and above the head") \
  X(int, res, 512, "px", "width and height of every camera image")                        \
  X(uint32_t, seed, 1000, "", "seed of subject 0's latent")                               \
  X(double, distance, 2.7, "world units", "camera distance from the head centre")         \
  X(int, head_mesh_res, 112, "cells", "grid cells per side for meshing head.obj")         \
  X(bool, antialias, true, "", "supersample label edges")                                 \
  X(bool, preview, true, "", "write preview.png")                                         \
  X(std::string, shard, "", "", "I/N: capture only shard I of N (contiguous subject ranges)")

GH_OPTIONS_STRUCT(CaptureOptions, GH_CAPTURE_OPTIONS);

struct Capture {
  GH_STAGE(CaptureOptions, "capture", "synthetic multi-view studio captures for fit-hair");
  static void Run(const Options& options);
};

}  // namespace gh::stages
