#include "geom/shapes.h"

#include <cmath>
#include <vector>

#include "base/camera.h"
#include "base/error.h"

namespace gh::geom {

TriMesh MakeSphereCap(double radius, double max_polar_rad, int rings, int segments,
                      const Eigen::Vector3d& centre) {
  if (rings < 1 || segments < 3 || !(radius > 0.0) || !(max_polar_rad > 0.0) ||
      max_polar_rad > kPi) {
    throw Error("MakeSphereCap: needs rings >= 1, segments >= 3, radius > 0, 0 < polar <= pi");
  }
  const bool closed = max_polar_rad >= kPi - 1e-12;
  const int ring_count = closed ? rings - 1 : rings;  // a closed sphere ends in a pole instead
  if (closed && rings < 2) throw Error("MakeSphereCap: a closed sphere needs rings >= 2");
  TriMesh mesh;
  const int num_vertices = 1 + ring_count * segments + (closed ? 1 : 0);
  mesh.vertices.resize(num_vertices, 3);
  auto point = [&](double polar, double azimuth) {
    return Eigen::Vector3d(centre.x() + radius * std::sin(polar) * std::cos(azimuth),
                           centre.y() + radius * std::cos(polar),
                           centre.z() + radius * std::sin(polar) * std::sin(azimuth));
  };
  std::vector<Eigen::Vector2d> uv_of_vertex(num_vertices);
  mesh.vertices.row(0) = point(0.0, 0.0).transpose();
  uv_of_vertex[0] = Eigen::Vector2d(0.5, 0.0);
  for (int r = 0; r < ring_count; ++r) {
    const double polar = max_polar_rad * (r + 1) / rings;
    for (int s = 0; s < segments; ++s) {
      const double azimuth = 2.0 * kPi * s / segments;
      const int v = 1 + r * segments + s;
      mesh.vertices.row(v) = point(polar, azimuth).transpose();
      // Polar disk layout: a seamless chart inside [0, 1]^2.
      const double rho = 0.5 * (r + 1) / rings;
      uv_of_vertex[v] =
          Eigen::Vector2d(0.5 + rho * std::cos(azimuth), 0.5 + rho * std::sin(azimuth));
    }
  }
  uv_of_vertex[0] = Eigen::Vector2d(0.5, 0.5);
  if (closed) {
    mesh.vertices.row(num_vertices - 1) = point(kPi, 0.0).transpose();
    uv_of_vertex[num_vertices - 1] = Eigen::Vector2d(0.5, 0.5);
  }
  std::vector<Eigen::Vector3i> faces;
  for (int s = 0; s < segments; ++s) faces.emplace_back(0, 1 + s, 1 + (s + 1) % segments);
  for (int r = 0; r + 1 < ring_count; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = 1 + r * segments + s, b = 1 + r * segments + (s + 1) % segments;
      const int c = a + segments, d = b + segments;
      faces.emplace_back(a, c, d);
      faces.emplace_back(a, d, b);
    }
  }
  if (closed) {
    const int last = 1 + (ring_count - 1) * segments;
    for (int s = 0; s < segments; ++s) {
      faces.emplace_back(last + s, num_vertices - 1, last + (s + 1) % segments);
    }
  }
  mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) {
    Eigen::Vector3i tri = faces[f];
    const Eigen::Vector3d p0 = mesh.vertices.row(tri[0]), p1 = mesh.vertices.row(tri[1]),
                          p2 = mesh.vertices.row(tri[2]);
    const Eigen::Vector3d mid = (p0 + p1 + p2) / 3.0 - centre;
    if ((p1 - p0).cross(p2 - p0).dot(mid) < 0.0) std::swap(tri[1], tri[2]);  // outward
    mesh.faces.row(f) = tri.transpose();
  }
  // The closed sphere's UVs overlap (both poles at the centre): only caps get UVs.
  if (!closed) {
    mesh.uvs.resize(num_vertices, 2);
    for (int v = 0; v < num_vertices; ++v) mesh.uvs.row(v) = uv_of_vertex[v].transpose();
    mesh.face_uvs = mesh.faces;
  }
  return mesh;
}

TriMesh MakeSphere(double radius, int rings, int segments, const Eigen::Vector3d& centre) {
  return MakeSphereCap(radius, kPi, rings, segments, centre);
}

}  // namespace gh::geom
