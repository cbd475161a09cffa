#include "templates/procedural.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <queue>
#include <vector>

#include "base/anatomy.h"
#include "base/camera.h"
#include "base/error.h"
#include "templates/cgal_ops.h"
#include "templates/implicit_head.h"
#include "templates/uv_layout.h"

namespace gh::templates {
namespace {

using Eigen::Vector3d;
namespace an = gh::anatomy;

Vector3d Direction(double theta, double phi) {  // theta: azimuth from +z toward +x; phi from +y
  return {std::sin(phi) * std::sin(theta), std::cos(phi), std::sin(phi) * std::cos(theta)};
}

// A pole vertex (index 0) and `rows` rings of `cols` vertices: the triangulation of a disc whose
// border is the last ring. positions(row, col) gives ring `row` (1-based) vertex `col`.
template <typename PositionFn>
TriMesh PolarGrid(int rows, int cols, const Vector3d& pole, const PositionFn& positions) {
  TriMesh mesh;
  mesh.vertices.resize(1 + rows * cols, 3);
  mesh.vertices.row(0) = pole.transpose();
  for (int i = 1; i <= rows; ++i) {
    for (int j = 0; j < cols; ++j)
      mesh.vertices.row(1 + (i - 1) * cols + j) = positions(i, j).transpose();
  }
  auto id = [cols](int i, int j) { return 1 + (i - 1) * cols + (j % cols); };
  mesh.faces.resize(cols + 2 * (rows - 1) * cols, 3);
  int f = 0;
  for (int j = 0; j < cols; ++j) mesh.faces.row(f++) << 0, id(1, j), id(1, j + 1);
  for (int i = 1; i < rows; ++i) {
    for (int j = 0; j < cols; ++j) {
      mesh.faces.row(f++) << id(i, j), id(i + 1, j), id(i + 1, j + 1);
      mesh.faces.row(f++) << id(i, j), id(i + 1, j + 1), id(i, j + 1);
    }
  }
  return mesh;
}

int NearestVertex(const TriMesh& mesh, const Vector3d& point,
                  const std::vector<bool>* allowed = nullptr) {
  int best = -1;
  double best_d = std::numeric_limits<double>::infinity();
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    if (allowed != nullptr && !(*allowed)[v]) continue;
    double d = (mesh.vertices.row(v).transpose() - point).squaredNorm();
    if (d < best_d) {
      best_d = d;
      best = v;
    }
  }
  return best;
}

std::vector<bool> BorderVertices(const TriMesh& mesh) {
  // An edge used by one face only is a border edge.
  std::vector<std::vector<std::pair<int, int>>> out_edges(mesh.NumVertices());
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k)
      out_edges[mesh.faces(f, k)].push_back({mesh.faces(f, (k + 1) % 3), f});
  }
  std::vector<bool> border(mesh.NumVertices(), false);
  for (int a = 0; a < mesh.NumVertices(); ++a) {
    for (const auto& e : out_edges[a]) {
      int b = e.first;
      bool twin = false;
      for (const auto& back : out_edges[b]) twin = twin || back.first == a;
      if (!twin) border[a] = border[b] = true;
    }
  }
  return border;
}

// Dijkstra over mesh edges from `source` to `target`, through interior vertices only (the source
// may be on the border), with edges away from the plane x = 0 made expensive so that the path
// follows the midline.
std::vector<int> MidlinePath(const TriMesh& mesh, int source, int target,
                             const std::vector<bool>& border) {
  const int nv = mesh.NumVertices();
  std::vector<std::vector<int>> adjacency(nv);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      int a = mesh.faces(f, k), b = mesh.faces(f, (k + 1) % 3);
      adjacency[a].push_back(b);
      adjacency[b].push_back(a);
    }
  }
  std::vector<double> dist(nv, std::numeric_limits<double>::infinity());
  std::vector<int> previous(nv, -1);
  using Item = std::pair<double, int>;
  std::priority_queue<Item, std::vector<Item>, std::greater<Item>> queue;
  dist[source] = 0.0;
  queue.push({0.0, source});
  while (!queue.empty()) {
    auto [d, a] = queue.top();
    queue.pop();
    if (d > dist[a]) continue;
    if (a == target) break;
    for (int b : adjacency[a]) {
      if (border[b]) continue;
      double length = (mesh.vertices.row(a) - mesh.vertices.row(b)).norm();
      double off_midline = 0.5 * (std::abs(mesh.vertices(a, 0)) + std::abs(mesh.vertices(b, 0)));
      double w = length * (1.0 + off_midline / 0.002);
      if (d + w < dist[b]) {
        dist[b] = d + w;
        previous[b] = a;
        queue.push({dist[b], b});
      }
    }
  }
  if (previous[target] < 0) throw Error("MakeFaceTemplate: no seam path found");
  std::vector<int> path;
  for (int v = target; v >= 0; v = previous[v]) path.push_back(v);
  std::reverse(path.begin(), path.end());
  return path;
}

void CheckNoNan(const TriMesh& mesh, const char* what) {
  if (!mesh.vertices.allFinite()) throw Error(std::string(what) + ": non-finite vertex");
}

}  // namespace

TriMesh MakeFaceTemplate() {
  auto sdf = [](const Vector3d& p) { return templates::FaceSdf(p); };
  auto sdf_without_ears = [](const Vector3d& p) { return templates::FaceSdfWithoutEars(p); };
  const Vector3d centre(0.0, 0.0, -0.03);
  const int rows = 140, cols = 280;
  // The border ring: the neck's section in the cut plane, one point per azimuth.
  std::vector<Vector3d> rim(cols);
  std::vector<double> rim_phi(cols);
  for (int j = 0; j < cols; ++j) {
    double theta = 2.0 * kPi * j / cols;
    Vector3d origin(0.0, an::kNeckBottomY, an::kNeckCentreZ);
    Vector3d dir(std::sin(theta), 0.0, std::cos(theta));
    double t = templates::RayHitFromOutside(sdf, origin, dir, 0.5);
    rim[j] = origin + t * dir;
    rim_phi[j] = std::acos((rim[j] - centre).normalized().y());
  }
  Vector3d up(0.0, 1.0, 0.0);
  Vector3d pole = centre + templates::RayHitFromOutside(sdf, centre, up, 1.0) * up;
  TriMesh grid = PolarGrid(rows, cols, pole, [&](int i, int j) -> Vector3d {
    if (i == rows) return rim[j];
    // A ray onto the ear-less head, then along its normal onto the full head: the ears are
    // height fields over the skull along its normal, not along rays from the centre.
    Vector3d d = Direction(2.0 * kPi * j / cols, rim_phi[j] * i / rows);
    Vector3d p0 = centre + templates::RayHitFromOutside(sdf_without_ears, centre, d, 1.0) * d;
    if (sdf(p0) > -1e-9) return p0;  // away from the ears
    Vector3d n0 = templates::SdfGradient(sdf_without_ears, p0).normalized();
    Vector3d start = p0 - 0.03 * n0;
    return start + templates::RayHitFromOutside(sdf, start, n0, 0.12) * n0;
  });
  const double rim_y = an::kNeckBottomY;
  auto project = [&](const Vector3d& p, bool on_border) -> Vector3d {
    Vector3d q = p;
    if (on_border) {
      q.y() = rim_y;
      return templates::ProjectToSurface(sdf, q, true);
    }
    // Interior vertices stay above the cut (just inside the rim ring).
    if (q.y() < rim_y + 0.002) {
      q.y() = rim_y + 0.002;
      return templates::ProjectToSurface(sdf, q, true);
    }
    return templates::ProjectToSurface(sdf, q);
  };
  TriMesh mesh = templates::RemeshIsotropic(grid, templates::kFaceEdgeLength, 6, project);
  std::vector<bool> border = BorderVertices(mesh);
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    if (border[v]) mesh.vertices(v, 1) = rim_y;
    mesh.vertices.row(v) = project(mesh.vertices.row(v).transpose(), border[v]).transpose();
  }
  CheckNoNan(mesh, "MakeFaceTemplate");

  // Seam: up the back midline, from the neck rim to the crown.
  int seam_start = NearestVertex(mesh, {0.0, rim_y, an::kNeckCentreZ - an::kNeckRadius}, &border);
  std::vector<bool> interior(border.size());
  for (size_t v = 0; v < border.size(); ++v) interior[v] = !border[v];
  int seam_end = NearestVertex(mesh, {0.0, an::kCrownY, an::kSkullCentreZ - 0.05}, &interior);
  std::vector<int> seam = MidlinePath(mesh, seam_start, seam_end, border);
  // ARAP on its own gives the front of the face less than the average texel density (the middle
  // of a flattened dome is compressed); parameterise a copy whose front is inflated radially, so
  // that the face gets more texels than the back of the head and the neck.
  TriMesh inflated = mesh;
  const Vector3d face_centre(0.0, -0.02, 0.0);
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    Vector3d d = mesh.vertices.row(v).transpose() - face_centre;
    double angle = std::acos(std::clamp(d.normalized().z(), -1.0, 1.0));  // from the +z axis
    double gain = 1.0 + templates::kFaceUvGain * std::exp(-std::pow(angle / 0.75, 2));
    inflated.vertices.row(v) = (face_centre + gain * d).transpose();
  }
  templates::ParameterizeArap(&inflated, seam);
  mesh.uvs = inflated.uvs;
  mesh.face_uvs = inflated.face_uvs;
  int chin = NearestVertex(mesh, {0.0, an::kChinY + 0.02, 0.22});
  int brow = NearestVertex(mesh, {0.0, 0.1, an::kForeheadZ});
  FitUvsIntoUnitSquare(&mesh, 0.01, chin, brow);
  return mesh;
}

namespace {

double Smoothstep(double e0, double e1, double x) {
  double t = std::clamp((x - e0) / (e1 - e0), 0.0, 1.0);
  return t * t * (3.0 - 2.0 * t);
}

// Lowest y of the hair shell's border at azimuth `theta` (0 = front, pi = back).
double HairBorderY(double theta) {
  double a = std::abs(std::remainder(theta, 2.0 * kPi)) * 180.0 / kPi;  // degrees in [0, 180]
  const double front = an::kHairlineFrontY, temple = 0.15, above_ear = 0.125;
  if (a < 30.0) return front;
  if (a < 70.0) return front + (temple - front) * Smoothstep(30.0, 70.0, a);
  if (a < 85.0) return temple + (above_ear - temple) * Smoothstep(70.0, 85.0, a);
  if (a < 112.0) return above_ear;
  return above_ear + (kHairCurtainBottomY - above_ear) * Smoothstep(112.0, 140.0, a);
}

}  // namespace

TriMesh MakeHairTemplate() {
  auto sdf = [](const Vector3d& p) { return templates::HairSdf(p); };
  const Vector3d centre(0.0, 0.03, -0.03);
  const int rows = 110, cols = 260;
  auto hit = [&](double theta, double phi) {
    Vector3d d = Direction(theta, phi);
    return Vector3d(centre + templates::RayHitFromOutside(sdf, centre, d, 1.2) * d);
  };
  std::vector<double> border_phi(cols);
  for (int j = 0; j < cols; ++j) {
    double theta = 2.0 * kPi * j / cols;
    double target_y = HairBorderY(theta);
    double lo = 0.05, hi = kPi - 0.02;  // y of the hit falls as phi grows
    for (int it = 0; it < 50; ++it) {
      double mid = 0.5 * (lo + hi);
      if (hit(theta, mid).y() > target_y) {
        lo = mid;
      } else {
        hi = mid;
      }
    }
    border_phi[j] = 0.5 * (lo + hi);
  }
  Vector3d pole = hit(0.0, 0.0);
  TriMesh grid = PolarGrid(rows, cols, pole, [&](int i, int j) -> Vector3d {
    return hit(2.0 * kPi * j / cols, border_phi[j] * i / rows);
  });
  auto project = [&](const Vector3d& p, bool) -> Vector3d {
    return templates::ProjectToSurface(sdf, p);
  };
  TriMesh mesh = templates::RemeshIsotropic(grid, templates::kHairEdgeLength, 6, project);
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    mesh.vertices.row(v) = project(mesh.vertices.row(v).transpose(), false).transpose();
  }
  CheckNoNan(mesh, "MakeHairTemplate");
  templates::ParameterizeArap(&mesh, {});
  int back = NearestVertex(mesh, {0.0, kHairCurtainBottomY, -0.3});
  int front = NearestVertex(mesh, {0.0, an::kHairlineFrontY, 0.25});
  FitUvsIntoUnitSquare(&mesh, 0.01, back, front);
  return mesh;
}

}  // namespace gh::templates
