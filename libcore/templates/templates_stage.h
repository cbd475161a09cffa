#pragma once
// `make-dataset templates`: the procedural face and hair template meshes with UV layouts.
#include <nlohmann/json.hpp>
#include <string>

namespace gh {

struct TemplatesOptions {
  std::string out =
      "out/templates";    // output folder: face.obj, hair.obj, manifest.json, preview.png
  int texture_res = 256;  // texels per side used to report UV coverage
  int preview_res = 384;  // pixels per side of each preview view
  bool preview = true;    // write preview.png
  void Check() const;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(TemplatesOptions, out, texture_res, preview_res,
                                                preview)

void RunTemplates(const TemplatesOptions& options);

}  // namespace gh
