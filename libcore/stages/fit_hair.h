#pragma once
// `fit-hair`: deforms the hair template to one subject's capture (geom/fit_hair.h) and writes the
// fitted mesh, <stem>.fit.json (io::kHairFitReportFormat), <stem>.overlay.png and a run record.
#include <string>

#include "base/options.h"
#include "geom/fit_hair.h"

namespace gh::stages {

// struct FitHairOptions (fields, VisitOptions, Check()) and struct FitHair (Run()), from the rows
// of stages/fit_hair.def.
#define GH_STAGE_FILE "stages/fit_hair.def"
#include "base/stage.h"

}  // namespace gh::stages
