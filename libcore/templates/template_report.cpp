#include "templates/template_report.h"

#include <vector>

#include "base/error.h"
#include "templates/texel_map.h"
#include "templates/uv_layout.h"

namespace gh::templates {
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

Json DescribeMesh(const std::string& file, const TriMesh& mesh, const UvDistortion& uv,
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

Json DescribeTemplate(const std::string& name, const std::string& file, const TriMesh& mesh,
                      int texture_res) {
  const UvDistortion uv = MeasureUvDistortion(mesh);
  CheckTemplate(name, mesh, uv);
  Json j = DescribeMesh(file, mesh, uv, BuildTexelMap(mesh, texture_res));
  if (name == "face") {
    // The face proper (forehead to chin, in front of the ears) gets more texels by design.
    std::vector<bool> front(mesh.NumFaces());
    for (int f = 0; f < mesh.NumFaces(); ++f) {
      Eigen::Vector3d c =
          (mesh.vertices.row(mesh.faces(f, 0)) + mesh.vertices.row(mesh.faces(f, 1)) +
           mesh.vertices.row(mesh.faces(f, 2)))
              .transpose() /
          3.0;
      front[f] = c.z() > 0.12 && c.y() > -0.27 && c.y() < 0.15;
    }
    j["front_texel_density_ratio"] = RegionDensityRatio(mesh, front);
    j["front_region"] = "face centroids with z > 0.12 and -0.27 < y < 0.15";
  }
  return j;
}

}  // namespace gh::templates
