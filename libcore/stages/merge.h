#pragma once
// `make-dataset merge`: joins the shards of one teacher run into the data set a single run
// writes (io/merge.h).
#include <string>
#include <vector>

#include "base/options.h"

namespace gh::stages {

// struct MergeOptions (fields, VisitOptions, Check()) and struct Merge (Run()), from the rows of
// stages/merge.def.
#define GH_STAGE_FILE "stages/merge.def"
#include "base/stage.h"

}  // namespace gh::stages
