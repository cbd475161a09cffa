#pragma once
// `make-dataset teacher`: the GAN's training set in the EG3D layout (io/dataset.h), rendered by
// the procedural teacher, optionally one shard of it. The folder is built beside `out` and swapped
// in at the end (io/staging_dir.h).
#include <cstdint>
#include <string>

#include "base/options.h"

namespace gh::stages {

// struct TeacherOptions (fields, VisitOptions, Check()) and struct Teacher (Run()), from the rows
// of stages/teacher.def.
#define GH_STAGE_FILE "stages/teacher.def"
#include "base/stage.h"

}  // namespace gh::stages
