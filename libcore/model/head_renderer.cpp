#include "model/head_renderer.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <sstream>

#include "base/error.h"
#include "base/raster.h"
#include "base/rng.h"
#include "base/torch_device.h"
#include "model/train.h"
#include "splat/render.h"

namespace gh::model {

using torch::indexing::Slice;

namespace {

torch::Tensor CameraTensors(const std::vector<Camera>& cameras, bool world_from_cam) {
  const int64_t n = static_cast<int64_t>(cameras.size());
  torch::Tensor t = world_from_cam ? torch::empty({n, 4, 4}) : torch::empty({n, 3, 3});
  auto a = t.accessor<float, 3>();
  for (int64_t i = 0; i < n; ++i) {
    const int d = world_from_cam ? 4 : 3;
    for (int r = 0; r < d; ++r)
      for (int c = 0; c < d; ++c)
        a[i][r][c] = static_cast<float>(world_from_cam ? cameras[i].world_from_cam(r, c)
                                                       : cameras[i].k_norm(r, c));
  }
  return t;
}

Image TensorToImage(const torch::Tensor& chw) {
  torch::Tensor t = chw.detach().to(torch::kCPU, torch::kFloat32).permute({1, 2, 0}).contiguous();
  Image img(static_cast<int>(t.size(1)), static_cast<int>(t.size(0)), static_cast<int>(t.size(2)));
  std::copy(t.data_ptr<float>(), t.data_ptr<float>() + t.numel(), img.data.begin());
  return img;
}

}  // namespace

std::vector<double> ParseNumberList(const std::string& text, const std::string& field) {
  std::vector<double> values;
  std::stringstream ss(text);
  ss.imbue(std::locale::classic());
  std::string item;
  while (std::getline(ss, item, ',')) {
    size_t pos = 0;
    double v = 0;
    try {
      v = std::stod(item, &pos);
    } catch (...) {
      pos = 0;
    }
    while (pos < item.size() && item[pos] == ' ') ++pos;
    if (item.empty() || pos != item.size() || !std::isfinite(v)) {
      throw OptionError(field, "has a bad number '" + item + "' in '" + text + "'");
    }
    values.push_back(v);
  }
  if (values.empty()) throw OptionError(field, "is empty");
  return values;
}

std::string ResolveSnapshot(const std::string& network) {
  namespace fs = std::filesystem;
  if (network.empty()) throw OptionError("network", "is required (a snapshot .pt or a run folder)");
  if (fs::is_directory(network)) {
    const std::string latest = model::FindLatestSnapshot(network);
    if (latest.empty()) throw InputError(network, "run folder holds no network-snapshot-*.pt");
    return latest;
  }
  RequireFile(network, "network snapshot");
  return network;
}

Image DepthToImage(const Image& depth) {
  float lo = std::numeric_limits<float>::max(), hi = 0;
  for (float d : depth.data)
    if (d > 0) {
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
  Image out(depth.width, depth.height, 3, 1.0f);
  if (hi <= 0) return out;
  const float range = std::max(hi - lo, 1e-6f);
  for (size_t i = 0; i < depth.data.size(); ++i) {
    if (depth.data[i] <= 0) continue;
    const float v = 1.0f - 0.85f * (depth.data[i] - lo) / range;
    for (int c = 0; c < 3; ++c) out.data[i * 3 + c] = v;
  }
  return out;
}

HeadRenderer::HeadRenderer(const std::string& snapshot_path, const std::string& device, int threads)
    : snapshot_(ResolveSnapshot(snapshot_path)), device_(ParseTorchDevice(device)) {
  if (threads > 0) torch::set_num_threads(threads);
  generator_ = model::LoadGenerator(snapshot_, device_, &run_options_);
  generator_->eval();
  ReadTemplates();
}

HeadRenderer::HeadRenderer(model::Generator generator, const torch::Device& device)
    : device_(device), generator_(std::move(generator)) {
  generator_->eval();
  ReadTemplates();
}

void HeadRenderer::ReadTemplates() {
  auto to_mesh = [](const torch::Tensor& v, const torch::Tensor& f) {
    TriMesh m;
    torch::Tensor vc = v.detach().to(torch::kCPU, torch::kFloat64).contiguous();
    torch::Tensor fc = f.detach().to(torch::kCPU, torch::kInt64).contiguous();
    m.vertices.resize(vc.size(0), 3);
    m.faces.resize(fc.size(0), 3);
    auto va = vc.accessor<double, 2>();
    auto fa = fc.accessor<int64_t, 2>();
    for (int64_t i = 0; i < vc.size(0); ++i)
      for (int k = 0; k < 3; ++k) m.vertices(i, k) = va[i][k];
    for (int64_t i = 0; i < fc.size(0); ++i)
      for (int k = 0; k < 3; ++k) m.faces(i, k) = static_cast<int>(fa[i][k]);
    return m;
  };
  // The UV layouts, when the snapshot has them (exported meshes keep the templates' UVs).
  auto add_uvs = [](TriMesh* m, const torch::Tensor& coords, const torch::Tensor& index) {
    if (!coords.defined() || !index.defined() || index.size(0) != m->NumFaces()) return;
    const torch::Tensor c = coords.to(torch::kCPU, torch::kFloat64).contiguous();
    const torch::Tensor f = index.to(torch::kCPU, torch::kInt64).contiguous();
    if (c.dim() != 2 || c.size(1) != 2 || f.dim() != 2 || f.size(1) != 3) return;
    if (f.numel() > 0 && (f.min().item<int64_t>() < 0 || f.max().item<int64_t>() >= c.size(0)))
      return;  // a corrupt layout is dropped, not followed
    m->uvs.resize(c.size(0), 2);
    m->face_uvs.resize(f.size(0), 3);
    auto ca = c.accessor<double, 2>();
    auto fa = f.accessor<int64_t, 2>();
    for (int64_t i = 0; i < c.size(0); ++i)
      for (int k = 0; k < 2; ++k) m->uvs(i, k) = ca[i][k];
    for (int64_t i = 0; i < f.size(0); ++i)
      for (int k = 0; k < 3; ++k) m->face_uvs(i, k) = static_cast<int>(fa[i][k]);
  };
  face_template_ = to_mesh(generator_->face_vertices, generator_->face_faces);
  hair_template_ = to_mesh(generator_->hair_mean, generator_->hair_faces);
  add_uvs(&face_template_, generator_->face_uv_coords, generator_->face_uv_index);
  add_uvs(&hair_template_, generator_->hair_uv_coords, generator_->hair_uv_index);
}

std::pair<torch::Tensor, torch::Tensor> HeadRenderer::MapSeeds(const std::vector<uint32_t>& seeds,
                                                               double psi) {
  torch::NoGradGuard no_grad;
  torch::Tensor z = model::LatentsFromSeeds(seeds).to(device_);
  const CameraLabel frontal = ToLabel(OrbitCamera(0, 0));
  torch::Tensor c = torch::from_blob(const_cast<float*>(frontal.data()), {1, 25}, torch::kFloat32)
                        .clone()
                        .expand({static_cast<int64_t>(seeds.size()), 25})
                        .contiguous()
                        .to(device_);
  return generator_->Map(z, c, psi);
}

model::GeneratorOutput HeadRenderer::Synthesize(const torch::Tensor& w_hair,
                                                const torch::Tensor& w_face, double omega) {
  torch::NoGradGuard no_grad;
  model::SynthesisControl control;
  control.noise_mode = model::NoiseMode::kConst;  // same seed, same picture
  control.cfg_omega = omega;
  return generator_->Synthesize(w_hair, w_face, control);
}

LabelImage SegFromWeights(const torch::Tensor& weights, const torch::Tensor& alpha) {
  if (weights.dim() != 3 || weights.size(0) != 3 || alpha.dim() != 2 ||
      alpha.size(0) != weights.size(1) || alpha.size(1) != weights.size(2))
    throw Error("SegFromWeights: weights must be [3, H, W] and alpha [H, W]");
  // A covered pixel takes the larger of its face and hair weights, as the teacher labels a
  // covered pixel by the majority of its face and hair rays: where the background's 1 - alpha
  // outweighs both, the pixel is still face or hair by their own weights.
  const torch::Tensor label =
      (weights.index({Slice(1, 3)}).argmax(0) + 1).to(torch::kUInt8).contiguous();
  const torch::Tensor alpha_c = alpha.contiguous();
  const int height = static_cast<int>(alpha.size(0)), width = static_cast<int>(alpha.size(1));
  LabelImage seg(width, height);
  auto la = label.accessor<uint8_t, 2>();
  auto aa = alpha_c.accessor<float, 2>();
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) seg.at(y, x) = aa[y][x] > 0.5f ? la[y][x] : 0;
  return seg;
}

std::vector<HeadView> HeadRenderer::RenderViews(const model::GeneratorOutput& out, int index,
                                                const std::vector<Camera>& cameras, int resolution,
                                                bool with_normals) {
  torch::NoGradGuard no_grad;
  const int64_t n = static_cast<int64_t>(cameras.size());
  auto rep = [&](const torch::Tensor& t) {
    std::vector<int64_t> reps(t.dim(), 1);
    reps[0] = n;
    return t.index({Slice(index, index + 1)}).repeat(reps).contiguous();
  };
  const auto& face = out.face;
  const auto& hair = out.hair;
  const int64_t nf = face.means.size(1), nh = hair.means.size(1);
  auto opts = face.means.options();
  torch::Tensor means = torch::cat({rep(face.means), rep(hair.means)}, 1);
  torch::Tensor quats = torch::cat({rep(face.quats), rep(hair.quats)}, 1);
  torch::Tensor scales = torch::cat({rep(face.scales), rep(hair.scales)}, 1);
  torch::Tensor opac = torch::cat({rep(face.opacities), rep(hair.opacities)}, 1);
  torch::Tensor seg_face = torch::tensor({0.0f, 1.0f, 0.0f}, opts).expand({n, nf, 3});
  torch::Tensor seg_hair = torch::tensor({0.0f, 0.0f, 1.0f}, opts).expand({n, nh, 3});
  torch::Tensor features = torch::cat(
      {torch::cat({rep(face.rgb), seg_face}, -1), torch::cat({rep(hair.rgb), seg_hair}, -1)}, 1);
  torch::Tensor background =
      torch::tensor({1.0f, 1.0f, 1.0f, 1.0f, 0.0f, 0.0f}, opts).expand({n, 6});
  splat::RasterSettings settings;
  settings.width = resolution;
  settings.height = resolution;
  auto r = splat::RenderGaussians(
      means, quats, scales, opac, features.contiguous(), CameraTensors(cameras, true).to(device_),
      CameraTensors(cameras, false).to(device_), background.contiguous(), settings);
  torch::Tensor feat = r.features.to(torch::kCPU).permute({0, 3, 1, 2});  // [n,6,H,W]
  torch::Tensor alpha = r.alpha.to(torch::kCPU);
  torch::Tensor depth = r.depth.to(torch::kCPU);
  std::vector<HeadView> views(n);
  TriMesh hair_mesh = with_normals ? HairMesh(out, index) : TriMesh();
  for (int64_t i = 0; i < n; ++i) {
    HeadView& v = views[i];
    v.rgb = TensorToImage(feat[i].index({Slice(0, 3)}));
    v.alpha = TensorToImage(alpha[i].unsqueeze(0));
    v.seg = SegFromWeights(feat[i].index({Slice(3, 6)}), alpha[i]);
    v.depth = Image(resolution, resolution, 1, 0.0f);
    const torch::Tensor depth_i = depth[i].contiguous();
    auto da = depth_i.accessor<float, 2>();
    // Depth where the segmentation says covered; the renderer's depth is already normalised by
    // alpha.
    for (int y = 0; y < resolution; ++y)
      for (int x = 0; x < resolution; ++x)
        if (v.seg.at(y, x) != 0) v.depth.at(y, x, 0) = da[y][x];
    if (with_normals) {
      // Hair mesh normals in camera space, the face mesh as a grey occluder.
      TriMesh both;
      both.vertices.resize(face_template_.NumVertices() + hair_mesh.NumVertices(), 3);
      both.vertices << face_template_.vertices, hair_mesh.vertices;
      both.faces.resize(face_template_.NumFaces() + hair_mesh.NumFaces(), 3);
      both.faces << face_template_.faces,
          (hair_mesh.faces.array() + face_template_.NumVertices()).matrix();
      const Eigen::MatrixX3d normals = FaceNormals(both);
      const RasterBuffers buf =
          RasterizeMesh(both.vertices, both.faces, cameras[i], resolution, resolution);
      const Eigen::Matrix3d cam_from_world = cameras[i].CamFromWorld().block<3, 3>(0, 0);
      v.hair_normals = Image(resolution, resolution, 3, 1.0f);
      for (int y = 0; y < resolution; ++y)
        for (int x = 0; x < resolution; ++x) {
          const int f = buf.FaceAt(y, x);
          if (f < 0) continue;
          if (f < face_template_.NumFaces()) {
            for (int c = 0; c < 3; ++c) v.hair_normals.at(y, x, c) = 0.72f;
            continue;
          }
          // OpenCV camera axes; shown as (x, -y, -z) so a normal facing the viewer is blue.
          const Eigen::Vector3d nc = cam_from_world * normals.row(f).transpose();
          v.hair_normals.at(y, x, 0) = static_cast<float>(0.5 + 0.5 * nc.x());
          v.hair_normals.at(y, x, 1) = static_cast<float>(0.5 - 0.5 * nc.y());
          v.hair_normals.at(y, x, 2) = static_cast<float>(0.5 - 0.5 * nc.z());
        }
    }
  }
  return views;
}

std::vector<Image> HeadRenderer::RenderRgb(const model::GeneratorOutput& out,
                                           const std::vector<Camera>& cameras, int resolution) {
  torch::NoGradGuard no_grad;
  auto rendered =
      model::RenderGenerated(generator_, out, CameraTensors(cameras, true).to(device_),
                             CameraTensors(cameras, false).to(device_), resolution, false);
  std::vector<Image> images;
  torch::Tensor rgb = rendered.rgb.to(torch::kCPU);
  for (int64_t i = 0; i < rgb.size(0); ++i) images.push_back(TensorToImage(rgb[i]));
  return images;
}

splat::GaussianCloud HeadRenderer::ExportGaussians(const model::GeneratorOutput& out, int index,
                                                   const std::string& part) const {
  if (part != "all" && part != "hair" && part != "face") {
    throw OptionError("part", "must be all, hair or face");
  }
  splat::GaussianCloud cloud;
  auto append = [&](const model::GaussianBatch& g) {
    auto flat = [&](const torch::Tensor& t, std::vector<float>& dst) {
      torch::Tensor c = t[index].detach().to(torch::kCPU, torch::kFloat32).contiguous();
      dst.insert(dst.end(), c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
    };
    flat(g.means, cloud.means);
    flat(g.quats, cloud.quats);
    flat(g.scales, cloud.scales);
    flat(g.opacities, cloud.opacities);
    flat(g.rgb, cloud.rgb);
  };
  if (part != "hair") append(out.face);
  if (part != "face") append(out.hair);
  cloud.Check();
  return cloud;
}

TriMesh HeadRenderer::HairMesh(const model::GeneratorOutput& out, int index) const {
  TriMesh mesh = hair_template_;
  torch::Tensor v = out.hair_vertices[index].detach().to(torch::kCPU, torch::kFloat64).contiguous();
  auto a = v.accessor<double, 2>();
  for (int i = 0; i < mesh.NumVertices(); ++i)
    for (int k = 0; k < 3; ++k) mesh.vertices(i, k) = a[i][k];
  return mesh;
}

TriMesh HeadRenderer::FaceMesh() const { return face_template_; }

torch::Tensor CameraLabelsTensor(const std::vector<Camera>& cameras) {
  torch::Tensor t = torch::empty({static_cast<int64_t>(cameras.size()), 25});
  auto a = t.accessor<float, 2>();
  for (size_t i = 0; i < cameras.size(); ++i) {
    const CameraLabel l = ToLabel(cameras[i]);
    for (int k = 0; k < 25; ++k) a[i][k] = l[k];
  }
  return t;
}

}  // namespace gh::model
