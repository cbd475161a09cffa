#pragma once
// UV layout helpers: fitting a chart into the unit square, distortion figures, overlap checks.
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "base/mesh.h"

namespace gh::templates {

// Mirrors the UVs if needed so that UV triangles run counter-clockwise like the mesh seen from
// outside, rotates them so that the UV direction from vertex `up_from` to vertex `up_to` points
// along +v (upright in OBJ viewers), then scales uniformly and centres them into
// [margin, 1 - margin]^2.
void FitUvsIntoUnitSquare(TriMesh* mesh, double margin, int up_from, int up_to);

// Per-face area distortion: ratio = (UV area / total UV area) / (3D area / total 3D area), 1 where
// texel density is the mesh average. Percentiles over faces weighted by 3D area (the fraction of
// the surface), plus the signed-area checks.
struct UvDistortion {
  double area_ratio_p5 = 0.0;
  double area_ratio_p50 = 0.0;
  double area_ratio_p95 = 0.0;
  double area_ratio_spread = 0.0;     // p95 / p5: 1 for a perfectly uniform texel density
  double angle_error_mean_deg = 0.0;  // mean |UV angle - 3D angle| over face corners, degrees
  double uv_fill = 0.0;               // total UV area / unit square area
  int num_flipped_faces = 0;          // UV triangles with non-positive signed area
};
UvDistortion MeasureUvDistortion(const TriMesh& mesh);

// Texel density of the faces selected by `in_region` (one flag per face) relative to the whole
// mesh: (UV area share of the region) / (3D area share of the region); > 1 = more texels.
double RegionDensityRatio(const TriMesh& mesh, const std::vector<bool>& in_region);

// Samples a resolution x resolution grid of points over [0,1]^2 and counts the samples that lie
// strictly inside more than one UV triangle (0 for a non-overlapping layout).
long CountUvOverlaps(const TriMesh& mesh, int resolution);

}  // namespace gh::templates
