#include "model/stylegan.h"

#include <cmath>

#include "base/error.h"

namespace gh::model {

namespace F = torch::nn::functional;

torch::Tensor Normalize2ndMoment(const torch::Tensor& x) {
  return x * torch::rsqrt(x.square().mean(1, /*keepdim=*/true) + 1e-8);
}

torch::Tensor LReluGain(const torch::Tensor& x) {
  return torch::leaky_relu(x, 0.2) * std::sqrt(2.0);
}

torch::Tensor Upsample2x(const torch::Tensor& x) {
  return F::interpolate(x, F::InterpolateFuncOptions()
                               .scale_factor(std::vector<double>{2.0, 2.0})
                               .mode(torch::kBilinear)
                               .align_corners(false));
}

torch::Tensor GaussianBlur(const torch::Tensor& x, double sigma_px) {
  if (sigma_px <= 0.0) return x;
  const int radius = static_cast<int>(std::ceil(3.0 * sigma_px));
  // The separable blur (zero padding) as two small matrix products, B_h x B_w^T: on a CPU this is
  // ~10x faster than a depthwise convolution, above all in the backward pass of the G step.
  auto band = [&](int64_t n) {
    auto i = torch::arange(n, x.options()).view({-1, 1});
    auto j = torch::arange(n, x.options()).view({1, -1});
    auto d = i - j;
    auto k = torch::exp(-0.5 * (d / sigma_px).square()) * (d.abs() <= radius).to(x.dtype());
    auto taps = torch::arange(-radius, radius + 1, x.options());
    return k / torch::exp(-0.5 * (taps / sigma_px).square()).sum();
  };
  return torch::matmul(torch::matmul(band(x.size(2)), x), band(x.size(3)).t());
}

int ChannelsAt(int channel_base, int channel_max, int resolution) {
  return std::max(1, std::min(channel_base / resolution, channel_max));
}

// ---------------------------------------------------------------------------------------------
FullyConnectedImpl::FullyConnectedImpl(int in_features, int out_features, bool lrelu,
                                       double lr_mult, double bias_init, double weight_init,
                                       bool use_bias)
    : weight_gain_(lr_mult / std::sqrt(static_cast<double>(in_features))),
      bias_gain_(lr_mult),
      lrelu_(lrelu),
      use_bias_(use_bias) {
  weight = register_parameter("weight",
                              torch::randn({out_features, in_features}) * (weight_init / lr_mult));
  if (use_bias) bias = register_parameter("bias", torch::full({out_features}, bias_init));
}

torch::Tensor FullyConnectedImpl::forward(const torch::Tensor& x) {
  auto y = use_bias_ ? torch::addmm(bias * bias_gain_, x, (weight * weight_gain_).t())
                     : torch::matmul(x, (weight * weight_gain_).t());
  return lrelu_ ? LReluGain(y) : y;
}

// ---------------------------------------------------------------------------------------------
ConvLayerImpl::ConvLayerImpl(int in_channels, int out_channels, int kernel, bool lrelu, bool down,
                             bool bias_on, double gain)
    : kernel_(kernel),
      lrelu_(lrelu),
      down_(down),
      has_bias_(bias_on),
      weight_gain_(1.0 / std::sqrt(static_cast<double>(in_channels * kernel * kernel))),
      gain_(gain) {
  weight = register_parameter("weight", torch::randn({out_channels, in_channels, kernel, kernel}));
  bias = register_parameter("bias", torch::zeros({out_channels}), /*requires_grad=*/bias_on);
}

torch::Tensor ConvLayerImpl::forward(const torch::Tensor& x) {
  auto y = F::conv2d(
      x, weight * weight_gain_,
      F::Conv2dFuncOptions().padding(kernel_ / 2).bias(has_bias_ ? bias : torch::Tensor()));
  // Downsampling: convolve, then a 2x2 box filter (StyleGAN2 blurs with [1,3,3,1] before a
  // stride-2 conv instead; both low-pass, the two were not compared here).
  if (down_) y = F::avg_pool2d(y, F::AvgPool2dFuncOptions(2));
  if (lrelu_) y = LReluGain(y);
  return gain_ != 1.0 ? y * gain_ : y;
}

// ---------------------------------------------------------------------------------------------
MappingNetworkImpl::MappingNetworkImpl(int z_dim, int c_dim, int w_dim, int num_outputs,
                                       int num_layers, double lr_mult, double w_avg_beta,
                                       bool normalize_z)
    : z_dim_(z_dim),
      c_dim_(c_dim),
      w_dim_(w_dim),
      num_outputs_(num_outputs),
      w_avg_beta_(w_avg_beta),
      normalize_z_(normalize_z) {
  GH_CHECK_OPTION(num_layers >= 1, "mapping_layers", "must be at least 1");
  GH_CHECK_OPTION(z_dim + c_dim > 0, "mapping", "needs z or a camera");
  int features = z_dim;
  if (c_dim > 0) {
    embed_ = register_module("embed", FullyConnected(c_dim, w_dim, false));
    features += w_dim;
  }
  for (int i = 0; i < num_layers; ++i) {
    const int out = (i + 1 == num_layers) ? w_dim * num_outputs : w_dim;
    layers_.push_back(
        register_module("fc" + std::to_string(i), FullyConnected(features, out, true, lr_mult)));
    features = out;
  }
  w_avg = register_buffer("w_avg", torch::zeros({w_dim * num_outputs}));
}

torch::Tensor MappingNetworkImpl::forward(const torch::Tensor& z, const torch::Tensor& c,
                                          double psi) {
  std::vector<torch::Tensor> parts;
  if (z_dim_ > 0) parts.push_back(normalize_z_ ? Normalize2ndMoment(z) : z);
  if (c_dim_ > 0) parts.push_back(Normalize2ndMoment(embed_->forward(c)));
  auto x = parts.size() == 1 ? parts[0] : torch::cat(parts, 1);
  for (auto& layer : layers_) x = layer->forward(x);
  if (is_training()) {
    torch::NoGradGuard no_grad;
    w_avg.copy_(x.detach().mean(0).lerp(w_avg, w_avg_beta_));
  }
  if (psi != 1.0) x = w_avg.lerp(x, psi);
  return x;
}

// ---------------------------------------------------------------------------------------------
ModulatedConvImpl::ModulatedConvImpl(int in_channels, int out_channels, int w_dim, int resolution,
                                     int kernel, bool up, bool demodulate, bool activate,
                                     bool use_noise, double weight_init)
    : in_channels_(in_channels),
      resolution_(resolution),
      kernel_(kernel),
      up_(up),
      demodulate_(demodulate),
      activate_(activate),
      use_noise_(use_noise) {
  affine_ = register_module("affine", FullyConnected(w_dim, in_channels, false, 1.0, 1.0));
  weight = register_parameter(
      "weight", torch::randn({out_channels, in_channels, kernel, kernel}) * weight_init);
  bias = register_parameter("bias", torch::zeros({out_channels}));
  if (use_noise) {
    noise_strength = register_parameter("noise_strength", torch::zeros({}));
    noise_const = register_buffer("noise_const", torch::randn({resolution, resolution}));
  }
}

torch::Tensor ModulatedConvImpl::forward(const torch::Tensor& x_in, const torch::Tensor& w,
                                         const NoiseInput& noise_in) {
  const int64_t batch = x_in.size(0);
  const double weight_gain = 1.0 / std::sqrt(static_cast<double>(in_channels_ * kernel_ * kernel_));
  auto styles = affine_->forward(w);  // [B, in]
  auto x = up_ ? Upsample2x(x_in) : x_in;
  x = x * styles.view({batch, -1, 1, 1});
  auto y = F::conv2d(x, weight * weight_gain, F::Conv2dFuncOptions().padding(kernel_ / 2));
  if (demodulate_) {
    // dcoef[b, o] = rsqrt(sum_i,k (W[o,i,k] * gain * s[b,i])^2): one matmul for the whole batch.
    auto w2 = (weight * weight_gain).square().sum({2, 3});                      // [out, in]
    auto dcoefs = torch::rsqrt(torch::matmul(styles.square(), w2.t()) + 1e-8);  // [B, out]
    y = y * dcoefs.view({batch, -1, 1, 1});
  }
  if (use_noise_ && noise_in.mode != NoiseMode::kNone) {
    torch::Tensor noise;
    if (noise_in.mode == NoiseMode::kRandom) {
      const int64_t global = noise_in.global_batch > 0 ? noise_in.global_batch : batch;
      noise = torch::randn({global, 1, y.size(2), y.size(3)}, y.options())
                  .narrow(0, noise_in.offset, batch);
    } else {
      noise = noise_const.view({1, 1, resolution_, resolution_});
    }
    y = y + noise * noise_strength;
  }
  y = y + bias.view({1, -1, 1, 1});
  return activate_ ? LReluGain(y) : y;
}

// ---------------------------------------------------------------------------------------------
CrossAttentionImpl::CrossAttentionImpl(int channels, int cond_dim, int num_tokens, int num_heads)
    : channels_(channels), cond_dim_(cond_dim), num_tokens_(num_tokens), num_heads_(num_heads) {
  GH_CHECK_OPTION(num_tokens > 0 && cond_dim % num_tokens == 0, "attention_tokens",
                  "must divide w_dim (" + std::to_string(cond_dim) + ")");
  GH_CHECK_OPTION(num_heads > 0 && channels % num_heads == 0, "attention_heads",
                  "must divide the channels of every block (" + std::to_string(channels) + ")");
  const int token_dim = cond_dim / num_tokens;
  pos_embed_ = register_parameter("pos_embed", torch::randn({num_tokens, token_dim}));
  to_q_ = register_module("to_q", FullyConnected(channels, channels, false));
  to_k_ = register_module("to_k", FullyConnected(token_dim, channels, false, 1.0, 0.0, 1.0, false));
  to_v_ = register_module("to_v", FullyConnected(token_dim, channels, false));
  to_out_ = register_module("to_out", FullyConnected(channels, channels, false));
}

torch::Tensor CrossAttentionImpl::forward(const torch::Tensor& x, const torch::Tensor& cond) {
  const int64_t batch = x.size(0), height = x.size(2), width = x.size(3);
  const int64_t pixels = height * width;
  const int64_t head_dim = channels_ / num_heads_;
  const int64_t token_dim = cond_dim_ / num_tokens_;
  auto tokens = cond.view({batch, num_tokens_, token_dim}) + pos_embed_;
  auto tokens_flat = tokens.reshape({batch * num_tokens_, token_dim});
  // Queries from the per-pixel normalised features keep the softmax logits O(1).
  auto queries_in =
      Normalize2ndMoment(x).permute({0, 2, 3, 1}).reshape({batch * pixels, channels_});
  auto q = to_q_->forward(queries_in).view({batch, pixels, num_heads_, head_dim}).transpose(1, 2);
  auto k =
      to_k_->forward(tokens_flat).view({batch, num_tokens_, num_heads_, head_dim}).transpose(1, 2);
  auto v =
      to_v_->forward(tokens_flat).view({batch, num_tokens_, num_heads_, head_dim}).transpose(1, 2);
  auto logits = torch::matmul(q, k.transpose(-2, -1)) / std::sqrt(static_cast<double>(head_dim));
  auto attended = torch::matmul(torch::softmax(logits, -1), v);  // [B, heads, HW, hd]
  auto merged = attended.transpose(1, 2).reshape({batch * pixels, channels_});
  return to_out_->forward(merged).view({batch, height, width, channels_}).permute({0, 3, 1, 2});
}

// ---------------------------------------------------------------------------------------------
SynthesisNetworkImpl::SynthesisNetworkImpl(int w_dim, int resolution, int out_channels,
                                           int channel_base, int channel_max, bool use_noise,
                                           const CrossAttentionConfig& attention, double torgb_init)
    : resolution_(resolution), out_channels_(out_channels) {
  GH_CHECK_OPTION(resolution >= 4 && (resolution & (resolution - 1)) == 0, "texture_res",
                  "must be a power of two >= 4");
  const int c4 = ChannelsAt(channel_base, channel_max, 4);
  const_ = register_parameter("const", torch::randn({c4, 4, 4}));
  int in_channels = c4;
  int index = 0;
  for (int res = 4; res <= resolution; res *= 2, ++index) {
    const int channels = ChannelsAt(channel_base, channel_max, res);
    const std::string name = "b" + std::to_string(res);
    if (res > 4) {
      conv0_.push_back(register_module(
          name + "_conv0",
          ModulatedConv(in_channels, channels, w_dim, res, 3, true, true, true, use_noise)));
    }
    conv1_.push_back(
        register_module(name + "_conv1", ModulatedConv(res > 4 ? channels : c4, channels, w_dim,
                                                       res, 3, false, true, true, use_noise)));
    if (attention.num_tokens > 0) {
      attention_.push_back(register_module(
          name + "_attn",
          CrossAttention(channels, attention.cond_dim, attention.num_tokens, attention.num_heads)));
    }
    torgb_.push_back(
        register_module(name + "_torgb", ModulatedConv(channels, out_channels, w_dim, res, 1, false,
                                                       false, false, false, torgb_init)));
    in_channels = channels;
  }
}

torch::Tensor SynthesisNetworkImpl::forward(const torch::Tensor& w, const torch::Tensor& cond,
                                            const NoiseInput& noise_mode, double cfg_omega) {
  const int64_t batch = w.size(0);
  auto x = const_.unsqueeze(0).expand({batch, -1, -1, -1});
  torch::Tensor img;
  torch::Tensor null_cond;
  if (!attention_.empty() && cfg_omega != 1.0) null_cond = torch::zeros_like(cond);
  for (size_t i = 0; i < torgb_.size(); ++i) {
    if (i > 0) x = conv0_[i - 1]->forward(x, w, noise_mode);
    x = conv1_[i]->forward(x, w, noise_mode);
    if (!attention_.empty()) {
      if (cfg_omega == 1.0) {
        x = x + attention_[i]->forward(x, cond);
      } else if (cfg_omega == 0.0) {
        x = x + attention_[i]->forward(x, null_cond);
      } else {
        // Blend of the conditional and unconditional feature maps of this block (3DGH eq. 4).
        x = x + cfg_omega * attention_[i]->forward(x, cond) +
            (1.0 - cfg_omega) * attention_[i]->forward(x, null_cond);
      }
    }
    auto rgb = torgb_[i]->forward(x, w, noise_mode);
    img = img.defined() ? Upsample2x(img) + rgb : rgb;
  }
  return img;
}

// ---------------------------------------------------------------------------------------------
DiscriminatorImpl::DiscriminatorImpl(int resolution, int in_channels, int c_dim, int channel_base,
                                     int channel_max, int cmap_dim, int mbstd_group,
                                     int mapping_layers)
    : resolution_(resolution), cmap_dim_(cmap_dim), mbstd_group_(mbstd_group) {
  GH_CHECK_OPTION(resolution >= 8 && (resolution & (resolution - 1)) == 0, "image_res",
                  "must be a power of two >= 8");
  const double skip_gain = std::sqrt(0.5);
  from_rgb_ = register_module(
      "from_rgb", ConvLayer(in_channels, ChannelsAt(channel_base, channel_max, resolution), 1, true,
                            false, true));
  for (int res = resolution; res > 4; res /= 2) {
    const int cin = ChannelsAt(channel_base, channel_max, res);
    const int cout = ChannelsAt(channel_base, channel_max, res / 2);
    const std::string name = "b" + std::to_string(res);
    conv0_.push_back(register_module(name + "_conv0", ConvLayer(cin, cin, 3, true, false, true)));
    conv1_.push_back(
        register_module(name + "_conv1", ConvLayer(cin, cout, 3, true, true, true, skip_gain)));
    skip_.push_back(
        register_module(name + "_skip", ConvLayer(cin, cout, 1, false, true, false, skip_gain)));
  }
  const int c4 = ChannelsAt(channel_base, channel_max, 4);
  epi_conv_ = register_module("epi_conv", ConvLayer(c4 + 1, c4, 3, true, false, true));
  epi_fc_ = register_module("epi_fc", FullyConnected(c4 * 16, c4, true));
  epi_out_ = register_module("epi_out", FullyConnected(c4, cmap_dim, false));
  mapping_ = register_module("mapping",
                             MappingNetwork(0, c_dim, cmap_dim, 1, mapping_layers, 0.01, 0.998));
}

torch::Tensor DiscriminatorImpl::forward(const torch::Tensor& img, const torch::Tensor& c) {
  auto x = from_rgb_->forward(img);
  for (size_t i = 0; i < conv0_.size(); ++i) {
    auto y = skip_[i]->forward(x);
    x = conv1_[i]->forward(conv0_[i]->forward(x));
    x = y + x;
  }
  // Minibatch standard deviation over groups of samples (one extra feature channel).
  const int64_t batch = x.size(0), channels = x.size(1), h = x.size(2), w = x.size(3);
  int64_t group = std::min<int64_t>(mbstd_group_, batch);
  while (batch % group != 0) --group;
  auto y = x.reshape({-1, group, 1, channels, h, w});  // [batch / group, group, ...]
  y = y - y.mean(1, /*keepdim=*/true);
  y = (y.square().mean(1) + 1e-8).sqrt();  // [batch / group, 1, C, H, W]
  y = y.mean({2, 3, 4})
          .reshape({-1, 1, 1, 1, 1})
          .expand({-1, group, 1, h, w})
          .reshape({batch, 1, h, w});
  x = torch::cat({x, y}, 1);
  x = epi_conv_->forward(x);
  x = epi_fc_->forward(x.flatten(1));
  x = epi_out_->forward(x);
  auto cmap = mapping_->forward(torch::Tensor(), c);
  return (x * cmap).sum(1, /*keepdim=*/true) / std::sqrt(static_cast<double>(cmap_dim_));
}

}  // namespace gh::model
