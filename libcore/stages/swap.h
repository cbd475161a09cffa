#pragma once
// `swap`: hairstyle transfer with a trained generator: w_hair of one seed with w_face of another,
// at one or more CFG factors, optionally a latent interpolation strip; one folder per pair.
#include <string>

#include "base/options.h"
#include "stages/view_options.h"

namespace gh::stages {

// struct SwapOptions (fields, VisitOptions, Check()) and struct Swap (Run()), from the rows of
// stages/swap.def.
#define GH_STAGE_FILE "stages/swap.def"
#include "base/stage.h"

}  // namespace gh::stages
