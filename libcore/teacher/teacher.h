#pragma once
// The procedural teacher: a deterministic 3D head with hair defined by implicit (signed distance)
// surfaces, a function of a 512-d latent z (numpy RandomState(seed).randn(512)), rendered from any
// camera with simple shading. It stands in for PanoHead when its weights are not available: same
// inputs (z, camera label), same outputs (512x512 RGB on white, mask, hair/face segmentation).
//
// Rendering: per subject the SDF is baked once into a 128^3 grid (exact values only near the
// surface); rays march the grid and refine with the exact SDF near the surface. One ray per pixel,
// then 4 more (rotated grid) for pixels whose neighbours differ in material or depth. Every pixel
// is a pure function of (z, camera, resolution): the bytes do not depend on the number of threads.
#include <Eigen/Core>
#include <memory>
#include <vector>

#include "base/camera.h"
#include "base/image.h"
#include "base/mesh.h"
#include "teacher/style.h"

namespace gh::teacher {

struct TeacherRender {
  Image rgb;        // 3 channels in [0, 1], white background
  LabelImage mask;  // 0 background ... 255 head (antialiased coverage)
  LabelImage seg;   // 0 background, 1 face (skin, eyes, lips, ears, neck), 2 hair
};

// Surface materials; the segmentation label is 2 for hair and 1 for the others.
enum TeacherMaterial : int { kMatNone = 0, kMatSkin = 1, kMatEye = 2, kMatLips = 3, kMatHair = 4 };
inline int SegLabelOf(int material) {
  return material == kMatNone ? 0 : (material == kMatHair ? 2 : 1);
}

struct TeacherRenderSettings {
  bool antialias = true;  // supersample pixels at material or depth edges (4 more rays)
  bool shade = true;      // false: labels only, rgb stays white (faster; capture segmentations)
};

class ProceduralTeacher {
 public:
  explicit ProceduralTeacher(const std::vector<double>& z);
  explicit ProceduralTeacher(const TeacherStyle& style);

  const TeacherStyle& style() const;

  TeacherRender Render(const Camera& camera, int width, int height) const;
  TeacherRender Render(const Camera& camera, int width, int height,
                       const TeacherRenderSettings& settings) const;

  // Signed distance (world units, negative inside) of the head with hair, and without hair.
  double Distance(const Eigen::Vector3d& point_in_world) const;
  double HeadDistance(const Eigen::Vector3d& point_in_world) const;
  // Material of the surface nearest to a point (TeacherMaterial).
  int MaterialAt(const Eigen::Vector3d& point_in_world) const;

  // The head without hair, meshed from its SDF on a resolution^3 grid over [-0.5, 0.5]^3
  // (marching tetrahedra), closed, counter-clockwise seen from outside, world units.
  TriMesh HeadMesh(int resolution = 112) const;

  struct Impl;

 private:
  std::shared_ptr<const Impl> impl_;
};

// Zero level set of a scalar field sampled at the (n+1)^3 nodes of a regular grid
// (index (i, j, k) -> values[(k * (n+1) + j) * (n+1) + i], position origin + spacing * (i, j, k)),
// negative inside. Triangles are oriented counter-clockwise seen from the positive side.
TriMesh MarchingTetrahedra(const std::vector<float>& values, int n, const Eigen::Vector3d& origin,
                           double spacing);

}  // namespace gh::teacher
