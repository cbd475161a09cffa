#include "templates/uv_layout.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "base/error.h"
#include "templates/triangle_scan.h"

namespace gh::templates {
namespace {

double SignedArea2d(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c) {
  return 0.5 * Cross2(a, b, c);
}

Eigen::Vector2d CornerUv(const TriMesh& mesh, int f, int k) {
  return mesh.uvs.row(mesh.face_uvs(f, k)).transpose();
}

// The UV of the first corner that uses vertex v.
Eigen::Vector2d VertexUv(const TriMesh& mesh, int v) {
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      if (mesh.faces(f, k) == v) return CornerUv(mesh, f, k);
    }
  }
  throw Error("FitUvsIntoUnitSquare: vertex " + std::to_string(v) + " is in no face");
}

// Area-weighted percentile of `values` (weights sum to anything positive).
double WeightedPercentile(std::vector<std::pair<double, double>> value_weight, double q) {
  std::sort(value_weight.begin(), value_weight.end());
  double total = 0.0;
  for (const auto& vw : value_weight) total += vw.second;
  double acc = 0.0;
  for (const auto& vw : value_weight) {
    acc += vw.second;
    if (acc >= q * total) return vw.first;
  }
  return value_weight.empty() ? 0.0 : value_weight.back().first;
}

}  // namespace

void FitUvsIntoUnitSquare(TriMesh* mesh, double margin, int up_from, int up_to) {
  if (!mesh->HasUvs()) throw Error("FitUvsIntoUnitSquare: the mesh has no UVs");
  double signed_total = 0.0;
  for (int f = 0; f < mesh->NumFaces(); ++f) {
    signed_total +=
        SignedArea2d(CornerUv(*mesh, f, 0), CornerUv(*mesh, f, 1), CornerUv(*mesh, f, 2));
  }
  if (signed_total < 0.0) mesh->uvs.col(0) *= -1.0;
  Eigen::Vector2d up = VertexUv(*mesh, up_to) - VertexUv(*mesh, up_from);
  if (up.norm() < 1e-12) throw Error("FitUvsIntoUnitSquare: the up vertices share a UV");
  // Rotate `up` onto +v: the rotation by (pi/2 - angle(up)).
  double angle = 0.5 * 3.14159265358979323846 - std::atan2(up.y(), up.x());
  Eigen::Matrix2d rot;
  rot << std::cos(angle), -std::sin(angle), std::sin(angle), std::cos(angle);
  Eigen::MatrixX2d uv = mesh->uvs * rot.transpose();
  Eigen::Vector2d lo = uv.colwise().minCoeff().transpose();
  Eigen::Vector2d hi = uv.colwise().maxCoeff().transpose();
  double extent = (hi - lo).maxCoeff();
  double scale = (1.0 - 2.0 * margin) / extent;
  Eigen::Vector2d centre = 0.5 * (lo + hi);
  for (int i = 0; i < uv.rows(); ++i) {
    uv.row(i) = ((uv.row(i).transpose() - centre) * scale + Eigen::Vector2d(0.5, 0.5)).transpose();
  }
  mesh->uvs = uv;
}

UvDistortion MeasureUvDistortion(const TriMesh& mesh) {
  UvDistortion out;
  if (!mesh.HasUvs() || mesh.NumFaces() == 0) return out;
  const int nf = mesh.NumFaces();
  std::vector<double> area3(nf), area2(nf);
  double total3 = 0.0, total2 = 0.0, angle_error = 0.0;
  for (int f = 0; f < nf; ++f) {
    Eigen::Vector3d p[3];
    Eigen::Vector2d t[3];
    for (int k = 0; k < 3; ++k) {
      p[k] = mesh.vertices.row(mesh.faces(f, k)).transpose();
      t[k] = CornerUv(mesh, f, k);
    }
    area3[f] = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    area2[f] = SignedArea2d(t[0], t[1], t[2]);
    if (area2[f] <= 0.0) ++out.num_flipped_faces;
    total3 += area3[f];
    total2 += std::abs(area2[f]);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d e1 = p[(k + 1) % 3] - p[k], e2 = p[(k + 2) % 3] - p[k];
      Eigen::Vector2d d1 = t[(k + 1) % 3] - t[k], d2 = t[(k + 2) % 3] - t[k];
      double a3 = std::atan2(e1.cross(e2).norm(), e1.dot(e2));
      double a2 = std::atan2(std::abs(d1.x() * d2.y() - d1.y() * d2.x()), d1.dot(d2));
      angle_error += std::abs(a3 - a2);
    }
  }
  std::vector<std::pair<double, double>> ratio_weight(nf);
  for (int f = 0; f < nf; ++f) {
    double ratio = (std::abs(area2[f]) / total2) / std::max(area3[f] / total3, 1e-300);
    ratio_weight[f] = {ratio, area3[f]};
  }
  out.area_ratio_p5 = WeightedPercentile(ratio_weight, 0.05);
  out.area_ratio_p50 = WeightedPercentile(ratio_weight, 0.50);
  out.area_ratio_p95 = WeightedPercentile(ratio_weight, 0.95);
  out.area_ratio_spread = out.area_ratio_p95 / std::max(out.area_ratio_p5, 1e-300);
  out.angle_error_mean_deg = angle_error / (3.0 * nf) * 180.0 / 3.14159265358979323846;
  out.uv_fill = total2;
  return out;
}

double RegionDensityRatio(const TriMesh& mesh, const std::vector<bool>& in_region) {
  if (!mesh.HasUvs() || static_cast<int>(in_region.size()) != mesh.NumFaces()) {
    throw Error("RegionDensityRatio: needs UVs and one flag per face");
  }
  double uv_all = 0.0, uv_in = 0.0, xyz_all = 0.0, xyz_in = 0.0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    Eigen::Vector3d p[3];
    for (int k = 0; k < 3; ++k) p[k] = mesh.vertices.row(mesh.faces(f, k)).transpose();
    double a3 = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).norm();
    double a2 =
        std::abs(SignedArea2d(CornerUv(mesh, f, 0), CornerUv(mesh, f, 1), CornerUv(mesh, f, 2)));
    uv_all += a2;
    xyz_all += a3;
    if (in_region[f]) {
      uv_in += a2;
      xyz_in += a3;
    }
  }
  if (xyz_in <= 0.0 || uv_all <= 0.0) return 0.0;
  return (uv_in / uv_all) / (xyz_in / xyz_all);
}

long CountUvOverlaps(const TriMesh& mesh, int resolution) {
  if (!mesh.HasUvs()) return 0;
  std::vector<uint8_t> hits(static_cast<size_t>(resolution) * resolution, 0);
  long overlaps = 0;
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    Eigen::Vector2d t[3];
    for (int k = 0; k < 3; ++k) t[k] = CornerUv(mesh, f, k) * resolution;
    // Strict interior: samples on shared edges do not count (1e-7 in barycentric units); faces
    // under 1e-14 px^2 of area (2e-14 on the doubled area) are skipped.
    ScanTriangle(t, resolution, TriangleEdges::kExclusive, 1e-7, 2e-14,
                 [&](int r, int c, double, double, double) {
                   uint8_t& h = hits[static_cast<size_t>(r) * resolution + c];
                   if (h == 1) ++overlaps;
                   h = std::min<int>(h + 1, 2);
                 });
  }
  return overlaps;
}

}  // namespace gh::templates
