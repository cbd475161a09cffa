#pragma once
// `make-dataset templates`: the procedural face and hair template meshes with UV layouts.
// Writes face.obj, hair.obj, manifest.json (io::kTemplatesFormat) and preview.png.
#include <string>

#include "base/options.h"

namespace gh::stages {

#define GH_TEMPLATES_OPTIONS(X)                                                    \
  X(std::string, out, "out/templates", "",                                         \
    "output folder: face.obj, hair.obj, manifest.json, preview.png")               \
  X(int, texture_res, 256, "texels", "texels per side used to report UV coverage") \
  X(int, preview_res, 384, "px", "pixels per side of each preview view")           \
  X(bool, preview, true, "", "write preview.png")

GH_OPTIONS_STRUCT(TemplatesOptions, GH_TEMPLATES_OPTIONS);

struct Templates {
  GH_STAGE(TemplatesOptions, "templates", "procedural face and hair template meshes");
  static void Run(const Options& options);
};

}  // namespace gh::stages
