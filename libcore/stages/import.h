#pragma once
// `make-dataset import`: validates renders made elsewhere (e.g. PanoHead with known seeds) and
// converts them into our data set layout (io/import.h).
#include <string>

#include "base/options.h"

namespace gh::stages {

#define GH_IMPORT_OPTIONS(X)                                                                   \
  X(std::string, images, "", "", "folder the names in dataset.json are relative to")           \
  X(std::string, labels, "", "", "EG3D dataset.json with the camera labels")                   \
  X(std::string, masks, "", "", "folder of masks (same names, 8-bit, 255 = head); optional")   \
  X(std::string, segs, "", "", "folder of 0/1/2 segmentations (same names); optional")         \
  X(std::string, latents, "", "", ".npy with N x 512 latents; or --seeds")                     \
  X(std::string, seeds, "", "", "seed list such as 0-99,120 (latents from numpy RandomState)") \
  X(std::string, out, "", "", "output folder (must not exist)")

GH_OPTIONS_STRUCT(ImportOptions, GH_IMPORT_OPTIONS);

struct Import {
  GH_STAGE(ImportOptions, "import", "validate and convert renders made elsewhere");
  static void Run(const Options& options);
};

}  // namespace gh::stages
