#pragma once
// A small synthetic studio capture for the fit-hair tool tests: a spherical cap as the hair and
// four orbit cameras with its label renders.
#include <cmath>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/raster.h"
#include "io/formats.h"

namespace gh {

// A cap of a sphere around +y (pole plus rings), outward-facing.
inline TriMesh Cap(double radius, double max_polar, int rings, int segments, double y0) {
  TriMesh mesh;
  mesh.vertices.resize(1 + rings * segments, 3);
  mesh.vertices.row(0) << 0.0, y0 + radius, 0.0;
  for (int r = 0; r < rings; ++r) {
    const double polar = max_polar * (r + 1) / rings;
    for (int s = 0; s < segments; ++s) {
      const double az = 2.0 * kPi * s / segments;
      mesh.vertices.row(1 + r * segments + s) << radius * std::sin(polar) * std::cos(az),
          y0 + radius * std::cos(polar), radius * std::sin(polar) * std::sin(az);
    }
  }
  std::vector<Eigen::Vector3i> faces;
  for (int s = 0; s < segments; ++s) faces.emplace_back(0, 1 + (s + 1) % segments, 1 + s);
  for (int r = 0; r + 1 < rings; ++r) {
    for (int s = 0; s < segments; ++s) {
      const int a = 1 + r * segments + s, b = 1 + r * segments + (s + 1) % segments;
      faces.emplace_back(a, b, b + segments);
      faces.emplace_back(a, b + segments, a + segments);
    }
  }
  mesh.faces.resize(faces.size(), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) = faces[f].transpose();
  return mesh;
}

inline void WriteCapture(const fs::path& dir, const TriMesh& hair, int size) {
  fs::create_directories(dir / "seg");
  std::vector<KrtCamera> krt;
  Json names = Json::array();
  for (int i = 0; i < 4; ++i) {
    const Camera camera = OrbitCamera(90.0 * i, 10.0);
    const std::string name = "c" + std::to_string(i);
    krt.push_back(KrtFromCamera(camera, size, size, name));
    names.push_back(name);
    const RasterBuffers buffers = RasterizeMesh(hair.vertices, hair.faces, camera, size, size);
    LabelImage seg(size, size, 0);
    for (size_t p = 0; p < seg.data.size(); ++p) seg.data[p] = buffers.face_id[p] >= 0 ? 2 : 0;
    WriteLabelImage((dir / "seg" / (name + ".png")).string(), seg);
  }
  WriteKrt((dir / "cameras.krt").string(), krt);
  Json manifest = io::MakeManifest(io::kCaptureFormat);
  manifest["width"] = size;
  manifest["height"] = size;
  manifest["cameras"] = names;
  WriteJsonAtomic(dir / "manifest.json", manifest);
}

}  // namespace gh
