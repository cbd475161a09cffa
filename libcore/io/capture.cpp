#include "io/capture.h"

#include <set>

#include "base/error.h"
#include "base/fileio.h"
#include "base/mesh.h"
#include "io/formats.h"

namespace gh::io {

Capture ReadCapture(const std::string& dir) {
  Capture capture;
  capture.dir = dir;
  const fs::path root(dir);
  RequireDir(root, "capture folder");
  const fs::path manifest_path = root / "manifest.json";
  const Json manifest = ReadManifest(manifest_path, kCaptureFormat);
  capture.width = JsonGet<int>(manifest, "width", manifest_path);
  capture.height = JsonGet<int>(manifest, "height", manifest_path);
  if (capture.width <= 0 || capture.height <= 0) {
    throw InputError(manifest_path.string(), "width and height must be positive");
  }
  const fs::path krt_path = root / "cameras.krt";
  RequireFile(krt_path, "capture cameras");
  const std::vector<KrtCamera> krt = ReadKrt(krt_path.string());
  if (krt.empty()) throw InputError(krt_path.string(), "no cameras");
  std::set<std::string> wanted;
  if (manifest.contains("cameras")) {
    for (const Json& c : manifest.at("cameras")) {
      wanted.insert(c.is_string() ? c.get<std::string>()
                                  : JsonGet<std::string>(c, "name", manifest_path));
    }
  }
  for (const KrtCamera& k : krt) {
    if (!wanted.empty() && !wanted.count(k.name)) continue;
    const fs::path seg_path = root / "seg" / (k.name + ".png");
    RequireFile(seg_path, "segmentation of camera '" + k.name + "'");
    LabelImage seg = ReadLabelImage(seg_path.string());
    if (seg.width != capture.width || seg.height != capture.height) {
      throw InputError(seg_path.string(), "is " + std::to_string(seg.width) + "x" +
                                              std::to_string(seg.height) + ", the manifest says " +
                                              std::to_string(capture.width) + "x" +
                                              std::to_string(capture.height));
    }
    for (uint8_t v : seg.data) {
      if (v > 2)
        throw InputError(seg_path.string(), "labels must be 0, 1 or 2, found " + std::to_string(v));
    }
    capture.camera_names.push_back(k.name);
    capture.cameras.push_back(CameraFromKrt(k, capture.width, capture.height));
    capture.segs.push_back(std::move(seg));
  }
  if (capture.cameras.empty()) {
    throw InputError(krt_path.string(), "none of the manifest's cameras are in the KRT file");
  }
  if (capture.cameras.size() < wanted.size()) {
    throw InputError(krt_path.string(), "some cameras named in the manifest are missing");
  }
  const fs::path head_path = root / "head.obj";
  if (fs::exists(head_path)) {
    capture.head = ReadMesh(head_path.string());
    capture.has_head = true;
  }
  return capture;
}

void WriteCapture(const std::string& dir, const Capture& capture, uint32_t seed,
                  const Json& extra) {
  const fs::path root(dir);
  fs::create_directories(root / "seg");
  std::vector<KrtCamera> krt;
  for (size_t c = 0; c < capture.cameras.size(); ++c) {
    const std::string& name = capture.camera_names[c];
    WriteLabelImage((root / "seg" / (name + ".png")).string(), capture.segs[c]);
    krt.push_back(KrtFromCamera(capture.cameras[c], capture.width, capture.height, name));
  }
  WriteKrt((root / "cameras.krt").string(), krt);
  if (capture.has_head) WriteMesh((root / "head.obj").string(), capture.head);
  Json m = MakeManifest(kCaptureFormat);
  m["seed"] = seed;
  m["width"] = capture.width;
  m["height"] = capture.height;
  m["cameras"] = capture.camera_names;
  m["units"] = "world (EG3D frame; 1 mm = 0.0026827)";
  if (capture.has_head) m["head_mesh"] = "head.obj";
  for (auto it = extra.begin(); it != extra.end(); ++it) m[it.key()] = it.value();
  WriteJsonAtomic(root / "manifest.json", m);
}

bool CaptureComplete(const std::string& dir, uint32_t seed, int width, size_t num_cameras) {
  const fs::path path = fs::path(dir) / "manifest.json";
  if (!fs::exists(path)) return false;
  try {
    const Json done = ReadManifest(path, kCaptureFormat);
    return done.value("seed", 0u) == seed && done.value("width", 0) == width &&
           done.value("cameras", Json::array()).size() == num_cameras;
  } catch (const InputError&) {
    return false;  // a damaged manifest: capture the subject again
  }
}

void WriteCaptureSetManifest(const std::string& dir, const std::vector<std::string>& subjects,
                             int cameras, int width, int height) {
  Json set = MakeManifest(kCaptureSetFormat);
  set["subjects"] = subjects;
  set["cameras"] = cameras;
  set["width"] = width;
  set["height"] = height;
  WriteJsonAtomic(fs::path(dir) / "manifest.json", set);
}

}  // namespace gh::io
