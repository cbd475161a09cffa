#pragma once
// The 3DGH generator: mapping f (z, camera) -> (w_hair, w_face); f_geom: w_hair -> 32 PCA
// coefficients theta -> hair mesh M(theta); G_face and G_hair synthesise 14-channel Gaussian
// textures (offset 3, rotation 4, scale 3, colour 3, opacity 1) on the face and hair templates' UV
// layouts; Gaussians are spawned on the face template and on the deformed hair mesh and rendered
// together with the Gaussian splatter (RGB, mask, 3-channel segmentation, uv for the TV loss); the
// meshes are rendered with labels 1 (face) / 2 (hair) by the mesh label rasterizer.
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>

#include "base/mesh.h"
#include "model/stylegan.h"

namespace gh::model {

constexpr int kTextureChannels = 14;  // offset 3, rotation 4, scale 3, colour 3, opacity 1
constexpr int kCameraLabelDim = 25;

// Architecture and Gaussian activations (stored in every snapshot).
struct GeneratorConfig {
  int z_dim = 512;                     // latent dimensions
  int w_dim = 512;                     // dimensions of each of w_hair and w_face
  int mapping_layers = 2;              // FC layers of the mapping network (EG3D / GGHead: 2)
  double mapping_lr_mult = 0.01;       // learning-rate multiplier of the mapping (StyleGAN: 0.01)
  bool mapping_normalize_z = true;     // z to unit 2nd moment first (StyleGAN); off keeps |z|
  int geom_layers = 2;                 // FC layers of f_geom (w_hair -> theta)
  int texture_res = 256;               // texels per side of both Gaussian textures
  int channel_base = 32768;            // synthesis channels at resolution r: min(base / r, max)
  int channel_max = 512;               // synthesis channel cap
  bool use_noise = true;               // per-pixel noise inputs in the synthesis layers
  bool texture_bias = false;           // learned raw texture added to both G outputs
  int attention_tokens = 16;           // tokens w_face is split into (w_dim must be divisible)
  int attention_heads = 4;             // attention heads (must divide every block's channels)
  double face_offset_clamp_mm = 40.0;  // mm, bound of each face Gaussian's offset from the surface
  double hair_offset_clamp_mm = 20.0;  // mm, bound for the hair Gaussians (the mesh deforms)
  double scale_cap_mm = 10.0;          // mm, largest scale the activation can produce
  double scale_init_mm = 0.0;          // mm, initial scale; 0 = scale_init_spacing x local spacing
  double scale_init_spacing = 0.7;     // initial scale per texel spacing (0.7 leaves no gaps)
  // Initial scale along the surface normal per initial tangent scale: below 1 the Gaussians start
  // as discs on the surface, so that seen edge-on at a silhouette they do not reach past it.
  double scale_init_normal_ratio = 1.0;
  double opacity_init = 0.5;  // initial opacity of every Gaussian
  // Initial ToRGB weights of both synthesis networks relative to StyleGAN's N(0, 1): small raw
  // textures start every Gaussian at its initial scale, opacity and grey, with no saturated
  // tanh / sigmoid activations and no random tiny or huge Gaussians.
  double torgb_init = 0.1;
  // Resolved initial scales (mm), filled in when the generator is first built.
  double face_scale_init_mm = 0.0, hair_scale_init_mm = 0.0;
  // Sizes of the assets (filled in when the generator is built; checked when loading).
  int face_vertices = 0, face_faces = 0, face_texels = 0;
  int hair_vertices = 0, hair_faces = 0, hair_texels = 0, pca_components = 0;
};
NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(
    GeneratorConfig, z_dim, w_dim, mapping_layers, mapping_lr_mult, mapping_normalize_z,
    geom_layers, texture_res, channel_base, channel_max, use_noise, texture_bias, attention_tokens,
    attention_heads, face_offset_clamp_mm, hair_offset_clamp_mm, scale_cap_mm, scale_init_mm,
    scale_init_spacing, scale_init_normal_ratio, opacity_init, torgb_init, face_scale_init_mm,
    hair_scale_init_mm, face_vertices, face_faces, face_texels, hair_vertices, hair_faces,
    hair_texels, pca_components)

// The linear hair model M(theta) = mean + sum_k theta_k basis_k (basis_k = sigma X_k).
struct HairBasis {
  torch::Tensor mean;         // [V,3] world units
  torch::Tensor basis;        // [K,V,3] world units per unit of theta
  torch::Tensor theta_scale;  // [K] typical |theta_k| (sqrt of the PCA variance), f_geom's unit
  torch::Tensor faces;        // [F,3] int64, must equal the hair template's faces
};

// Texels of one template that carry a Gaussian (covered texels, texel order).
struct TexelSet {
  torch::Tensor texel_index;  // [N] int64, flat index r * T + c into the texture
  torch::Tensor corner_ids;   // [N,3] int64, vertex ids of the triangle the texel lies in
  torch::Tensor bary;         // [N,3] barycentrics in that triangle
  torch::Tensor uv;           // [N,2] texel centre uv mapped to [-1, 1] (uv TV colours)
  torch::Tensor spacing_mm;   // [N] local texel spacing on the surface: sqrt(area per texel), mm
};

// Everything the generator needs besides its weights; all of it is stored in snapshots.
struct GeneratorAssets {
  TriMesh face_template;  // positions + faces used; UVs define the face texels
  TriMesh hair_template;  // topology of every M(theta); UVs define the hair texels
  TexelSet face_texels, hair_texels;
  HairBasis hair;
};

// Builds texel sets from the templates' UV layouts (coverage > 0.99) and checks that the hair
// template and the PCA basis share one topology. Throws InputError naming `what` on mismatch.
GeneratorAssets BuildGeneratorAssets(const TriMesh& face_template, const TriMesh& hair_template,
                                     const HairBasis& hair, int texture_res,
                                     const std::string& what);

// Activated Gaussians of one branch ([B, N, ...], world units).
struct GaussianBatch {
  torch::Tensor means;      // [B,N,3] surface point + offset
  torch::Tensor offsets;    // [B,N,3] offset from the surface point
  torch::Tensor quats;      // [B,N,4] unit, w x y z, world frame
  torch::Tensor scales;     // [B,N,3] standard deviations
  torch::Tensor opacities;  // [B,N]
  torch::Tensor rgb;        // [B,N,3] in [0, 1]
};

struct GeneratorOutput {
  torch::Tensor w_hair, w_face;              // [B, w_dim]
  torch::Tensor theta;                       // [B, K]
  torch::Tensor hair_vertices;               // [B, V_hair, 3]
  torch::Tensor face_texture, hair_texture;  // [B, 14, T, T] raw (before activations)
  GaussianBatch face, hair;
};

struct SynthesisControl {
  NoiseMode noise_mode = NoiseMode::kRandom;
  // Data-parallel slices: random noise drawn for noise_batch samples, rows noise_offset.. used.
  int64_t noise_offset = 0, noise_batch = 0;
  double cfg_omega = 1.0;   // CFG factor of the hair branch's cross-attention (1 = conditional)
  torch::Tensor drop_face;  // optional [B] bool: replace w_face by zeros in G_hair (CFG training)
};

class GeneratorImpl : public torch::nn::Module {
 public:
  GeneratorImpl(const GeneratorConfig& config, const GeneratorAssets& assets);
  // Buffers of the sizes recorded in `config`, zero-filled: the shape to load a snapshot into.
  explicit GeneratorImpl(const GeneratorConfig& config);

  // (z [B, z_dim], camera label [B, 25]) -> (w_hair, w_face), with truncation psi.
  std::pair<torch::Tensor, torch::Tensor> Map(const torch::Tensor& z, const torch::Tensor& c,
                                              double psi = 1.0);
  GeneratorOutput Synthesize(const torch::Tensor& w_hair, const torch::Tensor& w_face,
                             const SynthesisControl& control);
  GeneratorOutput forward(const torch::Tensor& z, const torch::Tensor& c, double psi,
                          const SynthesisControl& control) {
    auto [w_hair, w_face] = Map(z, c, psi);
    return Synthesize(w_hair, w_face, control);
  }
  // The Gaussians of raw textures [B, 14, T, T] and hair coefficients theta [B, K] (the second
  // half of Synthesize; bench/fit_textures fits textures directly through it).
  GeneratorOutput FromTextures(const torch::Tensor& face_texture, const torch::Tensor& hair_texture,
                               const torch::Tensor& theta);
  // theta -> hair vertices [B, V, 3] (differentiable).
  torch::Tensor HairVertices(const torch::Tensor& theta) const;
  // f_geom: w_hair [B, w_dim] -> blend shape coefficients theta [B, K].
  torch::Tensor Theta(const torch::Tensor& w_hair);

  const GeneratorConfig& config() const { return config_; }

  // Modules, public so that tests and the trainer can reach each parameter group.
  MappingNetwork mapping{nullptr};
  FullyConnected geom_hidden{nullptr}, geom_out{nullptr};
  SynthesisNetwork g_face{nullptr}, g_hair{nullptr};
  FullyConnected face_offset_head{nullptr}, hair_offset_head{nullptr};

  // Asset buffers (saved with the weights).
  torch::Tensor face_vertices, face_faces, hair_faces, hair_mean, hair_basis, theta_scale;
  torch::Tensor face_texel_index, face_corner_ids, face_bary, face_uv, face_frame_quats;
  torch::Tensor hair_texel_index, hair_corner_ids, hair_bary, hair_uv;
  // The templates' UV layouts, for exported meshes: uv [U,2] float64 and the uv index of each face
  // corner [F,3] int64. Not module buffers (the weights and older snapshots stay as they are):
  // snapshots hold them as entries of their own. Undefined when unknown.
  torch::Tensor face_uv_coords, face_uv_index, hair_uv_coords, hair_uv_index;
  // Per-texel initial scale as a logit of scale / scale_cap ([N]).
  torch::Tensor face_scale_logit, hair_scale_logit;
  // Learned raw textures [14, T, T] added to the synthesis outputs (undefined unless texture_bias),
  // zero at the start. The mean head's texels are then free parameters, which fit as fast as an
  // optimised 3DGS scene, while a synthesis network fits fine detail slowly (its spectral bias);
  // the network is left to learn what the latent changes. bench/fit_textures, one teacher image,
  // 300 steps: RGB L1 0.034 through the network alone, 0.017 with the bias, 0.010 free textures.
  torch::Tensor face_texture_bias, hair_texture_bias;

 private:
  GaussianBatch Activate(const torch::Tensor& texture, const torch::Tensor& texel_index,
                         const torch::Tensor& surface_points, const torch::Tensor& frame_quats,
                         FullyConnected& offset_head, double offset_clamp_mm,
                         const torch::Tensor& scale_logit) const;
  void Build();
  GeneratorConfig config_;
};
TORCH_MODULE(Generator);

// Rendered channels of a generated batch.
struct RenderedBatch {
  torch::Tensor rgb;          // [B,3,H,W] in [0, 1], white background
  torch::Tensor mask;         // [B,1,H,W] accumulated opacity
  torch::Tensor seg;          // [B,3,H,W] background / face / hair, sums to 1 per pixel
  torch::Tensor uv;           // [B,2,H,W] un-blended texel uv (valid where mask > 0)
  torch::Tensor depth;        // [B,1,H,W] expected camera z / alpha (0 where nothing is seen)
  torch::Tensor mesh_labels;  // [B,H,W] 0 / 1 face / 2 hair mesh render (if requested)
};

// Renders the Gaussians of both branches together from cameras world_from_cam [B,4,4] and
// k_norm [B,3,3]; with mesh_labels also the label render of the face and hair meshes.
RenderedBatch RenderGenerated(const Generator& generator, const GeneratorOutput& out,
                              const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                              int resolution, bool mesh_labels);
// The label render of the face template (label 1) and the hair mesh (label 2) [B,H,W], the
// target of the mesh segmentation loss; hair_vertices [B, V, 3].
torch::Tensor RenderHeadMeshLabels(const Generator& generator, const torch::Tensor& hair_vertices,
                                   const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                                   int resolution);

// Quaternion helpers (w x y z), batched over leading dimensions.
torch::Tensor QuatMultiply(const torch::Tensor& a, const torch::Tensor& b);
torch::Tensor QuatFromMatrix(const torch::Tensor& rotation /*[...,3,3]*/);
// Per-texel surface frame (columns: first edge, bitangent, normal of the texel's triangle) as
// quaternions [B,N,4]; corner_ids [N,3] are the triangle's vertex ids. No gradient (a frame).
torch::Tensor SurfaceFrameQuats(const torch::Tensor& vertices /*[B,V,3]*/,
                                const torch::Tensor& corner_ids /*[N,3] int64*/);
// Bary-weighted surface points of texels: vertices [B,V,3] -> [B,N,3] (differentiable).
torch::Tensor TexelSurfacePoints(const torch::Tensor& vertices, const torch::Tensor& corner_ids,
                                 const torch::Tensor& bary);

// Splits a [B,25] camera label batch into world_from_cam [B,4,4] and k_norm [B,3,3].
std::pair<torch::Tensor, torch::Tensor> SplitCameraLabels(const torch::Tensor& labels);

}  // namespace gh::model
