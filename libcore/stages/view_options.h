#pragma once
// The options render and swap share: which generator, how its heads are drawn and exported.
#include <string>

#include "base/options.h"

namespace gh::stages {

// Their rows are stages/view_options.def, which render.def and swap.def include.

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
