#include "eval/features.h"

#include <torch/script.h>
#include <torch/torch.h>

#include <cmath>

#include "base/error.h"
#include "base/fileio.h"

namespace gh::eval {

namespace {

torch::Device ParseDevice(const std::string& device) {
  if (device == "cpu") return torch::kCPU;
  if (device.rfind("cuda", 0) == 0) {
    if (!torch::cuda::is_available()) {
      throw OptionError("device", "is '" + device + "' but this LibTorch build has no CUDA device");
    }
    return torch::Device(device);
  }
  throw OptionError("device", "must be cpu or cuda[:N], got '" + device + "'");
}

// [N, 3, R, R] float tensor from RGB images in [0, 1], scaled by `scale` and shifted by `shift`.
torch::Tensor ToBatch(const std::vector<Image>& images, int res, float scale, float shift) {
  std::vector<torch::Tensor> items;
  for (const auto& img : images) {
    if (img.channels != 3) throw Error("feature network: expected RGB images");
    auto t = torch::from_blob(const_cast<float*>(img.data.data()), {img.height, img.width, 3},
                              torch::kFloat32)
                 .permute({2, 0, 1})
                 .unsqueeze(0);
    if (img.width != res || img.height != res) {
      t = torch::nn::functional::interpolate(t, torch::nn::functional::InterpolateFuncOptions()
                                                    .size(std::vector<int64_t>{res, res})
                                                    .mode(torch::kBilinear)
                                                    .align_corners(false));
    }
    items.push_back(t * scale + shift);
  }
  return torch::cat(items, 0).contiguous();
}

torch::Tensor FlattenOutput(const torch::jit::IValue& out, const std::string& path) {
  torch::Tensor t;
  if (out.isTensor()) {
    t = out.toTensor();
  } else if (out.isTuple() && !out.toTuple()->elements().empty() &&
             out.toTuple()->elements()[0].isTensor()) {
    t = out.toTuple()->elements()[0].toTensor();
  } else {
    throw InputError(path, "feature network did not return a tensor");
  }
  return t.to(torch::kCPU, torch::kFloat32).reshape({t.size(0), -1}).contiguous();
}

class TorchScriptExtractor : public FeatureExtractor {
 public:
  TorchScriptExtractor(const std::string& path, const std::string& device, int input_res)
      : path_(path), device_(ParseDevice(device)), input_res_(input_res) {
    RequireFile(path, "feature network");
    try {
      module_ = torch::jit::load(path, device_);
    } catch (const std::exception& e) {
      throw InputError(path, std::string("not a loadable TorchScript file (") + e.what() + ")");
    }
    module_.eval();
    const auto& schema = module_.get_method("forward").function().getSchema();
    for (const auto& arg : schema.arguments()) {
      if (arg.name() == "return_features") takes_return_features_ = true;
    }
    // Probe the output size once.
    std::vector<Image> probe{Image(input_res_, input_res_, 3, 0.5f)};
    dim_ = static_cast<int>(Run(probe).size(1));
  }
  std::string MetricName() const override { return "fid"; }
  int Dim() const override { return dim_; }
  std::vector<float> Extract(const std::vector<Image>& images) override {
    torch::Tensor f = Run(images);
    return std::vector<float>(f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
  }

 private:
  torch::Tensor Run(const std::vector<Image>& images) {
    torch::NoGradGuard no_grad;
    torch::Tensor batch = ToBatch(images, input_res_, 255.0f, 0.0f).to(device_);
    std::vector<torch::jit::IValue> inputs{batch};
    torch::jit::Kwargs kwargs;
    if (takes_return_features_) kwargs["return_features"] = true;
    try {
      return FlattenOutput(module_.get_method("forward")(inputs, kwargs), path_);
    } catch (const c10::Error& e) {
      throw InputError(path_, std::string("feature network failed: ") + e.what_without_backtrace());
    }
  }
  std::string path_;
  torch::Device device_;
  int input_res_;
  torch::jit::Module module_;
  bool takes_return_features_ = false;
  int dim_ = 0;
};

class BuiltinExtractor : public FeatureExtractor {
 public:
  std::string MetricName() const override { return "fd_builtin"; }
  int Dim() const override { return 320; }
  std::vector<float> Extract(const std::vector<Image>& images) override {
    std::vector<float> out;
    out.reserve(images.size() * 320);
    for (const auto& src : images) {
      if (src.channels != 3) throw Error("fd_builtin: expected RGB images");
      const Image img = (src.width == 64 && src.height == 64) ? src : ResizeBilinear(src, 64, 64);
      // 8 x 8 block means of RGB.
      for (int by = 0; by < 8; ++by)
        for (int bx = 0; bx < 8; ++bx)
          for (int c = 0; c < 3; ++c) {
            double s = 0;
            for (int y = 0; y < 8; ++y)
              for (int x = 0; x < 8; ++x) s += img.at(by * 8 + y, bx * 8 + x, c);
            out.push_back(static_cast<float>(s / 64));
          }
      // 8 x 8 block means of the luminance gradient magnitude (edges, texture).
      for (int by = 0; by < 8; ++by)
        for (int bx = 0; bx < 8; ++bx) {
          double s = 0;
          for (int y = 0; y < 8; ++y)
            for (int x = 0; x < 8; ++x) {
              const int r = by * 8 + y, c = bx * 8 + x;
              auto lum = [&](int rr, int cc) {
                rr = std::clamp(rr, 0, 63);
                cc = std::clamp(cc, 0, 63);
                return 0.299 * img.at(rr, cc, 0) + 0.587 * img.at(rr, cc, 1) +
                       0.114 * img.at(rr, cc, 2);
              };
              const double gx = lum(r, c + 1) - lum(r, c - 1), gy = lum(r + 1, c) - lum(r - 1, c);
              s += std::sqrt(gx * gx + gy * gy);
            }
          out.push_back(static_cast<float>(s / 64));
        }
      // 4 x 4 x 4 colour histogram (fractions of pixels).
      std::vector<float> hist(64, 0.0f);
      for (int y = 0; y < 64; ++y)
        for (int x = 0; x < 64; ++x) {
          int bin = 0;
          for (int c = 0; c < 3; ++c) {
            const int q = std::clamp(static_cast<int>(img.at(y, x, c) * 4.0f), 0, 3);
            bin = bin * 4 + q;
          }
          hist[bin] += 1.0f / 4096.0f;
        }
      out.insert(out.end(), hist.begin(), hist.end());
    }
    return out;
  }
};

}  // namespace

std::unique_ptr<FeatureExtractor> MakeTorchScriptExtractor(const std::string& path,
                                                           const std::string& device,
                                                           int input_res) {
  return std::make_unique<TorchScriptExtractor>(path, device, input_res);
}

std::unique_ptr<FeatureExtractor> MakeBuiltinExtractor() {
  return std::make_unique<BuiltinExtractor>();
}

struct IdentityNetwork::Impl {
  torch::jit::Module module;
  torch::Device device = torch::kCPU;
  std::string path;
};

IdentityNetwork::IdentityNetwork(const std::string& path, const std::string& device, int input_res)
    : impl_(std::make_unique<Impl>()), input_res_(input_res) {
  RequireFile(path, "identity network");
  impl_->device = ParseDevice(device);
  impl_->path = path;
  try {
    impl_->module = torch::jit::load(path, impl_->device);
  } catch (const std::exception& e) {
    throw InputError(path, std::string("not a loadable TorchScript file (") + e.what() + ")");
  }
  impl_->module.eval();
  std::vector<Image> probe{Image(input_res_, input_res_, 3, 0.5f)};
  dim_ = static_cast<int>(Embed(probe).size());
}

IdentityNetwork::~IdentityNetwork() = default;

std::vector<float> IdentityNetwork::Embed(const std::vector<Image>& images) {
  torch::NoGradGuard no_grad;
  torch::Tensor batch = ToBatch(images, input_res_, 2.0f, -1.0f).to(impl_->device);
  torch::Tensor f;
  try {
    f = FlattenOutput(impl_->module.forward({batch}), impl_->path);
  } catch (const c10::Error& e) {
    throw InputError(impl_->path,
                     std::string("identity network failed: ") + e.what_without_backtrace());
  }
  f = f / f.norm(2, 1, true).clamp_min(1e-12);
  return std::vector<float>(f.data_ptr<float>(), f.data_ptr<float>() + f.numel());
}

}  // namespace gh::eval
