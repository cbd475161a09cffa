#include "stages/templates.h"

#include <string>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/mesh.h"
#include "io/formats.h"
#include "io/runrecord.h"
#include "templates/preview.h"
#include "templates/procedural.h"
#include "templates/template_report.h"

namespace gh::stages {

void TemplatesOptions::Check() const {
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(texture_res >= 8 && texture_res <= 4096, "texture_res",
                  "must lie in [8, 4096] texels, got " + std::to_string(texture_res));
  GH_CHECK_OPTION(preview_res >= 32 && preview_res <= 2048, "preview_res",
                  "must lie in [32, 2048] pixels, got " + std::to_string(preview_res));
}

void Templates::Run(const TemplatesOptions& options) {
  options.Check();
  LogHeading("Templates");
  Timer timer;
  const fs::path out(options.out);
  RequireWritableDir(out, "out");  // an impossible --out is exit 2, before the work
  fs::create_directories(out);
  RemoveStaleTemps(out);  // a killed run's temporary files

  Progress progress("templates", 2);
  LogInfo("building the face template (implicit head, isotropic remeshing, ARAP UVs)");
  TriMesh face = templates::MakeFaceTemplate();
  progress.Step();
  LogInfo("building the hair template");
  TriMesh hair = templates::MakeHairTemplate();
  progress.Step();
  progress.Finish();

  Json manifest = io::MakeManifest(io::kTemplatesFormat);
  manifest["units"] =
      "EG3D world units (+y up, face toward +z); 1 mm = " + std::to_string(kWorldUnitsPerMm);
  manifest["texel_rule"] = "texel (r,c) at uv ((c+0.5)/T, (r+0.5)/T); kept when coverage > 0.99";
  manifest["uv_layout"] =
      "face: one ARAP chart cut up the back midline from the neck rim to the crown, computed on a "
      "copy whose front is inflated radially so the face front gets more texels "
      "(front_texel_density_ratio); hair: one ARAP chart (a disc, no cut); v points up "
      "(chin -> brow; curtain -> hairline)";
  for (const auto& [name, mesh] : {std::pair<std::string, const TriMesh*>{"face", &face},
                                   std::pair<std::string, const TriMesh*>{"hair", &hair}}) {
    const std::string file = name + ".obj";
    const Json entry = templates::DescribeTemplate(name, file, *mesh, options.texture_res);
    WriteMesh((out / file).string(), *mesh);
    manifest[name] = entry;
    const Json& area = entry["area_distortion"];
    LogInfo(
        "%s: %d vertices, %d faces, UV coverage %.3f of %dx%d, area distortion p5 %.2f "
        "p50 %.2f p95 %.2f",
        name.c_str(), mesh->NumVertices(), mesh->NumFaces(), entry["uv_coverage"].get<double>(),
        options.texture_res, options.texture_res, area["p5"].get<double>(),
        area["p50"].get<double>(), area["p95"].get<double>());
  }
  WriteJsonAtomic(out / "manifest.json", manifest);
  if (options.preview) {
    WriteImage((out / "preview.png").string(),
               templates::RenderTemplatePreview(face, hair, options.preview_res));
  }
  io::WriteRunRecord(out, "make-dataset-templates", Json(options));
  LogInfo("wrote %s in %s", out.string().c_str(), FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh::stages
