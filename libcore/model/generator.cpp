#include "model/generator.h"

#include <cmath>

#include "base/camera.h"
#include "base/error.h"
#include "base/rng.h"
#include "geom/mesh_raster.h"
#include "splat/render.h"
#include "templates/texel_map.h"

namespace gh::model {

namespace F = torch::nn::functional;
using torch::indexing::Slice;

namespace {

constexpr double kCoverageMin = 0.99;  // GGHead keeps texels whose coverage exceeds this

double Logit(double p) { return std::log(p / (1.0 - p)); }

torch::Tensor MeshVerticesTensor(const TriMesh& mesh) {
  auto t = torch::empty({mesh.NumVertices(), 3}, torch::kFloat);
  auto a = t.accessor<float, 2>();
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    for (int k = 0; k < 3; ++k) a[v][k] = static_cast<float>(mesh.vertices(v, k));
  }
  return t;
}

torch::Tensor MeshFacesTensor(const TriMesh& mesh) {
  auto t = torch::empty({mesh.NumFaces(), 3}, torch::kLong);
  auto a = t.accessor<int64_t, 2>();
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    for (int k = 0; k < 3; ++k) a[f][k] = mesh.faces(f, k);
  }
  return t;
}

TexelSet MakeTexelSet(const TriMesh& mesh, int texture_res, const std::string& what) {
  if (!mesh.HasUvs()) throw InputError(what, "template mesh has no UV layout");
  const templates::TexelMap map = templates::BuildTexelMap(mesh, texture_res);
  // Surface area per texel of each triangle: 3D area / UV area / T^2 (the UV map's local scale).
  std::vector<double> texel_area_mm2(mesh.NumFaces(), 0.0);
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)).transpose();
    const Eigen::Vector3d e1 = mesh.vertices.row(mesh.faces(f, 1)).transpose() - a;
    const Eigen::Vector3d e2 = mesh.vertices.row(mesh.faces(f, 2)).transpose() - a;
    const Eigen::Vector2d ua = mesh.uvs.row(mesh.face_uvs(f, 0)).transpose();
    const Eigen::Vector2d u1 = mesh.uvs.row(mesh.face_uvs(f, 1)).transpose() - ua;
    const Eigen::Vector2d u2 = mesh.uvs.row(mesh.face_uvs(f, 2)).transpose() - ua;
    const double area3 = 0.5 * e1.cross(e2).norm() / (kWorldUnitsPerMm * kWorldUnitsPerMm);
    const double area_uv = 0.5 * std::abs(u1.x() * u2.y() - u1.y() * u2.x());
    texel_area_mm2[f] =
        area_uv > 1e-14 ? area3 / (area_uv * static_cast<double>(texture_res) * texture_res) : 0.0;
  }
  std::vector<int64_t> index, corners;
  std::vector<float> bary, uv, spacing;
  for (int r = 0; r < texture_res; ++r) {
    for (int c = 0; c < texture_res; ++c) {
      const size_t t = static_cast<size_t>(r) * texture_res + c;
      const int face = map.face[t];
      if (face < 0 || map.coverage[t] <= kCoverageMin) continue;
      index.push_back(static_cast<int64_t>(t));
      for (int k = 0; k < 3; ++k) {
        corners.push_back(mesh.faces(face, k));
        bary.push_back(map.bary[t * 3 + k]);
      }
      uv.push_back(static_cast<float>(2.0 * (c + 0.5) / texture_res - 1.0));
      uv.push_back(static_cast<float>(2.0 * (r + 0.5) / texture_res - 1.0));
      spacing.push_back(static_cast<float>(std::sqrt(texel_area_mm2[face])));
    }
  }
  const int64_t n = static_cast<int64_t>(index.size());
  if (n < 16) {
    throw InputError(what, "only " + std::to_string(n) + " texels of the " +
                               std::to_string(texture_res) +
                               "^2 texture are covered by the UV layout");
  }
  TexelSet set;
  set.texel_index = torch::tensor(index, torch::kLong);
  set.corner_ids = torch::tensor(corners, torch::kLong).view({n, 3});
  set.bary = torch::tensor(bary, torch::kFloat).view({n, 3});
  set.uv = torch::tensor(uv, torch::kFloat).view({n, 2});
  set.spacing_mm = torch::tensor(spacing, torch::kFloat);
  return set;
}

}  // namespace

torch::Tensor QuatMultiply(const torch::Tensor& a, const torch::Tensor& b) {
  auto aw = a.select(-1, 0), ax = a.select(-1, 1), ay = a.select(-1, 2), az = a.select(-1, 3);
  auto bw = b.select(-1, 0), bx = b.select(-1, 1), by = b.select(-1, 2), bz = b.select(-1, 3);
  return torch::stack(
      {aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
       aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw},
      -1);
}

torch::Tensor QuatFromMatrix(const torch::Tensor& m) {
  auto m00 = m.select(-2, 0).select(-1, 0), m01 = m.select(-2, 0).select(-1, 1);
  auto m02 = m.select(-2, 0).select(-1, 2), m10 = m.select(-2, 1).select(-1, 0);
  auto m11 = m.select(-2, 1).select(-1, 1), m12 = m.select(-2, 1).select(-1, 2);
  auto m20 = m.select(-2, 2).select(-1, 0), m21 = m.select(-2, 2).select(-1, 1);
  auto m22 = m.select(-2, 2).select(-1, 2);
  // Branch-free: magnitudes from the diagonal, signs from the antisymmetric part.
  auto w = 0.5 * (1.0 + m00 + m11 + m22).clamp_min(0.0).sqrt();
  auto x = torch::copysign(0.5 * (1.0 + m00 - m11 - m22).clamp_min(0.0).sqrt(), m21 - m12);
  auto y = torch::copysign(0.5 * (1.0 - m00 + m11 - m22).clamp_min(0.0).sqrt(), m02 - m20);
  auto z = torch::copysign(0.5 * (1.0 - m00 - m11 + m22).clamp_min(0.0).sqrt(), m10 - m01);
  return F::normalize(torch::stack({w, x, y, z}, -1), F::NormalizeFuncOptions().dim(-1));
}

torch::Tensor SurfaceFrameQuats(const torch::Tensor& vertices, const torch::Tensor& corner_ids) {
  torch::NoGradGuard no_grad;
  const int64_t batch = vertices.size(0), n = corner_ids.size(0);
  auto corners = vertices.index_select(1, corner_ids.flatten()).view({batch, n, 3, 3});
  auto e1 = corners.select(2, 1) - corners.select(2, 0);
  auto e2 = corners.select(2, 2) - corners.select(2, 0);
  auto opts = F::NormalizeFuncOptions().dim(-1).eps(1e-12);
  auto tangent = F::normalize(e1, opts);
  auto normal = F::normalize(torch::linalg_cross(e1, e2, -1), opts);
  auto bitangent = torch::linalg_cross(normal, tangent, -1);
  return QuatFromMatrix(torch::stack({tangent, bitangent, normal}, -1));
}

torch::Tensor TexelSurfacePoints(const torch::Tensor& vertices, const torch::Tensor& corner_ids,
                                 const torch::Tensor& bary) {
  const int64_t batch = vertices.size(0), n = corner_ids.size(0);
  auto corners = vertices.index_select(1, corner_ids.flatten()).view({batch, n, 3, 3});
  return (corners * bary.view({1, n, 3, 1})).sum(2);
}

std::pair<torch::Tensor, torch::Tensor> SplitCameraLabels(const torch::Tensor& labels) {
  const int64_t batch = labels.size(0);
  return {labels.index({Slice(), Slice(0, 16)}).reshape({batch, 4, 4}),
          labels.index({Slice(), Slice(16, 25)}).reshape({batch, 3, 3})};
}

GeneratorAssets BuildGeneratorAssets(const TriMesh& face_template, const TriMesh& hair_template,
                                     const HairBasis& hair, int texture_res,
                                     const std::string& what) {
  const int64_t v = hair_template.NumVertices();
  if (hair.mean.dim() != 2 || hair.mean.size(0) != v || hair.mean.size(1) != 3) {
    throw InputError(what, "hair PCA has " + std::to_string(hair.mean.size(0)) +
                               " vertices but the hair template has " + std::to_string(v));
  }
  if (hair.basis.dim() != 3 || hair.basis.size(1) != v ||
      hair.theta_scale.numel() != hair.basis.size(0)) {
    throw InputError(what, "hair PCA basis does not match its mean shape");
  }
  if (!hair.faces.defined() ||
      !torch::equal(hair.faces.to(torch::kLong), MeshFacesTensor(hair_template))) {
    throw InputError(what, "hair PCA faces differ from the hair template's (different topology)");
  }
  if (!torch::isfinite(hair.mean).all().item<bool>() ||
      !torch::isfinite(hair.basis).all().item<bool>()) {
    throw InputError(what, "hair PCA contains NaN or infinite values");
  }
  GeneratorAssets assets;
  assets.face_template = face_template;
  assets.hair_template = hair_template;
  assets.face_texels = MakeTexelSet(face_template, texture_res, what + " (face template)");
  assets.hair_texels = MakeTexelSet(hair_template, texture_res, what + " (hair template)");
  assets.hair = hair;
  return assets;
}

// ---------------------------------------------------------------------------------------------
GeneratorImpl::GeneratorImpl(const GeneratorConfig& config) : config_(config) { Build(); }

GeneratorImpl::GeneratorImpl(const GeneratorConfig& config, const GeneratorAssets& assets)
    : config_(config) {
  config_.face_vertices = assets.face_template.NumVertices();
  config_.face_faces = assets.face_template.NumFaces();
  config_.face_texels = static_cast<int>(assets.face_texels.texel_index.numel());
  config_.hair_vertices = assets.hair_template.NumVertices();
  config_.hair_faces = assets.hair_template.NumFaces();
  config_.hair_texels = static_cast<int>(assets.hair_texels.texel_index.numel());
  config_.pca_components = static_cast<int>(assets.hair.basis.size(0));
  Build();
  torch::NoGradGuard no_grad;
  face_vertices.copy_(MeshVerticesTensor(assets.face_template));
  face_faces.copy_(MeshFacesTensor(assets.face_template));
  hair_faces.copy_(MeshFacesTensor(assets.hair_template));
  hair_mean.copy_(assets.hair.mean);
  hair_basis.copy_(assets.hair.basis);
  theta_scale.copy_(assets.hair.theta_scale);
  face_texel_index.copy_(assets.face_texels.texel_index);
  face_corner_ids.copy_(assets.face_texels.corner_ids);
  face_bary.copy_(assets.face_texels.bary);
  face_uv.copy_(assets.face_texels.uv);
  hair_texel_index.copy_(assets.hair_texels.texel_index);
  hair_corner_ids.copy_(assets.hair_texels.corner_ids);
  hair_bary.copy_(assets.hair_texels.bary);
  hair_uv.copy_(assets.hair_texels.uv);
  face_frame_quats.copy_(SurfaceFrameQuats(face_vertices.unsqueeze(0), face_corner_ids)[0]);
  // Initial scales from the local texel spacing, so that neighbouring Gaussians overlap from the
  // start wherever the UV layout is sparse (the back of the head) as well as where it is dense.
  const double cap = config_.scale_cap_mm;
  auto resolve = [&](const torch::Tensor& spacing_mm, torch::Tensor& logit) {
    auto init = config_.scale_init_mm > 0.0 ? torch::full_like(spacing_mm, config_.scale_init_mm)
                                            : config_.scale_init_spacing * spacing_mm;
    auto ratio = init.clamp(0.01 * cap, 0.5 * cap) / cap;
    logit.copy_(torch::log(ratio / (1.0 - ratio)));
    return (ratio * cap).median().item<double>();
  };
  config_.face_scale_init_mm = resolve(assets.face_texels.spacing_mm, face_scale_logit);
  config_.hair_scale_init_mm = resolve(assets.hair_texels.spacing_mm, hair_scale_logit);
  // The UV layouts ride along for exports (ignored by the networks).
  auto uv_layout = [](const TriMesh& m, torch::Tensor* coords, torch::Tensor* index) {
    if (!m.HasUvs()) return;
    *coords = torch::empty({m.uvs.rows(), 2}, torch::kFloat64);
    *index = torch::empty({m.face_uvs.rows(), 3}, torch::kInt64);
    for (Eigen::Index i = 0; i < m.uvs.rows(); ++i)
      for (int k = 0; k < 2; ++k) (*coords)[i][k] = m.uvs(i, k);
    for (Eigen::Index f = 0; f < m.face_uvs.rows(); ++f)
      for (int k = 0; k < 3; ++k) (*index)[f][k] = static_cast<int64_t>(m.face_uvs(f, k));
  };
  uv_layout(assets.face_template, &face_uv_coords, &face_uv_index);
  uv_layout(assets.hair_template, &hair_uv_coords, &hair_uv_index);
}

void GeneratorImpl::Build() {
  const GeneratorConfig& c = config_;
  GH_CHECK_OPTION(c.w_dim > 0, "w_dim", "must be positive");
  GH_CHECK_OPTION(c.z_dim > 0 && c.z_dim <= kLatentDim, "z_dim",
                  "must lie in [1, " + std::to_string(kLatentDim) + "]");
  GH_CHECK_OPTION(c.scale_cap_mm > 0.0, "scale_cap_mm", "must be positive");
  GH_CHECK_OPTION(c.opacity_init > 0.0 && c.opacity_init < 1.0, "opacity_init",
                  "must lie in (0, 1)");
  GH_CHECK_OPTION(c.scale_init_spacing > 0.0, "scale_init_spacing", "must be positive");
  GH_CHECK_OPTION(c.scale_init_normal_ratio > 0.0 && c.scale_init_normal_ratio <= 1.0,
                  "scale_init_normal_ratio", "must lie in (0, 1]");
  GH_CHECK_OPTION(c.torgb_init > 0.0, "torgb_init", "must be positive");
  GH_CHECK_OPTION(c.pca_components > 0, "pca", "has no components");
  mapping = register_module("mapping", MappingNetwork(c.z_dim, kCameraLabelDim, c.w_dim, 2,
                                                      c.mapping_layers, c.mapping_lr_mult,
                                                      /*w_avg_beta=*/0.998, c.mapping_normalize_z));
  geom_hidden = register_module("geom_hidden", FullyConnected(c.w_dim, c.w_dim, true));
  // Small output weights: theta starts near 0, the PCA mean hair.
  geom_out =
      register_module("geom_out", FullyConnected(c.w_dim, c.pca_components, false, 1.0, 0.0, 0.1));
  g_face = register_module(
      "g_face", SynthesisNetwork(c.w_dim, c.texture_res, kTextureChannels, c.channel_base,
                                 c.channel_max, c.use_noise, CrossAttentionConfig{}, c.torgb_init));
  CrossAttentionConfig attention{c.w_dim, c.attention_tokens, c.attention_heads};
  g_hair = register_module(
      "g_hair", SynthesisNetwork(c.w_dim, c.texture_res, kTextureChannels, c.channel_base,
                                 c.channel_max, c.use_noise, attention, c.torgb_init));
  // GGHead's zero-initialised 1x1 layer on the position channels: offsets start exactly at 0.
  face_offset_head =
      register_module("face_offset_head", FullyConnected(3, 3, false, 1.0, 0.0, 0.0));
  hair_offset_head =
      register_module("hair_offset_head", FullyConnected(3, 3, false, 1.0, 0.0, 0.0));

  if (c.texture_bias) {
    const int64_t t = c.texture_res;
    face_texture_bias =
        register_parameter("face_texture_bias", torch::zeros({kTextureChannels, t, t}));
    hair_texture_bias =
        register_parameter("hair_texture_bias", torch::zeros({kTextureChannels, t, t}));
  }
  auto longs = torch::TensorOptions().dtype(torch::kLong);
  face_vertices = register_buffer("face_vertices", torch::zeros({c.face_vertices, 3}));
  face_faces = register_buffer("face_faces", torch::zeros({c.face_faces, 3}, longs));
  hair_faces = register_buffer("hair_faces", torch::zeros({c.hair_faces, 3}, longs));
  hair_mean = register_buffer("hair_mean", torch::zeros({c.hair_vertices, 3}));
  hair_basis = register_buffer("hair_basis", torch::zeros({c.pca_components, c.hair_vertices, 3}));
  theta_scale = register_buffer("theta_scale", torch::ones({c.pca_components}));
  face_texel_index = register_buffer("face_texel_index", torch::zeros({c.face_texels}, longs));
  face_corner_ids = register_buffer("face_corner_ids", torch::zeros({c.face_texels, 3}, longs));
  face_bary = register_buffer("face_bary", torch::zeros({c.face_texels, 3}));
  face_uv = register_buffer("face_uv", torch::zeros({c.face_texels, 2}));
  face_frame_quats = register_buffer("face_frame_quats", torch::zeros({c.face_texels, 4}));
  hair_texel_index = register_buffer("hair_texel_index", torch::zeros({c.hair_texels}, longs));
  hair_corner_ids = register_buffer("hair_corner_ids", torch::zeros({c.hair_texels, 3}, longs));
  hair_bary = register_buffer("hair_bary", torch::zeros({c.hair_texels, 3}));
  hair_uv = register_buffer("hair_uv", torch::zeros({c.hair_texels, 2}));
  face_scale_logit = register_buffer("face_scale_logit", torch::zeros({c.face_texels}));
  hair_scale_logit = register_buffer("hair_scale_logit", torch::zeros({c.hair_texels}));
}

std::pair<torch::Tensor, torch::Tensor> GeneratorImpl::Map(const torch::Tensor& z,
                                                           const torch::Tensor& c, double psi) {
  // Latents are the teacher's, kLatentDim wide; the mapping reads their first z_dim.
  if (z.dim() != 2 || z.size(1) < config_.z_dim)
    throw Error("Generator::Map: z must be [B, >= " + std::to_string(config_.z_dim) + "]");
  auto w = mapping->forward(z.narrow(1, 0, config_.z_dim), c, psi);
  return {w.index({Slice(), Slice(0, config_.w_dim)}),
          w.index({Slice(), Slice(config_.w_dim, 2 * config_.w_dim)})};
}

torch::Tensor GeneratorImpl::HairVertices(const torch::Tensor& theta) const {
  const int64_t batch = theta.size(0);
  return hair_mean.unsqueeze(0) +
         torch::matmul(theta, hair_basis.view({config_.pca_components, -1}))
             .view({batch, config_.hair_vertices, 3});
}

GaussianBatch GeneratorImpl::Activate(const torch::Tensor& texture,
                                      const torch::Tensor& texel_index,
                                      const torch::Tensor& surface_points,
                                      const torch::Tensor& frame_quats, FullyConnected& offset_head,
                                      double offset_clamp_mm,
                                      const torch::Tensor& scale_logit) const {
  const int64_t batch = texture.size(0), n = texel_index.size(0);
  auto raw = texture.flatten(2).index_select(2, texel_index).permute({0, 2, 1});  // [B,N,14]
  GaussianBatch g;
  auto offset_raw = offset_head->forward(raw.index({"...", Slice(0, 3)}).reshape({-1, 3}));
  // The paper clamps the absolute value of dp: per component, smoothly (tanh, as GGHead bounds its
  // offsets), so a diagonal offset may reach sqrt(3) * gamma from the surface.
  g.offsets = offset_clamp_mm * kWorldUnitsPerMm * torch::tanh(offset_raw.view({batch, n, 3}));
  g.means = surface_points + g.offsets;
  // Rotation relative to the surface frame; raw 0 is the frame itself.
  auto identity = torch::tensor({1.0f, 0.0f, 0.0f, 0.0f}, raw.options());
  auto local = F::normalize(raw.index({"...", Slice(3, 7)}) + identity,
                            F::NormalizeFuncOptions().dim(-1).eps(1e-8));
  g.quats = QuatMultiply(frame_quats.expand({batch, n, 4}), local);
  // Scales bounded by the cap (sigmoid), log-linear in the raw value far below it.
  const double cap = config_.scale_cap_mm;
  // The initial logit per axis; the frame's third axis is the normal (SurfaceFrameQuats), whose
  // initial scale is scale_init_normal_ratio times the tangent one.
  auto init_logit = scale_logit.view({1, n, 1});
  if (config_.scale_init_normal_ratio != 1.0) {
    auto normal = torch::logit(config_.scale_init_normal_ratio * torch::sigmoid(scale_logit));
    init_logit = torch::stack({scale_logit, scale_logit, normal}, -1).unsqueeze(0);
  }
  auto scale_mm = cap * torch::sigmoid(raw.index({"...", Slice(7, 10)}) + init_logit);
  g.scales = scale_mm * kWorldUnitsPerMm;
  // Colours in (0, 1), unclamped: the old clamp behind a 1.002-scaled tanh gave every texel past
  // |raw| 3.45 an exactly zero gradient, and a branch whose texels all cross it never learns a
  // colour again (issue 21). float's tanh still rounds to +-1 from |raw| ~9 on.
  g.rgb = 0.5 + 0.5 * torch::tanh(raw.index({"...", Slice(10, 13)}));
  // The opacity keeps its clamp, and with it a zero gradient past raw ~+-6.9 (13-19 % of the quick
  // profile's Gaussians sit at exactly 1). A plain sigmoid was measured (quick, 256 held-out seeds
  // x 1 camera): hair luma corr 0.699 vs 0.686, but face luma 0.956 vs 0.966, face colour
  // error/spread 0.375 vs 0.336, mIoU 0.784 vs 0.800; so not adopted.
  g.opacities = (1.002 * torch::sigmoid(raw.select(-1, 13) + Logit(config_.opacity_init)) - 0.001)
                    .clamp(0.0, 1.0);
  return g;
}

torch::Tensor GeneratorImpl::Theta(const torch::Tensor& w_hair) {
  return geom_out->forward(geom_hidden->forward(w_hair)) * theta_scale;
}

GeneratorOutput GeneratorImpl::Synthesize(const torch::Tensor& w_hair, const torch::Tensor& w_face,
                                          const SynthesisControl& control) {
  const int64_t batch = w_hair.size(0);
  auto theta = Theta(w_hair);
  auto hair_cond = w_face;
  if (control.drop_face.defined()) {
    hair_cond = torch::where(control.drop_face.view({batch, 1}), torch::zeros_like(w_face), w_face);
  }
  const NoiseInput noise(control.noise_mode, control.noise_offset, control.noise_batch);
  auto face_texture = g_face->forward(w_face, torch::Tensor(), noise);
  auto hair_texture = g_hair->forward(w_hair, hair_cond, noise, control.cfg_omega);
  if (config_.texture_bias) {
    face_texture = face_texture + face_texture_bias;
    hair_texture = hair_texture + hair_texture_bias;
  }
  GeneratorOutput out = FromTextures(face_texture, hair_texture, theta);
  out.w_hair = w_hair;
  out.w_face = w_face;
  return out;
}

GeneratorOutput GeneratorImpl::FromTextures(const torch::Tensor& face_texture,
                                            const torch::Tensor& hair_texture,
                                            const torch::Tensor& theta) {
  GeneratorOutput out;
  const int64_t batch = face_texture.size(0);
  out.theta = theta;
  out.hair_vertices = HairVertices(theta);
  out.face_texture = face_texture;
  out.hair_texture = hair_texture;
  auto face_points = TexelSurfacePoints(face_vertices.unsqueeze(0), face_corner_ids, face_bary)
                         .expand({batch, -1, -1});
  out.face = Activate(face_texture, face_texel_index, face_points, face_frame_quats.unsqueeze(0),
                      face_offset_head, config_.face_offset_clamp_mm, face_scale_logit);
  auto hair_points = TexelSurfacePoints(out.hair_vertices, hair_corner_ids, hair_bary);
  auto hair_frames = SurfaceFrameQuats(out.hair_vertices, hair_corner_ids);
  out.hair = Activate(hair_texture, hair_texel_index, hair_points, hair_frames, hair_offset_head,
                      config_.hair_offset_clamp_mm, hair_scale_logit);
  return out;
}

// ---------------------------------------------------------------------------------------------
RenderedBatch RenderGenerated(const Generator& generator, const GeneratorOutput& out,
                              const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                              int resolution, bool mesh_labels) {
  const int64_t batch = out.face.means.size(0);
  const int64_t nf = out.face.means.size(1), nh = out.hair.means.size(1);
  auto opts = out.face.means.options();
  // Per-Gaussian features: RGB, one-hot segmentation (face [0,1,0], hair [0,0,1]), texel uv.
  auto seg_face = torch::tensor({0.0f, 1.0f, 0.0f}, opts).expand({batch, nf, 3});
  auto seg_hair = torch::tensor({0.0f, 0.0f, 1.0f}, opts).expand({batch, nh, 3});
  auto face_features = torch::cat(
      {out.face.rgb, seg_face, generator->face_uv.unsqueeze(0).expand({batch, nf, 2})}, -1);
  auto hair_features = torch::cat(
      {out.hair.rgb, seg_hair, generator->hair_uv.unsqueeze(0).expand({batch, nh, 2})}, -1);
  // White behind RGB and uv (GGHead's uv TV un-blends against white), background label [1,0,0].
  auto background =
      torch::tensor({1.0f, 1.0f, 1.0f, 1.0f, 0.0f, 0.0f, 1.0f, 1.0f}, opts).expand({batch, 8});
  splat::RasterSettings settings;
  settings.width = resolution;
  settings.height = resolution;
  auto render = splat::RenderGaussians(torch::cat({out.face.means, out.hair.means}, 1),
                                       torch::cat({out.face.quats, out.hair.quats}, 1),
                                       torch::cat({out.face.scales, out.hair.scales}, 1),
                                       torch::cat({out.face.opacities, out.hair.opacities}, 1),
                                       torch::cat({face_features, hair_features}, 1).contiguous(),
                                       world_from_cam.contiguous(), k_norm.contiguous(),
                                       background.contiguous(), settings);
  auto features = render.features.permute({0, 3, 1, 2});  // [B,8,H,W]
  RenderedBatch r;
  r.rgb = features.index({Slice(), Slice(0, 3)});
  r.seg = features.index({Slice(), Slice(3, 6)});
  r.mask = render.alpha.unsqueeze(1);
  r.depth = render.depth.unsqueeze(1);
  r.uv = (features.index({Slice(), Slice(6, 8)}) - (1.0 - r.mask)) / r.mask.clamp_min(0.05);
  if (mesh_labels) {
    r.mesh_labels =
        RenderHeadMeshLabels(generator, out.hair_vertices, world_from_cam, k_norm, resolution);
  }
  return r;
}

torch::Tensor RenderHeadMeshLabels(const Generator& generator, const torch::Tensor& hair_vertices,
                                   const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                                   int resolution) {
  const int64_t batch = hair_vertices.size(0);
  std::vector<geom::LabelMesh> meshes;
  meshes.push_back({generator->face_vertices.unsqueeze(0).expand({batch, -1, -1}).contiguous(),
                    generator->face_faces, 1.0f});
  meshes.push_back({hair_vertices, generator->hair_faces, 2.0f});
  return geom::RenderMeshLabels(meshes, world_from_cam, k_norm, resolution, resolution);
}

}  // namespace gh::model
