#pragma once
// StyleGAN2 building blocks in LibTorch (after NVlabs/stylegan2-ada-pytorch training/networks.py,
// re-written): equalised learning rate layers, the camera-conditioned mapping network, modulated
// convolution with demodulation, noise, 2x upsampling, ToRGB skip outputs, the cross-attention that
// injects w_face into G_hair (3DGH eq. 3) with its classifier-free-guidance blend, and the ResNet
// discriminator with minibatch standard deviation and camera projection conditioning.
#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

namespace gh::model {

// x * rsqrt(mean(x^2) + eps) over dim 1 (StyleGAN's normalize_2nd_moment).
torch::Tensor Normalize2ndMoment(const torch::Tensor& x);
// Leaky ReLU 0.2 with StyleGAN's gain sqrt(2).
torch::Tensor LReluGain(const torch::Tensor& x);
// 2x upsampling with the separable [1,3,3,1] FIR filter. Bilinear interpolation with
// align_corners = false is exactly that filter on a zero-stuffed signal (borders replicated).
torch::Tensor Upsample2x(const torch::Tensor& x);
// Separable Gaussian blur of an NCHW tensor (sigma in pixels; identity when sigma <= 0).
torch::Tensor GaussianBlur(const torch::Tensor& x, double sigma_px);

// Fully connected layer with equalised learning rate: weights stored N(0, 1) / lr_mult, scaled at
// run time by lr_mult / sqrt(fan_in), so Adam's step is the same for every layer.
class FullyConnectedImpl : public torch::nn::Module {
 public:
  // use_bias = false: no bias parameter (attention keys, where a bias only shifts every logit of
  // a query alike, so its gradient is rounding noise that Adam would amplify into steps).
  FullyConnectedImpl(int in_features, int out_features, bool lrelu, double lr_mult = 1.0,
                     double bias_init = 0.0, double weight_init = 1.0, bool use_bias = true);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;

 private:
  double weight_gain_, bias_gain_;
  bool lrelu_, use_bias_;
};
TORCH_MODULE(FullyConnected);

// Convolution with equalised learning rate (discriminator): optional 2x average-pool downsampling
// after the convolution, optional bias, lrelu or linear.
class ConvLayerImpl : public torch::nn::Module {
 public:
  ConvLayerImpl(int in_channels, int out_channels, int kernel, bool lrelu, bool down, bool bias,
                double gain = 1.0);
  torch::Tensor forward(const torch::Tensor& x);
  torch::Tensor weight, bias;

 private:
  int kernel_;
  bool lrelu_, down_, has_bias_;
  double weight_gain_, gain_;
};
TORCH_MODULE(ConvLayer);

// Mapping network: (z, camera label) -> w. z (unless normalize_z is off) and the embedded camera
// are each normalised to unit second moment and concatenated; `num_layers` lrelu FC layers with
// lr multiplier `lr_mult` (StyleGAN: 0.01). The output holds `num_outputs` w vectors side by side
// ([B, num_outputs * w_dim]). Tracks w_avg (beta 0.998) in training mode for truncation. z_dim = 0
// gives a camera-only mapping (the discriminator's).
class MappingNetworkImpl : public torch::nn::Module {
 public:
  MappingNetworkImpl(int z_dim, int c_dim, int w_dim, int num_outputs, int num_layers,
                     double lr_mult = 0.01, double w_avg_beta = 0.998, bool normalize_z = true);
  // psi < 1 moves w toward w_avg (truncation trick); psi = 1 leaves it unchanged.
  torch::Tensor forward(const torch::Tensor& z, const torch::Tensor& c, double psi = 1.0);
  int OutDim() const { return w_dim_ * num_outputs_; }
  torch::Tensor w_avg;

 private:
  int z_dim_, c_dim_, w_dim_, num_outputs_;
  double w_avg_beta_;
  bool normalize_z_;
  FullyConnected embed_{nullptr};
  std::vector<FullyConnected> layers_;
};
TORCH_MODULE(MappingNetwork);

enum class NoiseMode { kRandom, kConst, kNone };

// Noise of the synthesis layers. global_batch = 0: as many noise images as the batch.
struct NoiseInput {
  NoiseMode mode = NoiseMode::kRandom;
  int64_t offset = 0;        // first row of the global batch that this batch holds
  int64_t global_batch = 0;  // samples of the global batch (0 = this batch)
  NoiseInput(NoiseMode m = NoiseMode::kRandom, int64_t o = 0, int64_t g = 0)  // NOLINT
      : mode(m), offset(o), global_batch(g) {}
};

// Modulated 3x3 (or 1x1) convolution: style = affine(w) (bias init 1), weights scaled per input
// channel by the style, demodulated per output channel; noise with a learned strength (init 0),
// bias and lrelu. Computed in the non-fused form (scale activations, shared conv, rescale), which
// is the faster one for batches on a CPU.
class ModulatedConvImpl : public torch::nn::Module {
 public:
  // weight_init scales the initial weights (ToRGB layers of the Gaussian textures start small).
  ModulatedConvImpl(int in_channels, int out_channels, int w_dim, int resolution, int kernel,
                    bool up, bool demodulate, bool activate, bool use_noise,
                    double weight_init = 1.0);
  // Random noise is drawn for `noise.global_batch` samples and rows noise.offset .. offset + B
  // are used, so a data-parallel slice sees the noise of the same samples of one global batch.
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& w, const NoiseInput& noise);
  torch::Tensor weight, bias, noise_strength, noise_const;

 private:
  FullyConnected affine_{nullptr};
  int in_channels_, resolution_, kernel_;
  bool up_, demodulate_, activate_, use_noise_;
};
TORCH_MODULE(ModulatedConv);

// Cross-attention from feature map queries into tokens of a condition vector (3DGH eq. 3):
// the condition [B, cond_dim] is split into `num_tokens` tokens with learned position embeddings,
// projected to keys and values; `num_heads` heads; the output projection is added to x.
// A zero condition (CFG's null condition) leaves only the position embeddings.
class CrossAttentionImpl : public torch::nn::Module {
 public:
  CrossAttentionImpl(int channels, int cond_dim, int num_tokens, int num_heads);
  // x: [B, C, H, W], cond: [B, cond_dim] -> the residual to add to x ([B, C, H, W]).
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& cond);
  int num_tokens() const { return num_tokens_; }

 private:
  int channels_, cond_dim_, num_tokens_, num_heads_;
  torch::Tensor pos_embed_;
  FullyConnected to_q_{nullptr}, to_k_{nullptr}, to_v_{nullptr}, to_out_{nullptr};
};
TORCH_MODULE(CrossAttention);

// Cross-attention settings of a synthesis network (num_tokens = 0 disables it).
struct CrossAttentionConfig {
  int cond_dim = 0;
  int num_tokens = 0;
  int num_heads = 1;
};

// Synthesis network: 4x4 learned constant, one block per resolution up to `resolution`, each
// block conv0 (2x up) + conv1 (+ cross-attention) + ToRGB with skip output (img = up(img) + rgb).
// Channels per resolution: min(channel_base / res, channel_max).
class SynthesisNetworkImpl : public torch::nn::Module {
 public:
  // torgb_init scales the initial ToRGB weights (1 = StyleGAN's N(0, 1)).
  SynthesisNetworkImpl(int w_dim, int resolution, int out_channels, int channel_base,
                       int channel_max, bool use_noise, const CrossAttentionConfig& attention,
                       double torgb_init = 1.0);
  // w: [B, w_dim] broadcast to every layer. cond: [B, cond_dim] (ignored when attention is off).
  // cfg_omega blends per block x + omega * CA(x, cond) + (1 - omega) * CA(x, 0); omega = 1 is
  // the plain conditional network used in training, omega = 0 ignores cond entirely.
  torch::Tensor forward(const torch::Tensor& w, const torch::Tensor& cond, const NoiseInput& noise,
                        double cfg_omega = 1.0);
  int resolution() const { return resolution_; }
  bool has_attention() const { return !attention_.empty(); }

 private:
  int resolution_, out_channels_;
  torch::Tensor const_;
  std::vector<ModulatedConv> conv0_, conv1_, torgb_;
  std::vector<CrossAttention> attention_;
};
TORCH_MODULE(SynthesisNetwork);

// StyleGAN2 ResNet discriminator on `in_channels` image channels, conditioned on the camera label
// by projection onto a mapped camera embedding (cmap_dim), minibatch std in the epilogue. The
// minibatch-std groups are runs of consecutive samples (StyleGAN strides them), so a data-parallel
// slice whose size is a multiple of the group sees the groups of the global batch.
class DiscriminatorImpl : public torch::nn::Module {
 public:
  DiscriminatorImpl(int resolution, int in_channels, int c_dim, int channel_base, int channel_max,
                    int cmap_dim, int mbstd_group, int mapping_layers);
  // img: [B, in_channels, R, R] in [-1, 1]; c: [B, c_dim] -> logits [B, 1].
  torch::Tensor forward(const torch::Tensor& img, const torch::Tensor& c);

 private:
  int resolution_, cmap_dim_, mbstd_group_;
  ConvLayer from_rgb_{nullptr};
  std::vector<ConvLayer> conv0_, conv1_, skip_;
  ConvLayer epi_conv_{nullptr};
  FullyConnected epi_fc_{nullptr}, epi_out_{nullptr};
  MappingNetwork mapping_{nullptr};
};
TORCH_MODULE(Discriminator);

// Channels at a resolution: min(channel_base / res, channel_max), at least 1.
int ChannelsAt(int channel_base, int channel_max, int resolution);

}  // namespace gh::model
