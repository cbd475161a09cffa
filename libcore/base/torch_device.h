#pragma once
// Parsing of the --device option shared by train, render, swap and fit-hair: "cpu", "cuda" or
// "cuda:N". A CUDA device is accepted only by a build with the CUDA kernels (GH_WITH_CUDA) that
// sees that device; otherwise an OptionError (exit code 2 in the tools) says which is missing.
// Header-only; include it from torch code only.
#include <torch/torch.h>

#include <string>

#include "base/error.h"

namespace gh {

// True in builds whose splatting and mesh kernels run on CUDA tensors.
constexpr bool kBuiltWithCuda =
#if defined(GH_WITH_CUDA)
    true;
#else
    false;
#endif

// Refuses the device of a kernel's input tensors where the kernels cannot run: CUDA in a build
// without them, or anything but the CPU and CUDA. `what` names the function and the tensor
// ("RenderGaussians: 'means'").
inline void RequireKernelDevice(const torch::Device& device, const std::string& what) {
  if (device.is_cuda() && !kBuiltWithCuda) {
    throw Error(what +
                " is a CUDA tensor but this build has no CUDA kernels (configure with a "
                "CUDA LibTorch and nvcc, GH_CUDA=ON), or use the CPU");
  }
  if (!device.is_cpu() && !device.is_cuda()) {
    throw Error(what + " is on " + device.str() +
                "; the kernels run on the CPU or on CUDA devices");
  }
}

inline torch::Device ParseTorchDevice(const std::string& device) {
  if (device == "cpu") return torch::kCPU;
  if (device != "cuda" && device.rfind("cuda:", 0) != 0) {
    throw OptionError("device", "must be cpu, cuda or cuda:N, got '" + device + "'");
  }
  int index = -1;
  if (device.size() > 5) {
    const std::string digits = device.substr(5);
    if (digits.empty() || digits.find_first_not_of("0123456789") != std::string::npos ||
        digits.size() > 4) {
      throw OptionError("device", "must be cpu, cuda or cuda:N, got '" + device + "'");
    }
    index = std::stoi(digits);
  }
  if (!kBuiltWithCuda) {
    throw OptionError("device", "is '" + device +
                                    "' but this build has no CUDA kernels (configure with nvcc "
                                    "and a CUDA LibTorch, GH_CUDA=ON); use --device cpu");
  }
  if (!torch::cuda::is_available()) {
    throw OptionError("device", "is '" + device + "' but LibTorch sees no CUDA device");
  }
  const int count = static_cast<int>(torch::cuda::device_count());
  if (index >= count) {
    throw OptionError("device", "is '" + device + "' but only " + std::to_string(count) +
                                    " CUDA device(s) are visible");
  }
  return index < 0 ? torch::Device(torch::kCUDA) : torch::Device(torch::kCUDA, index);
}

}  // namespace gh
