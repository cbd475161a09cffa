#pragma once
// build-pca: PCA blend shapes of every fitted hair mesh in a folder (geom/pca.h), with a plot of
// the cumulative explained variance and a picture of the mean and +-2 sigma along the first
// components.
#include <nlohmann/json.hpp>
#include <string>

#include "geom/pca.h"

namespace gh {

struct BuildPcaOptions {
  std::string fits;            // folder of fitted meshes (*.ply), one per subject
  std::string out;             // output folder: pca.json + .npy arrays + PNGs + run record
  std::string template_mesh;   // hair template (topology reference, UVs); "" = the first fit
  int components = 32;         // K: components stored (padded with zero variance past N - 1)
  int preview_size = 160;      // pixels, side of each cell in the shape-mode picture
  int preview_components = 4;  // components shown at -2, 0, +2 standard deviations

  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(BuildPcaOptions, fits, out, template_mesh,
                                                components, preview_size, preview_components)

HairPca RunBuildPca(const BuildPcaOptions& options);

}  // namespace gh
