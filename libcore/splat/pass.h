#pragma once
// What the forward and backward splatting passes (rasterize_forward.cpp, rasterize_backward.cpp)
// share before their pixel loops: the sizes of the pass, the cameras in pixels, the thread count
// and the phase timer.
#include <sys/resource.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "splat/kernel.h"
#include "splat/projection.h"
#include "splat/simd.h"

namespace gh::splat {

// Sizes of one pass, from the inputs (B images of N Gaussians with C feature channels) and the
// settings (H x W pixels, in tiles of kTile x kTile).
struct PassShape {
  int64_t batch, count;  // B, N
  int channels;          // C
  int channels_ext;      // C + 1: the features, then the camera depth
  int width, height;     // W, H
  int tiles_x, tiles_y;  // tiles per image row and column
  int64_t num_tiles;     // tiles per image
  int threads;           // OpenMP threads of the pixel loops
};

inline PassShape MakePassShape(const Inputs& in, const splat::RasterSettings& settings) {
  PassShape s;
  s.batch = in.means.size(0);
  s.count = in.means.size(1);
  s.channels = static_cast<int>(in.features.size(2));
  s.channels_ext = s.channels + 1;
  s.width = settings.width;
  s.height = settings.height;
  s.tiles_x = (s.width + kTile - 1) / kTile;
  s.tiles_y = (s.height + kTile - 1) / kTile;
  s.num_tiles = int64_t(s.tiles_x) * s.tiles_y;
  s.threads = std::max(1, at::get_num_threads());
  return s;
}

// The camera of each image, in pixels: world_from_cam [B,4,4], k_norm [B,3,3].
template <typename T>
std::vector<PixelCamera<T>> MakeCameras(const Inputs& in, const PassShape& shape) {
  std::vector<PixelCamera<T>> cameras(shape.batch);
  for (int64_t b = 0; b < shape.batch; ++b) {
    cameras[b] = MakePixelCamera(in.world_from_cam.data_ptr<T>() + 16 * b,
                                 in.k_norm.data_ptr<T>() + 9 * b, shape.width, shape.height);
  }
  return cameras;
}

// Wall time of each phase of a pass, printed to stderr when GH_SPLAT_PHASES is set (for profiling
// with the benchmark; off by default, one getenv per pass).
class PhaseTimer {
 public:
  explicit PhaseTimer(const char* pass) : on_(std::getenv("GH_SPLAT_PHASES") != nullptr) {
    if (!on_) return;
    line_ = pass;
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    faults_ = usage.ru_minflt;
  }
  void Mark(const char* phase) {
    if (!on_) return;
    const auto now = std::chrono::steady_clock::now();
    rusage usage;
    getrusage(RUSAGE_SELF, &usage);
    char text[96];
    std::snprintf(text, sizeof(text), " %s=%.3f pf_%s=%ld", phase,
                  1e3 * std::chrono::duration<double>(now - last_).count(), phase,
                  usage.ru_minflt - faults_);
    line_ += text;
    last_ = now;
    faults_ = usage.ru_minflt;
  }
  ~PhaseTimer() {
    if (on_) std::fprintf(stderr, "%s\n", line_.c_str());
  }

 private:
  bool on_;
  std::string line_;
  long faults_ = 0;
  std::chrono::steady_clock::time_point last_ = std::chrono::steady_clock::now();
};

}  // namespace gh::splat
