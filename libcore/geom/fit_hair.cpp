#include "geom/fit_hair.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <type_traits>

#include "base/error.h"
#include "base/log.h"
#include "base/raster.h"
#include "base/torch_device.h"
#include "geom/mesh_raster.h"
#include "geom/poisson.h"

namespace gh::geom {
namespace {

constexpr uint8_t kHairLabel = 2;

// An N x 3 Eigen matrix as an N x 3 tensor: float64 for vertices, int64 for face indices.
template <typename Matrix>
torch::Tensor RowsTensor(const Matrix& m) {
  using Scalar = std::conditional_t<std::is_integral_v<typename Matrix::Scalar>, int64_t, double>;
  torch::Tensor t =
      torch::empty({m.rows(), 3}, std::is_integral_v<Scalar> ? torch::kInt64 : torch::kFloat64);
  auto a = t.accessor<Scalar, 2>();
  for (Eigen::Index i = 0; i < m.rows(); ++i) {
    for (int c = 0; c < 3; ++c) a[i][c] = m(i, c);
  }
  return t;
}
torch::Tensor VerticesTensor(const Eigen::MatrixX3d& v) { return RowsTensor(v); }
torch::Tensor FacesTensor(const Eigen::MatrixX3i& f) { return RowsTensor(f); }

Eigen::MatrixX3d VerticesMatrix(const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kFloat64).contiguous();
  auto a = c.accessor<double, 2>();
  Eigen::MatrixX3d v(c.size(0), 3);
  for (int64_t i = 0; i < c.size(0); ++i) {
    for (int k = 0; k < 3; ++k) v(i, k) = a[i][k];
  }
  return v;
}

// Hair fraction of each render pixel: box average of the capture's hair mask over the source
// pixels whose centres fall in the render pixel (nearest pixel when upsampling).
std::vector<float> HairFraction(const LabelImage& seg, int width, int height) {
  std::vector<float> out(static_cast<size_t>(width) * height, 0.0f);
  const double sx = static_cast<double>(seg.width) / width;
  const double sy = static_cast<double>(seg.height) / height;
  for (int row = 0; row < height; ++row) {
    int r0 = static_cast<int>(std::ceil(row * sy - 0.5)),
        r1 = static_cast<int>(std::ceil((row + 1) * sy - 0.5));
    r0 = std::clamp(r0, 0, seg.height - 1);
    r1 = std::clamp(std::max(r1, r0 + 1), 1, seg.height);
    for (int col = 0; col < width; ++col) {
      int c0 = static_cast<int>(std::ceil(col * sx - 0.5)),
          c1 = static_cast<int>(std::ceil((col + 1) * sx - 0.5));
      c0 = std::clamp(c0, 0, seg.width - 1);
      c1 = std::clamp(std::max(c1, c0 + 1), 1, seg.width);
      int hair = 0;
      for (int r = r0; r < r1; ++r) {
        for (int c = c0; c < c1; ++c) hair += seg.at(r, c) == kHairLabel;
      }
      out[static_cast<size_t>(row) * width + col] =
          static_cast<float>(hair) / ((r1 - r0) * (c1 - c0));
    }
  }
  return out;
}

// Visible hair pixels of `hair` (with `head` occluding) for a camera at the seg's resolution.
std::vector<uint8_t> RenderHairMask(const TriMesh& hair, const TriMesh* head, const Camera& camera,
                                    int width, int height) {
  const int hair_faces = hair.NumFaces();
  Eigen::MatrixX3d vertices = hair.vertices;
  Eigen::MatrixX3i faces = hair.faces;
  if (head != nullptr && head->NumFaces() > 0) {
    vertices.resize(hair.NumVertices() + head->NumVertices(), 3);
    vertices << hair.vertices, head->vertices;
    faces.resize(hair.NumFaces() + head->NumFaces(), 3);
    faces << hair.faces, (head->faces.array() + hair.NumVertices()).matrix();
  }
  const RasterBuffers buffers = RasterizeMesh(vertices, faces, camera, width, height);
  std::vector<uint8_t> mask(buffers.face_id.size());
  for (size_t p = 0; p < mask.size(); ++p) {
    mask[p] = buffers.face_id[p] >= 0 && buffers.face_id[p] < hair_faces;
  }
  return mask;
}

double MaskIou(const std::vector<uint8_t>& rendered, const LabelImage& seg) {
  long inter = 0, uni = 0;
  for (size_t p = 0; p < rendered.size(); ++p) {
    const bool a = rendered[p] != 0, b = seg.data[p] == kHairLabel;
    inter += a && b;
    uni += a || b;
  }
  return uni > 0 ? static_cast<double>(inter) / uni : 1.0;
}

// Overlay of a view: captured-only red, fitted-only blue, both dark grey, head light grey.
Image OverlayView(const std::vector<uint8_t>& fitted, const LabelImage& seg) {
  Image image(seg.width, seg.height, 3, 1.0f);
  for (int row = 0; row < seg.height; ++row) {
    for (int col = 0; col < seg.width; ++col) {
      const size_t p = static_cast<size_t>(row) * seg.width + col;
      const bool a = fitted[p] != 0, b = seg.data[p] == kHairLabel;
      float rgb[3] = {1.0f, 1.0f, 1.0f};
      if (a && b) {
        rgb[0] = rgb[1] = rgb[2] = 0.35f;
      } else if (b) {
        rgb[0] = 0.9f, rgb[1] = 0.15f, rgb[2] = 0.15f;
      } else if (a) {
        rgb[0] = 0.15f, rgb[1] = 0.35f, rgb[2] = 0.95f;
      } else if (seg.data[p] == 1) {
        rgb[0] = rgb[1] = rgb[2] = 0.85f;
      }
      for (int c = 0; c < 3; ++c) image.at(row, col, c) = rgb[c];
    }
  }
  return image;
}

std::vector<int> SpreadIndices(int count, int wanted) {
  if (wanted <= 0 || wanted >= count) {
    std::vector<int> all(count);
    for (int i = 0; i < count; ++i) all[i] = i;
    return all;
  }
  std::vector<int> picked;
  for (int i = 0; i < wanted; ++i)
    picked.push_back(static_cast<int>(std::floor((i + 0.5) * count / wanted)));
  return picked;
}

// The fit's fixed tensors (targets, cameras, occluder, barrier terms) and its parameters.
struct FitProblem {
  int num_views = 0, rw = 0, rh = 0;
  torch::Tensor target, world_from_cam, k_norm;  // [N,rh,rw], [N,4,4], [N,3,3] on the device
  torch::Tensor hair_faces, hair_faces_render;   // [F,3] on the CPU and on the device
  torch::Tensor head_vertices, head_faces;       // undefined without a head
  torch::Tensor identity, normals;               // [1,F,3,3], [1,F,3,1]
  torch::Tensor unit_normals, twice_area;        // [1,F,3], [1,F]: flip barrier
  torch::Tensor corner0, corner1, corner2;       // [F] vertex index of each corner
  torch::Tensor pair_a, pair_b;                  // faces sharing an edge (smoothness term)
  torch::Tensor jacobians, translation;          // parameters: [1,F,3,3], [1,3]
};

FitProblem PrepareFit(const io::Capture& capture, const TriMesh& tmpl, const TriMesh* head,
                      const PoissonSolver& solver, const HairFitSettings& settings,
                      const torch::Device& device) {
  FitProblem p;
  const std::vector<int> views =
      SpreadIndices(static_cast<int>(capture.cameras.size()), settings.max_views);
  p.num_views = static_cast<int>(views.size());
  const double scale =
      static_cast<double>(settings.render_size) / std::max(capture.width, capture.height);
  p.rw = std::max(1, static_cast<int>(std::lround(capture.width * scale)));
  p.rh = std::max(1, static_cast<int>(std::lround(capture.height * scale)));
  std::vector<Camera> cameras;
  p.target = torch::empty({p.num_views, p.rh, p.rw}, torch::kFloat32);
  for (int i = 0; i < p.num_views; ++i) {
    cameras.push_back(capture.cameras[views[i]]);
    const std::vector<float> fraction = HairFraction(capture.segs[views[i]], p.rw, p.rh);
    std::copy(fraction.begin(), fraction.end(), p.target[i].data_ptr<float>());
  }
  p.target = p.target.to(device);
  p.world_from_cam = WorldFromCamTensor(cameras).to(device);
  p.k_norm = KNormTensor(cameras).to(device);
  p.hair_faces = FacesTensor(tmpl.faces);
  p.hair_faces_render = p.hair_faces.to(device);
  if (head) {
    p.head_vertices =
        VerticesTensor(head->vertices).unsqueeze(0).expand({p.num_views, -1, -1}).to(device);
    p.head_faces = FacesTensor(head->faces).to(device);
  }
  // Parameters: J initialised to identity, t to the template centroid (reproduces the template).
  const int num_faces = tmpl.NumFaces();
  p.identity = torch::eye(3, torch::kFloat64).expand({1, num_faces, 3, 3});
  p.jacobians = p.identity.clone().requires_grad_(true);
  const Eigen::Vector3d centroid = solver.TemplateCentroid();
  p.translation =
      torch::tensor({centroid.x(), centroid.y(), centroid.z()}, torch::kFloat64).view({1, 3});
  p.translation.requires_grad_(true);
  const Eigen::MatrixX3d template_normals = FaceNormals(tmpl);
  p.normals = VerticesTensor(template_normals).view({1, num_faces, 3, 1});
  // Flip barrier terms: template unit normals and twice the template face areas.
  p.unit_normals = VerticesTensor(template_normals).unsqueeze(0);
  p.twice_area = torch::empty({1, num_faces}, torch::kFloat64);
  for (int f = 0; f < num_faces; ++f) {
    const Eigen::Vector3d a = tmpl.vertices.row(tmpl.faces(f, 0));
    const Eigen::Vector3d b = tmpl.vertices.row(tmpl.faces(f, 1));
    const Eigen::Vector3d c = tmpl.vertices.row(tmpl.faces(f, 2));
    p.twice_area[0][f] = (b - a).cross(c - a).norm();
  }
  p.corner0 = p.hair_faces.select(1, 0);
  p.corner1 = p.hair_faces.select(1, 1);
  p.corner2 = p.hair_faces.select(1, 2);
  if (settings.smooth_weight > 0.0) {
    std::map<std::pair<int, int>, int> edge_face;
    std::vector<int64_t> a, b;
    for (int f = 0; f < num_faces; ++f) {
      for (int k = 0; k < 3; ++k) {
        const int i = tmpl.faces(f, k), j = tmpl.faces(f, (k + 1) % 3);
        const auto key = std::minmax(i, j);
        auto [pos, fresh] = edge_face.emplace(key, f);
        if (!fresh) a.push_back(pos->second), b.push_back(f);
      }
    }
    p.pair_a = torch::tensor(a, torch::kInt64);
    p.pair_b = torch::tensor(b, torch::kInt64);
  }
  return p;
}

// The objective at the current parameters; `data` gets the L1 term, `area_ratio` [1,F] the
// realised faces' projected area ratios.
torch::Tensor FitLoss(const FitProblem& p, const PoissonSolver& solver,
                      const HairFitSettings& settings, torch::Tensor* data,
                      torch::Tensor* area_ratio) {
  torch::Tensor vertices = solver.Solve(p.jacobians, p.translation);  // [1,V,3]
  std::vector<LabelMesh> meshes = {
      {vertices.to(p.target.device()).expand({p.num_views, -1, -1}), p.hair_faces_render, 1.0f}};
  if (p.head_vertices.defined()) meshes.push_back({p.head_vertices, p.head_faces, 0.0f});
  torch::Tensor image = RenderMeshLabels(meshes, p.world_from_cam, p.k_norm, p.rw, p.rh);
  *data = (image - p.target).abs().mean().to(torch::kCPU);
  torch::Tensor offset = p.jacobians - p.identity;
  torch::Tensor loss = *data + settings.identity_weight * offset.pow(2).mean() +
                       settings.normal_weight * torch::matmul(offset, p.normals).pow(2).mean();
  // The realised mesh, not J, is what may fold: J is only matched in the least-squares sense by
  // the Poisson solve, so a barrier on J's determinant would not see flips made by the solve.
  torch::Tensor v0 = vertices.index_select(1, p.corner0);
  torch::Tensor cross = torch::cross(vertices.index_select(1, p.corner1) - v0,
                                     vertices.index_select(1, p.corner2) - v0, -1);
  *area_ratio = (cross * p.unit_normals).sum(-1) / p.twice_area;
  if (settings.flip_weight > 0.0) {
    loss =
        loss + settings.flip_weight * torch::relu(settings.flip_margin - *area_ratio).pow(2).mean();
  }
  if (settings.smooth_weight > 0.0) {
    torch::Tensor j = p.jacobians[0];
    loss = loss + settings.smooth_weight *
                      (j.index_select(0, p.pair_a) - j.index_select(0, p.pair_b)).pow(2).mean();
  }
  return loss;
}

double Mean(const std::vector<double>& x) {
  double s = 0.0;
  for (double v : x) s += v;
  return x.empty() ? 0.0 : s / x.size();
}

}  // namespace

double HairIou(const TriMesh& hair, const TriMesh* head, const Camera& camera,
               const LabelImage& seg) {
  return MaskIou(RenderHairMask(hair, head, camera, seg.width, seg.height), seg);
}

int CountFlippedFaces(const TriMesh& tmpl, const Eigen::MatrixX3d& deformed) {
  TriMesh moved = tmpl;
  moved.vertices = deformed;
  const Eigen::MatrixX3d before = FaceNormals(tmpl), after = FaceNormals(moved);
  int flipped = 0;
  for (Eigen::Index f = 0; f < before.rows(); ++f)
    flipped += before.row(f).dot(after.row(f)) <= 0.0;
  return flipped;
}

FitHairResult FitHairToCapture(const io::Capture& capture, const TriMesh& tmpl,
                               const HairFitSettings& settings, const std::string& device_name) {
  const torch::Device device = ParseTorchDevice(device_name);
  const TriMesh* head = capture.has_head ? &capture.head : nullptr;
  const PoissonSolver solver(tmpl);
  FitProblem p = PrepareFit(capture, tmpl, head, solver, settings, device);
  FitHairResult result;
  result.views_used = p.num_views;
  result.render_width = p.rw;
  result.render_height = p.rh;
  for (size_t v = 0; v < capture.cameras.size(); ++v) {
    result.iou_before.push_back(HairIou(tmpl, head, capture.cameras[v], capture.segs[v]));
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(std::vector<torch::Tensor>{p.jacobians},
                      std::make_unique<torch::optim::AdamOptions>(settings.lr_jacobian));
  groups.emplace_back(std::vector<torch::Tensor>{p.translation},
                      std::make_unique<torch::optim::AdamOptions>(settings.lr_translation));
  torch::optim::Adam adam(std::move(groups), torch::optim::AdamOptions(settings.lr_jacobian));

  Progress progress("fit-hair iterations", settings.iterations);
  for (int it = 0; it < settings.iterations; ++it) {
    adam.zero_grad();
    torch::Tensor data, area_ratio;
    torch::Tensor loss = FitLoss(p, solver, settings, &data, &area_ratio);
    if (!std::isfinite(loss.item<double>())) {
      throw Error("fit-hair diverged at iteration " + std::to_string(it + 1) +
                  ": the loss is not finite (lower --lr-jacobian)");
    }
    loss.backward();
    adam.step();
    result.loss_curve.push_back(data.item<double>());
    if ((it + 1) % settings.log_every == 0 || it + 1 == settings.iterations) {
      LogInfo("iteration %d/%d: L1 %.5f, loss %.5f, flipped faces %ld", it + 1, settings.iterations,
              data.item<double>(), loss.item<double>(),
              static_cast<long>((area_ratio <= 0.0).sum().item<int64_t>()));
    }
    progress.Step();
  }
  progress.Finish();

  torch::NoGradGuard no_grad;
  result.fitted = tmpl;
  result.fitted.vertices = VerticesMatrix(solver.Solve(p.jacobians, p.translation)[0]);
  if (!result.fitted.vertices.allFinite() || result.fitted.vertices.cwiseAbs().maxCoeff() > 1e4) {
    throw Error(
        "fit-hair diverged: the fitted mesh has non-finite or huge vertices (lower "
        "--lr-jacobian)");
  }
  for (size_t v = 0; v < capture.cameras.size(); ++v) {
    result.iou_after.push_back(HairIou(result.fitted, head, capture.cameras[v], capture.segs[v]));
  }
  result.mean_iou_before = Mean(result.iou_before);
  result.mean_iou_after = Mean(result.iou_after);
  result.flipped_faces = CountFlippedFaces(tmpl, result.fitted.vertices);
  return result;
}

Image HairFitOverlay(const io::Capture& capture, const TriMesh& tmpl, const TriMesh& fitted,
                     int views) {
  const TriMesh* head = capture.has_head ? &capture.head : nullptr;
  const std::vector<int> shown = SpreadIndices(static_cast<int>(capture.cameras.size()), views);
  std::vector<Image> cells;
  for (int pass = 0; pass < 2; ++pass) {
    for (int v : shown) {
      const TriMesh& mesh = pass == 0 ? tmpl : fitted;
      Image cell =
          OverlayView(RenderHairMask(mesh, head, capture.cameras[v], capture.width, capture.height),
                      capture.segs[v]);
      const int longest = std::max(cell.width, cell.height);
      if (longest > 256) {
        cell = ResizeBilinear(cell, cell.width * 256 / longest, cell.height * 256 / longest);
      }
      cells.push_back(std::move(cell));
    }
  }
  return MakeGrid(cells, static_cast<int>(shown.size()));
}

}  // namespace gh::geom
