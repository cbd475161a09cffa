#pragma once
// `make-dataset templates`: the procedural face and hair template meshes with UV layouts.
// Writes face.obj, hair.obj, manifest.json (io::kTemplatesFormat) and preview.png.
#include <string>

#include "base/options.h"

namespace gh::stages {

// struct TemplatesOptions (fields, VisitOptions, Check()) and struct Templates (Run()), from the
// rows of stages/templates.def.
#define GH_STAGE_FILE "stages/templates.def"
#include "base/stage.h"

}  // namespace gh::stages
