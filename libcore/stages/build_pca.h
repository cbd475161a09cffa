#pragma once
// `build-pca`: PCA blend shapes of every fitted hair mesh in a folder (geom/pca.h, written as
// io::kHairPcaFormat), with a plot of the cumulative explained variance and a picture of the mean
// and +-2 sigma along the first components.
#include <string>

#include "base/options.h"
#include "geom/pca.h"

namespace gh::stages {

// struct BuildPcaOptions (fields, VisitOptions, Check()) and struct BuildPca (Run()), from the rows
// of stages/build_pca.def.
#define GH_STAGE_FILE "stages/build_pca.def"
#include "base/stage.h"

}  // namespace gh::stages
