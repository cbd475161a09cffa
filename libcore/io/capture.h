#pragma once
// A subject's studio capture (conventions.md "Studio capture", io::kCaptureFormat): manifest.json,
// cameras.krt, seg/<camera>.png (0 background, 1 face, 2 hair) and optionally head.obj.
#include <cstdint>
#include <string>
#include <vector>

#include "base/camera.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"

namespace gh::io {

struct Capture {
  std::string dir;
  int width = 0, height = 0;
  std::vector<std::string> camera_names;
  std::vector<Camera> cameras;
  std::vector<LabelImage> segs;  // 0 background, 1 face, 2 hair
  TriMesh head;                  // empty when the capture has no head.obj
  bool has_head = false;
};

// Throws InputError naming the file on anything missing, unreadable or inconsistent.
Capture ReadCapture(const std::string& dir);

// Writes one subject's capture into `dir`: seg/<name>.png, cameras.krt, head.obj, and the
// manifest last (its presence marks a complete subject). `extra` fields go into the manifest.
void WriteCapture(const std::string& dir, const Capture& capture, uint32_t seed, const Json& extra);
// Whether `dir` holds a complete capture of `seed` at `width` with `num_cameras` cameras (a
// damaged manifest counts as incomplete).
bool CaptureComplete(const std::string& dir, uint32_t seed, int width, size_t num_cameras);
// The capture folder's manifest (io::kCaptureSetFormat): every subject folder of the whole set.
void WriteCaptureSetManifest(const std::string& dir, const std::vector<std::string>& subjects,
                             int cameras, int width, int height);

}  // namespace gh::io
