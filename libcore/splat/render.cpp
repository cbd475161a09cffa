#include "splat/render.h"

#include <sstream>

#include "base/error.h"
#include "base/torch_device.h"
#include "splat/kernel.h"
#include "splat/render_cuda.h"

namespace gh::splat {

void RasterSettings::Check() const {
  GH_CHECK_OPTION(width > 0, "width", "must be positive");
  GH_CHECK_OPTION(height > 0, "height", "must be positive");
  GH_CHECK_OPTION(near_plane > 0, "near_plane", "must be positive");
  GH_CHECK_OPTION(far_plane > near_plane, "far_plane", "must be greater than near_plane");
  GH_CHECK_OPTION(eps2d >= 0, "eps2d", "must not be negative");
}

namespace {

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

std::string ShapeOf(const torch::Tensor& t) {
  std::ostringstream s;
  s << t.sizes();
  return s.str();
}

// Every input on `device` (that of 'means'): the CPU, or a CUDA device in a CUDA build.
void CheckTensor(const torch::Tensor& t, const char* name, std::vector<int64_t> shape,
                 torch::ScalarType dtype, const torch::Device& device) {
  if (!t.defined()) throw Error(std::string("RenderGaussians: '") + name + "' is undefined");
  if (t.device() != device) {
    throw Error(std::string("RenderGaussians: '") + name + "' is on " + t.device().str() +
                " but 'means' is on " + device.str() + "; move every input to one device");
  }
  if (t.scalar_type() != dtype) {
    throw Error(std::string("RenderGaussians: '") + name + "' has dtype " +
                std::string(c10::toString(t.scalar_type())) + ", expected " +
                std::string(c10::toString(dtype)) + " like 'means'");
  }
  bool ok = t.dim() == static_cast<int64_t>(shape.size());
  for (size_t i = 0; ok && i < shape.size(); ++i) ok = shape[i] < 0 || t.size(i) == shape[i];
  if (!ok) {
    std::ostringstream expected;
    expected << "[";
    for (size_t i = 0; i < shape.size(); ++i) {
      expected << (i ? "," : "") << (shape[i] < 0 ? std::string("*") : std::to_string(shape[i]));
    }
    expected << "]";
    throw Error(std::string("RenderGaussians: '") + name + "' has shape " + ShapeOf(t) +
                ", expected " + expected.str());
  }
}

[[maybe_unused]] constexpr const char* kNoCudaBuild =
    "RenderGaussians: the inputs are CUDA tensors but this build has no CUDA kernels (configure "
    "with a CUDA LibTorch and nvcc, GH_CUDA=ON), or use the CPU";

splat::Inputs MakeInputs(const tensor_list& t) {
  splat::Inputs in;
  in.means = t[0].contiguous();
  in.quats = t[1].contiguous();
  in.scales = t[2].contiguous();
  in.opacities = t[3].contiguous();
  in.features = t[4].contiguous();
  in.world_from_cam = t[5].contiguous();
  in.k_norm = t[6].contiguous();
  in.background = t[7].contiguous();
  return in;
}

RasterSettings SettingsFromContext(AutogradContext* ctx) {
  RasterSettings s;
  s.width = static_cast<int>(ctx->saved_data["width"].toInt());
  s.height = static_cast<int>(ctx->saved_data["height"].toInt());
  s.near_plane = ctx->saved_data["near_plane"].toDouble();
  s.far_plane = ctx->saved_data["far_plane"].toDouble();
  s.eps2d = ctx->saved_data["eps2d"].toDouble();
  return s;
}

// Outputs: features [B,H,W,C], alpha [B,H,W], depth_sum [B,H,W].
class SplatFunction : public torch::autograd::Function<SplatFunction> {
 public:
  static tensor_list forward(AutogradContext* ctx, torch::Tensor means, torch::Tensor quats,
                             torch::Tensor scales, torch::Tensor opacities, torch::Tensor features,
                             torch::Tensor world_from_cam, torch::Tensor k_norm,
                             torch::Tensor background, const RasterSettings& settings) {
    const splat::Inputs in =
        MakeInputs({means, quats, scales, opacities, features, world_from_cam, k_norm, background});
    ctx->save_for_backward({in.means, in.quats, in.scales, in.opacities, in.features,
                            in.world_from_cam, in.k_norm, in.background});
    ctx->saved_data["width"] = static_cast<int64_t>(settings.width);
    ctx->saved_data["height"] = static_cast<int64_t>(settings.height);
    ctx->saved_data["near_plane"] = settings.near_plane;
    ctx->saved_data["far_plane"] = settings.far_plane;
    ctx->saved_data["eps2d"] = settings.eps2d;
    if (in.means.is_cuda()) {
#if defined(GH_WITH_CUDA)
      splat::CudaForwardResult r = splat::ForwardCuda(in, settings);
      ctx->saved_data["cuda_state"] = r.state;
      return {r.features, r.alpha, r.depth_sum};
#else
      throw Error(kNoCudaBuild);  // RenderGaussians refuses CUDA tensors before this
#endif
    }
    splat::ForwardResult r = splat::Forward(in, settings);
    ctx->saved_data["compact_ids"] = r.state.compact_ids;
    ctx->saved_data["image_offsets"] = r.state.image_offsets;
    ctx->saved_data["compact_params"] = r.state.compact_params;
    ctx->saved_data["compact_features"] = r.state.compact_features;
    ctx->saved_data["tile_offsets"] = r.state.tile_offsets;
    ctx->saved_data["tile_lists"] = r.state.tile_lists;
    ctx->saved_data["tile_rows"] = r.state.tile_rows;
    ctx->saved_data["final_transmittance"] = r.state.final_transmittance;
    ctx->saved_data["last_contributor"] = r.state.last_contributor;
    return {r.features, r.alpha, r.depth_sum};
  }

  static tensor_list backward(AutogradContext* ctx, tensor_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const splat::Inputs in = MakeInputs(saved);
    if (in.means.is_cuda()) {
#if defined(GH_WITH_CUDA)
      const splat::Gradients g = splat::BackwardCuda(
          in, SettingsFromContext(ctx), ctx->saved_data["cuda_state"].toTensorVector(),
          grad_outputs[0], grad_outputs[1], grad_outputs[2]);
      return {g.means,         g.quats,         g.scales,     g.opacities,    g.features,
              torch::Tensor(), torch::Tensor(), g.background, torch::Tensor()};
#else
      throw Error(kNoCudaBuild);
#endif
    }
    splat::ForwardState state;
    state.compact_ids = ctx->saved_data["compact_ids"].toTensor();
    state.image_offsets = ctx->saved_data["image_offsets"].toTensor();
    state.compact_params = ctx->saved_data["compact_params"].toTensor();
    state.compact_features = ctx->saved_data["compact_features"].toTensor();
    state.tile_offsets = ctx->saved_data["tile_offsets"].toTensor();
    state.tile_lists = ctx->saved_data["tile_lists"].toTensor();
    state.tile_rows = ctx->saved_data["tile_rows"].toTensor();
    state.final_transmittance = ctx->saved_data["final_transmittance"].toTensor();
    state.last_contributor = ctx->saved_data["last_contributor"].toTensor();
    const splat::Gradients g = splat::Backward(in, SettingsFromContext(ctx), state, grad_outputs[0],
                                               grad_outputs[1], grad_outputs[2]);
    return {g.means,         g.quats,         g.scales,     g.opacities,    g.features,
            torch::Tensor(), torch::Tensor(), g.background, torch::Tensor()};
  }
};

}  // namespace

RenderOutput RenderGaussians(const torch::Tensor& means, const torch::Tensor& quats,
                             const torch::Tensor& scales, const torch::Tensor& opacities,
                             const torch::Tensor& features, const torch::Tensor& world_from_cam,
                             const torch::Tensor& k_norm, const torch::Tensor& background,
                             const RasterSettings& settings) {
  settings.Check();
  if (!means.defined()) throw Error("RenderGaussians: 'means' is undefined");
  const torch::ScalarType dtype = means.scalar_type();
  if (dtype != torch::kFloat32 && dtype != torch::kFloat64) {
    throw Error("RenderGaussians: 'means' must be float32 (or float64), got " +
                std::string(c10::toString(dtype)));
  }
  if (means.dim() != 3) {
    throw Error("RenderGaussians: 'means' has shape " + ShapeOf(means) + ", expected [B,N,3]");
  }
  const torch::Device device = means.device();
  RequireKernelDevice(device, "RenderGaussians: 'means'");
  const int64_t b = means.size(0), n = means.size(1);
  CheckTensor(means, "means", {b, n, 3}, dtype, device);
  CheckTensor(quats, "quats", {b, n, 4}, dtype, device);
  CheckTensor(scales, "scales", {b, n, 3}, dtype, device);
  CheckTensor(opacities, "opacities", {b, n}, dtype, device);
  CheckTensor(features, "features", {b, n, -1}, dtype, device);
  const int64_t c = features.size(2);
  if (c < 1) throw Error("RenderGaussians: 'features' needs at least one channel");
  CheckTensor(world_from_cam, "world_from_cam", {b, 4, 4}, dtype, device);
  CheckTensor(k_norm, "k_norm", {b, 3, 3}, dtype, device);
  CheckTensor(background, "background", {b, c}, dtype, device);
  if (b * n > std::numeric_limits<int32_t>::max()) {
    throw Error("RenderGaussians: more than 2^31 Gaussians in one call");
  }
  const tensor_list out = SplatFunction::apply(means, quats, scales, opacities, features,
                                               world_from_cam, k_norm, background, settings);
  RenderOutput result;
  result.features = out[0];
  result.alpha = out[1];
  // Every contributor has alpha >= 1/255, so alpha is either 0 (and the depth sum 0) or far above
  // the clamp: the division is exact where anything was drawn.
  result.depth = out[2] / out[1].clamp_min(1e-6);
  return result;
}

}  // namespace gh::splat
