#include "stages/view_options.h"

#include <cmath>
#include <cstdio>

#include "base/error.h"
#include "base/torch_device.h"
#include "io/viewer.h"

namespace gh::stages {

void CheckViewOptions(const std::string& network, double trunc, double pitch, int res, int threads,
                      const std::string& device, bool viewer) {
  GH_CHECK_OPTION(!network.empty(), "network", "is required (a snapshot .pt or a run folder)");
  GH_CHECK_OPTION(trunc >= 0.0 && trunc <= 2.0, "trunc", "must lie in [0, 2]");
  GH_CHECK_OPTION(res >= 16 && res <= 4096, "res", "must lie in [16, 4096] pixels");
  GH_CHECK_OPTION(threads >= 0, "threads", "must be >= 0 (0 = all cores)");
  GH_CHECK_OPTION(std::abs(pitch) < 89.0, "pitch", "must lie in (-89, 89) degrees");
  ParseTorchDevice(device);  // before any input is read: a bad or unavailable device is exit 2
  if (viewer) io::RequireViewerBundle();
}

std::string YawName(double yaw_deg) {
  char buf[32];
  std::snprintf(buf, sizeof(buf), "yaw%+04d", static_cast<int>(std::lround(yaw_deg)));
  return buf;
}

}  // namespace gh::stages
