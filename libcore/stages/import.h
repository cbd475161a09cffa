#pragma once
// `make-dataset import`: validates renders made elsewhere (e.g. PanoHead with known seeds) and
// converts them into our data set layout (io/import.h).
#include <string>

#include "base/options.h"

namespace gh::stages {

// struct ImportOptions (fields, VisitOptions, Check()) and struct Import (Run()), from the rows of
// stages/import.def.
#define GH_STAGE_FILE "stages/import.def"
#include "base/stage.h"

}  // namespace gh::stages
