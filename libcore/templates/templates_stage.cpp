#include "templates/templates_stage.h"

#include <string>
#include <vector>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/mesh.h"
#include "base/runrecord.h"
#include "templates/preview.h"
#include "templates/procedural.h"
#include "templates/texel_map.h"
#include "templates/uv_layout.h"

namespace gh {
namespace {

// Throws gh::Error unless the template meets the conventions (one manifold component, a disc, no
// degenerate faces, UVs inside [0,1]^2 without flips or overlaps).
void CheckTemplate(const std::string& name, const TriMesh& mesh, const UvDistortion& uv) {
  MeshTopology topo = AnalyseTopology(mesh);
  auto fail = [&](const std::string& why) { throw Error("template " + name + ": " + why); };
  if (topo.num_components != 1) fail(std::to_string(topo.num_components) + " components");
  if (!topo.IsManifold()) fail("not manifold");
  if (topo.num_degenerate_faces != 0) fail("degenerate faces");
  if (topo.num_boundary_loops != 1 || topo.euler_characteristic != 1) fail("not a disc");
  if (!mesh.HasUvs() || mesh.uvs.minCoeff() < 0.0 || mesh.uvs.maxCoeff() > 1.0)
    fail("UVs outside [0,1]");
  if (uv.num_flipped_faces != 0) fail(std::to_string(uv.num_flipped_faces) + " flipped UV faces");
  long overlaps = CountUvOverlaps(mesh, 1024);
  if (overlaps != 0) fail(std::to_string(overlaps) + " overlapping UV samples");
}

Json Describe(const std::string& file, const TriMesh& mesh, const UvDistortion& uv,
              const TexelMap& texels) {
  Json j;
  j["file"] = file;
  j["num_vertices"] = mesh.NumVertices();
  j["num_faces"] = mesh.NumFaces();
  j["num_uvs"] = static_cast<int>(mesh.uvs.rows());
  j["topology_hash"] = TopologyHash(mesh);
  Eigen::RowVector3d lo = mesh.vertices.colwise().minCoeff(),
                     hi = mesh.vertices.colwise().maxCoeff();
  j["bbox_min"] = {lo.x(), lo.y(), lo.z()};
  j["bbox_max"] = {hi.x(), hi.y(), hi.z()};
  j["texture_res"] = texels.resolution;
  j["covered_texels"] = texels.NumCovered();
  j["uv_coverage"] = static_cast<double>(texels.NumCovered()) /
                     (static_cast<double>(texels.resolution) * texels.resolution);
  j["uv_fill"] = uv.uv_fill;
  j["area_distortion"] = {{"definition",
                           "per face (UV area share) / (3D area share), 3D-area-weighted "
                           "percentiles; 1 = average texel density"},
                          {"p5", uv.area_ratio_p5},
                          {"p50", uv.area_ratio_p50},
                          {"p95", uv.area_ratio_p95},
                          {"p95_over_p5", uv.area_ratio_spread}};
  j["angle_error_mean_deg"] = uv.angle_error_mean_deg;
  return j;
}

}  // namespace

void TemplatesOptions::Check() const {
  GH_CHECK_OPTION(!out.empty(), "out", "must name an output folder");
  GH_CHECK_OPTION(texture_res >= 8 && texture_res <= 4096, "texture_res",
                  "must lie in [8, 4096] texels, got " + std::to_string(texture_res));
  GH_CHECK_OPTION(preview_res >= 32 && preview_res <= 2048, "preview_res",
                  "must lie in [32, 2048] pixels, got " + std::to_string(preview_res));
}

void RunTemplates(const TemplatesOptions& options) {
  options.Check();
  LogHeading("Templates");
  Timer timer;
  const fs::path out(options.out);
  RequireWritableDir(out, "out");  // an impossible --out is exit 2, before the work
  fs::create_directories(out);
  RemoveStaleTemps(out);  // a killed run's temporary files

  Progress progress("templates", 2);
  LogInfo("building the face template (implicit head, isotropic remeshing, ARAP UVs)");
  TriMesh face = MakeFaceTemplate();
  progress.Step();
  LogInfo("building the hair template");
  TriMesh hair = MakeHairTemplate();
  progress.Step();
  progress.Finish();

  Json manifest = MakeManifest("3dgh.templates", 1);
  manifest["units"] =
      "EG3D world units (+y up, face toward +z); 1 mm = " + std::to_string(kWorldUnitsPerMm);
  manifest["texel_rule"] = "texel (r,c) at uv ((c+0.5)/T, (r+0.5)/T); kept when coverage > 0.99";
  manifest["uv_layout"] =
      "face: one ARAP chart cut up the back midline from the neck rim to the crown, computed on a "
      "copy whose front is inflated radially so the face front gets more texels "
      "(front_texel_density_ratio); hair: one ARAP chart (a disc, no cut); v points up "
      "(chin -> brow; curtain -> hairline)";
  struct Item {
    const char* name;
    const char* file;
    const TriMesh* mesh;
  };
  for (const Item& item : {Item{"face", "face.obj", &face}, Item{"hair", "hair.obj", &hair}}) {
    UvDistortion uv = MeasureUvDistortion(*item.mesh);
    CheckTemplate(item.name, *item.mesh, uv);
    TexelMap texels = BuildTexelMap(*item.mesh, options.texture_res);
    WriteMesh((out / item.file).string(), *item.mesh);
    manifest[item.name] = Describe(item.file, *item.mesh, uv, texels);
    if (item.mesh == &face) {
      // The face proper (forehead to chin, in front of the ears) gets more texels by design.
      std::vector<bool> front(face.NumFaces());
      for (int f = 0; f < face.NumFaces(); ++f) {
        Eigen::Vector3d c =
            (face.vertices.row(face.faces(f, 0)) + face.vertices.row(face.faces(f, 1)) +
             face.vertices.row(face.faces(f, 2)))
                .transpose() /
            3.0;
        front[f] = c.z() > 0.12 && c.y() > -0.27 && c.y() < 0.15;
      }
      manifest["face"]["front_texel_density_ratio"] = RegionDensityRatio(face, front);
      manifest["face"]["front_region"] = "face centroids with z > 0.12 and -0.27 < y < 0.15";
    }
    LogInfo(
        "%s: %d vertices, %d faces, UV coverage %.3f of %dx%d, area distortion p5 %.2f "
        "p50 %.2f p95 %.2f",
        item.name, item.mesh->NumVertices(), item.mesh->NumFaces(),
        manifest[item.name]["uv_coverage"].get<double>(), options.texture_res, options.texture_res,
        uv.area_ratio_p5, uv.area_ratio_p50, uv.area_ratio_p95);
  }
  WriteJsonAtomic(out / "manifest.json", manifest);
  if (options.preview) {
    WriteImage((out / "preview.png").string(),
               RenderTemplatePreview(face, hair, options.preview_res));
  }
  WriteRunRecord(out, "make-dataset-templates", Json(options));
  LogInfo("wrote %s in %s", out.string().c_str(), FormatDuration(timer.Seconds()).c_str());
}

}  // namespace gh
