#pragma once
// `build-pca`: PCA blend shapes of every fitted hair mesh in a folder (geom/pca.h, written as
// io::kHairPcaFormat), with a plot of the cumulative explained variance and a picture of the mean
// and +-2 sigma along the first components.
#include <string>

#include "base/options.h"
#include "geom/pca.h"

namespace gh::stages {

#define GH_BUILD_PCA_OPTIONS(X)                                                            \
  X(std::string, fits, "", "", "folder of fitted meshes (*.ply), one per subject")         \
  X(std::string, out, "", "", "output folder: pca.json, .npy arrays, PNGs, run record")    \
  X(std::string, template_mesh, "", Alias("--template"),                                   \
    "hair template (topology reference and UVs); default: the first fit")                  \
  X(int, components, 32, "", "components K stored (padded with zero variance past N - 1)") \
  X(int, preview_size, 160, "px", "side of each cell of modes.png")                        \
  X(int, preview_components, 4, "", "components shown in modes.png at -2, 0, +2 sd")

GH_OPTIONS_STRUCT(BuildPcaOptions, GH_BUILD_PCA_OPTIONS);

struct BuildPca {
  GH_STAGE(BuildPcaOptions, "build-pca", "Build the hair PCA from a folder of fitted meshes.");
  static geom::HairPca Run(const Options& options);
};

}  // namespace gh::stages
