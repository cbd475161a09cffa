#pragma once
// `render`: multi-view and 360-degree renders of a trained generator's heads (RGB, alpha,
// segmentation, depth, hair-mesh normals), a contact sheet, .ply / OBJ exports, the viewer page,
// and the evaluation metrics (eval/run_metrics.h).
#include <string>

#include "base/options.h"
#include "eval/run_metrics.h"
#include "stages/view_options.h"

namespace gh::stages {

// struct RenderOptions (fields, VisitOptions, Check()) and struct Render (Run()), from the rows of
// stages/render.def.
#define GH_STAGE_FILE "stages/render.def"
#include "base/stage.h"

}  // namespace gh::stages
