// One libFuzzer entry point per parser, selected by GH_FUZZ_TARGET at compile time (see
// fuzz/CMakeLists.txt). Each input is written to a file with the parser's extension and read
// back: an InputError (gh::Error) is the expected answer to bad input; anything else (a crash,
// a sanitizer report, another exception, a hang) is a bug.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <fstream>
#include <string>

#include "base/camera.h"
#include "base/config.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/mesh.h"
#include "base/npy.h"
#include "io/dataset.h"
#include "io/formats.h"
#include "splat/ply.h"

namespace {

std::string WriteInput(const uint8_t* data, size_t size, const char* extension) {
  static const std::string base = "/tmp/gh_fuzz_" + std::to_string(getpid());
  const std::string path = base + extension;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return path;
}

void Parse(const std::string& target, const uint8_t* data, size_t size) {
  if (target == "npy") {
    gh::ReadNpy(WriteInput(data, size, ".npy")).AsDouble();
  } else if (target == "krt") {
    gh::ReadKrt(WriteInput(data, size, ".krt"));
  } else if (target == "obj") {
    gh::ReadMesh(WriteInput(data, size, ".obj"));
  } else if (target == "ply_mesh") {
    gh::ReadMesh(WriteInput(data, size, ".ply"));
  } else if (target == "ply_gaussians") {
    gh::splat::ReadGaussianPly(WriteInput(data, size, ".gs.ply"));
  } else if (target == "png") {
    gh::ReadImage(WriteInput(data, size, ".png"));
  } else if (target == "exr") {
    gh::ReadImage(WriteInput(data, size, ".exr"));
  } else if (target == "config") {
    gh::ReadConfigFile(WriteInput(data, size, ".cfg"));
  } else if (target == "manifest") {
    gh::io::ReadManifest(WriteInput(data, size, ".json"), gh::io::kCaptureFormat);
  } else if (target == "dataset_json") {
    const gh::Json labels = gh::io::ReadLabelsJson(WriteInput(data, size, ".json"));
    if (labels.is_object() && labels.contains("labels") && labels["labels"].is_array()) {
      for (const auto& entry : labels["labels"]) {
        if (entry.is_array() && entry.size() == 2)
          gh::io::ParseEg3dLabel(entry[1], "fuzz", "label");
      }
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  try {
    Parse(GH_FUZZ_TARGET, data, size);
  } catch (const gh::Error&) {
  }
  return 0;
}
