#pragma once
// The options render and swap share: which generator, how its heads are drawn and exported.
#include <string>

#include "base/options.h"

namespace gh::stages {

#define GH_VIEW_OPTIONS(X)                                                               \
  X(std::string, network, "", "", "snapshot .pt, or a run folder (its newest snapshot)") \
  X(double, trunc, 0.7, "", "truncation psi toward the mean w (1 = none)")               \
  X(double, pitch, 0.0, "deg", "camera pitch of every view")                             \
  X(int, res, 256, "px", "pixels per side")                                              \
  X(bool, ply, false, "", "write 3DGS .ply files (all, hair, face) of every head")       \
  X(bool, viewer, false, "",                                                             \
    "write viewer/index.html, a 3D viewer of every head rendered (exports their .ply)")  \
  X(std::string, device, "cpu", "", "torch device: cpu, cuda or cuda:N (CUDA builds)")   \
  X(int, threads, 2, "", "CPU threads (0 = all)")

// OptionError naming the field unless the shared options are valid; a device this build cannot
// use is refused here, before any input is read.
void CheckViewOptions(const std::string& network, double trunc, double pitch, int res, int threads,
                      const std::string& device, bool viewer);
template <typename Options>
void CheckViewOptions(const Options& o) {
  CheckViewOptions(o.network, o.trunc, o.pitch, o.res, o.threads, o.device, o.viewer);
}

// "yaw+045": the file-name part of a view at `yaw_deg`.
std::string YawName(double yaw_deg);

}  // namespace gh::stages
