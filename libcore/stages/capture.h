#pragma once
// `make-dataset capture`: synthetic studio captures for fit-hair, rendered by the procedural
// teacher. Per subject a folder (io/capture.h: cameras.krt of a capture dome, seg/<camera>.png,
// head.obj, manifest.json); the folder's manifest.json lists every subject; preview.png, a contact
// sheet. Resumable: complete subjects are kept.
#include <cstdint>
#include <string>

#include "base/options.h"

namespace gh::stages {

// struct CaptureOptions (fields, VisitOptions, Check()) and struct Capture (Run()), from the rows
// of stages/capture.def.
#define GH_STAGE_FILE "stages/capture.def"
#include "base/stage.h"

}  // namespace gh::stages
