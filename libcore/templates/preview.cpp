#include "templates/preview.h"

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

#include "base/camera.h"
#include "base/raster.h"

namespace gh::templates {
namespace {

constexpr int kCheckerCells = 16;  // checker squares per UV side

struct Part {
  const TriMesh* mesh;
  Eigen::Vector3d colour;
};

Image RenderView(const std::vector<Part>& parts, const Camera& camera, int res) {
  int total_v = 0, total_f = 0;
  for (const Part& p : parts) {
    total_v += p.mesh->NumVertices();
    total_f += p.mesh->NumFaces();
  }
  Eigen::MatrixX3d vertices(total_v, 3);
  Eigen::MatrixX3i faces(total_f, 3);
  std::vector<int> face_part(total_f), face_local(total_f);
  std::vector<Eigen::MatrixX3d> normals;
  int v0 = 0, f0 = 0;
  for (size_t i = 0; i < parts.size(); ++i) {
    const TriMesh& m = *parts[i].mesh;
    vertices.middleRows(v0, m.NumVertices()) = m.vertices;
    faces.middleRows(f0, m.NumFaces()) = m.faces.array() + v0;
    for (int f = 0; f < m.NumFaces(); ++f) {
      face_part[f0 + f] = static_cast<int>(i);
      face_local[f0 + f] = f;
    }
    normals.push_back(VertexNormals(m));
    v0 += m.NumVertices();
    f0 += m.NumFaces();
  }
  RasterBuffers raster = RasterizeMesh(vertices, faces, camera, res, res);
  Image image(res, res, 3, 1.0f);
  const Eigen::Vector3d eye = camera.CentreInWorld();
  for (int r = 0; r < res; ++r) {
    for (int c = 0; c < res; ++c) {
      int fid = raster.FaceAt(r, c);
      if (fid < 0) continue;
      const Part& part = parts[face_part[fid]];
      const TriMesh& m = *part.mesh;
      int f = face_local[fid];
      const float* b = &raster.bary[(static_cast<size_t>(r) * res + c) * 3];
      Eigen::Vector3d p = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
      Eigen::Vector2d uv = Eigen::Vector2d::Zero();
      for (int k = 0; k < 3; ++k) {
        p += b[k] * m.vertices.row(m.faces(f, k)).transpose();
        n += b[k] * normals[face_part[fid]].row(m.faces(f, k)).transpose();
        if (m.HasUvs()) uv += b[k] * m.uvs.row(m.face_uvs(f, k)).transpose();
      }
      Eigen::Vector3d to_light = (eye + Eigen::Vector3d(0.0, 0.8, 0.0) - p).normalized();
      double lambert = std::abs(n.normalized().dot(to_light));  // two-sided: the hair's inside
      int cu = static_cast<int>(std::floor(uv.x() * kCheckerCells));
      int cv = static_cast<int>(std::floor(uv.y() * kCheckerCells));
      double checker = ((cu + cv) % 2 == 0) ? 1.0 : 0.62;
      double shade = (0.12 + 0.88 * lambert) * checker;
      for (int ch = 0; ch < 3; ++ch)
        image.at(r, c, ch) = static_cast<float>(shade * part.colour[ch]);
    }
  }
  return image;
}

}  // namespace

Image RenderTemplatePreview(const TriMesh& face, const TriMesh& hair, int view_res) {
  const Eigen::Vector3d skin(0.96, 0.80, 0.68), hair_colour(0.80, 0.50, 0.22);
  const std::vector<std::vector<Part>> rows = {
      {{&face, skin}}, {{&hair, hair_colour}}, {{&face, skin}, {&hair, hair_colour}}};
  // Frame the whole cube: the camera at the usual radius, a wider lens, aimed at y = -0.1.
  const double focal_norm = kOrbitRadius / 1.05;
  const Eigen::Vector3d pivot(0.0, -0.1, 0.0);
  std::vector<Image> cells;
  for (const auto& parts : rows) {
    for (double yaw : {0.0, 90.0, 180.0}) {
      cells.push_back(
          RenderView(parts, OrbitCamera(yaw, 0.0, kOrbitRadius, pivot, focal_norm), view_res));
    }
  }
  return MakeGrid(cells, 3, 4, 1.0f);
}

}  // namespace gh::templates
