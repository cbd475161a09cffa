#include "geom/fit_hair.h"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "base/error.h"
#include "base/fileio.h"
#include "base/log.h"
#include "base/raster.h"
#include "base/runrecord.h"
#include "base/torch_device.h"
#include "geom/mesh_raster.h"
#include "geom/poisson.h"

namespace gh {
namespace {

constexpr uint8_t kHairLabel = 2;

torch::Tensor VerticesTensor(const Eigen::MatrixX3d& v) {
  torch::Tensor t = torch::empty({v.rows(), 3}, torch::kFloat64);
  auto a = t.accessor<double, 2>();
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    for (int c = 0; c < 3; ++c) a[i][c] = v(i, c);
  }
  return t;
}

Eigen::MatrixX3d VerticesMatrix(const torch::Tensor& t) {
  torch::Tensor c = t.detach().to(torch::kFloat64).contiguous();
  auto a = c.accessor<double, 2>();
  Eigen::MatrixX3d v(c.size(0), 3);
  for (int64_t i = 0; i < c.size(0); ++i) {
    for (int k = 0; k < 3; ++k) v(i, k) = a[i][k];
  }
  return v;
}

torch::Tensor FacesTensor(const Eigen::MatrixX3i& f) {
  torch::Tensor t = torch::empty({f.rows(), 3}, torch::kInt64);
  auto a = t.accessor<int64_t, 2>();
  for (Eigen::Index i = 0; i < f.rows(); ++i) {
    for (int c = 0; c < 3; ++c) a[i][c] = f(i, c);
  }
  return t;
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

// IoU of a rendered hair mask (non-zero) and the hair label of a segmentation.
double HairIou(const std::vector<uint8_t>& rendered, const LabelImage& seg) {
  LabelImage fitted(seg.width, seg.height), captured(seg.width, seg.height);
  for (size_t p = 0; p < rendered.size(); ++p) {
    fitted.data[p] = rendered[p] != 0 ? 255 : 0;
    captured.data[p] = seg.data[p] == kHairLabel ? 255 : 0;
  }
  return MaskIou(fitted, captured);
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

}  // namespace

void FitHairOptions::Check() const {
  GH_CHECK_OPTION(!capture.empty(), "capture", "is required (the subject's capture folder)");
  GH_CHECK_OPTION(!template_mesh.empty(), "template_mesh", "is required (the hair template mesh)");
  GH_CHECK_OPTION(!out.empty(), "out", "is required (the fitted mesh path, .ply or .obj)");
  const std::string ext = fs::path(out).extension().string();
  GH_CHECK_OPTION(ext == ".ply" || ext == ".obj", "out",
                  "must end in .ply or .obj, got '" + out + "'");
  GH_CHECK_OPTION(iterations >= 0, "iterations", "must be >= 0");
  GH_CHECK_OPTION(device == "cpu" || device == "cuda" || device.rfind("cuda:", 0) == 0, "device",
                  "must be cpu, cuda or cuda:N");
  GH_CHECK_OPTION(render_size >= 16 && render_size <= 4096, "render_size", "must be in [16, 4096]");
  GH_CHECK_OPTION(max_views >= 0, "max_views", "must be >= 0 (0 = all cameras)");
  GH_CHECK_OPTION(lr_jacobian > 0.0 && lr_jacobian <= 10.0, "lr_jacobian", "must lie in (0, 10]");
  GH_CHECK_OPTION(lr_translation >= 0.0 && std::isfinite(lr_translation), "lr_translation",
                  "must be >= 0");
  GH_CHECK_OPTION(identity_weight >= 0.0, "identity_weight", "must be >= 0");
  GH_CHECK_OPTION(normal_weight >= 0.0, "normal_weight", "must be >= 0");
  GH_CHECK_OPTION(flip_weight >= 0.0 && std::isfinite(flip_weight), "flip_weight", "must be >= 0");
  GH_CHECK_OPTION(flip_margin >= 0.0 && flip_margin <= 1.0, "flip_margin", "must be in [0, 1]");
  GH_CHECK_OPTION(smooth_weight >= 0.0 && std::isfinite(smooth_weight), "smooth_weight",
                  "must be >= 0");
  GH_CHECK_OPTION(threads >= 1, "threads", "must be >= 1");
  GH_CHECK_OPTION(overlay_views >= 0, "overlay_views", "must be >= 0");
  GH_CHECK_OPTION(log_every >= 1, "log_every", "must be >= 1");
}

Capture ReadCapture(const std::string& dir) {
  Capture capture;
  capture.dir = dir;
  const fs::path root(dir);
  RequireDir(root, "capture folder");
  const fs::path manifest_path = root / "manifest.json";
  const Json manifest = ReadManifest(manifest_path, "3dgh.capture", 1, 1);
  capture.width = JsonGet<int>(manifest, "width", manifest_path);
  capture.height = JsonGet<int>(manifest, "height", manifest_path);
  if (capture.width <= 0 || capture.height <= 0) {
    throw InputError(manifest_path.string(), "width and height must be positive");
  }
  const fs::path krt_path = root / "cameras.krt";
  RequireFile(krt_path, "capture cameras");
  const std::vector<KrtCamera> krt = ReadKrt(krt_path.string());
  if (krt.empty()) throw InputError(krt_path.string(), "no cameras");
  std::set<std::string> wanted;
  if (manifest.contains("cameras")) {
    for (const Json& c : manifest.at("cameras")) {
      wanted.insert(c.is_string() ? c.get<std::string>()
                                  : JsonGet<std::string>(c, "name", manifest_path));
    }
  }
  for (const KrtCamera& k : krt) {
    if (!wanted.empty() && !wanted.count(k.name)) continue;
    const fs::path seg_path = root / "seg" / (k.name + ".png");
    RequireFile(seg_path, "segmentation of camera '" + k.name + "'");
    LabelImage seg = ReadLabelImage(seg_path.string());
    if (seg.width != capture.width || seg.height != capture.height) {
      throw InputError(seg_path.string(), "is " + std::to_string(seg.width) + "x" +
                                              std::to_string(seg.height) + ", the manifest says " +
                                              std::to_string(capture.width) + "x" +
                                              std::to_string(capture.height));
    }
    for (uint8_t v : seg.data) {
      if (v > 2)
        throw InputError(seg_path.string(), "labels must be 0, 1 or 2, found " + std::to_string(v));
    }
    capture.camera_names.push_back(k.name);
    capture.cameras.push_back(CameraFromKrt(k, capture.width, capture.height));
    capture.segs.push_back(std::move(seg));
  }
  if (capture.cameras.empty()) {
    throw InputError(krt_path.string(), "none of the manifest's cameras are in the KRT file");
  }
  if (capture.cameras.size() < wanted.size()) {
    throw InputError(krt_path.string(), "some cameras named in the manifest are missing");
  }
  const fs::path head_path = root / "head.obj";
  if (fs::exists(head_path)) {
    capture.head = ReadMesh(head_path.string());
    capture.has_head = true;
  }
  return capture;
}

double HairIou(const TriMesh& hair, const TriMesh* head, const Camera& camera,
               const LabelImage& seg) {
  return HairIou(RenderHairMask(hair, head, camera, seg.width, seg.height), seg);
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

FitHairResult RunFitHair(const FitHairOptions& options) {
  options.Check();
  const torch::Device device = ParseTorchDevice(options.device);
  LogHeading("fit-hair");
  Timer timer;
  // An impossible --out is found now, not after the whole fit; a killed run's temporaries go.
  {
    const fs::path out(options.out);
    const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
    GH_CHECK_OPTION(!fs::is_directory(out), "out", "is a folder, expected a .ply or .obj path");
    RequireWritableDir(dir, "out");
    RemoveStaleTemps(dir);
  }
  omp_set_num_threads(options.threads);
  torch::set_num_threads(options.threads);
  const Capture capture = ReadCapture(options.capture);
  const TriMesh tmpl = ReadMesh(options.template_mesh);
  const MeshTopology topology = AnalyseTopology(tmpl);
  if (topology.num_degenerate_faces > 0) {
    throw InputError(options.template_mesh,
                     std::to_string(topology.num_degenerate_faces) +
                         " degenerate faces: the Poisson solve needs proper triangles");
  }
  const TriMesh* head = capture.has_head ? &capture.head : nullptr;
  LogInfo("capture %s: %zu cameras %dx%d%s; template %d vertices, %d faces", capture.dir.c_str(),
          capture.cameras.size(), capture.width, capture.height, head ? ", head occluder" : "",
          tmpl.NumVertices(), tmpl.NumFaces());

  const PoissonSolver solver(tmpl);
  const std::vector<int> views =
      SpreadIndices(static_cast<int>(capture.cameras.size()), options.max_views);
  const int num_views = static_cast<int>(views.size());
  const double scale =
      static_cast<double>(options.render_size) / std::max(capture.width, capture.height);
  const int rw = std::max(1, static_cast<int>(std::lround(capture.width * scale)));
  const int rh = std::max(1, static_cast<int>(std::lround(capture.height * scale)));
  std::vector<Camera> cameras;
  torch::Tensor target = torch::empty({num_views, rh, rw}, torch::kFloat32);
  for (int i = 0; i < num_views; ++i) {
    cameras.push_back(capture.cameras[views[i]]);
    const std::vector<float> fraction = HairFraction(capture.segs[views[i]], rw, rh);
    std::copy(fraction.begin(), fraction.end(), target[i].data_ptr<float>());
  }
  target = target.to(device);
  const torch::Tensor world_from_cam = WorldFromCamTensor(cameras).to(device);
  const torch::Tensor k_norm = KNormTensor(cameras).to(device);
  const torch::Tensor hair_faces = FacesTensor(tmpl.faces);
  const torch::Tensor hair_faces_render = hair_faces.to(device);
  torch::Tensor head_vertices, head_faces;
  if (head) {
    head_vertices =
        VerticesTensor(head->vertices).unsqueeze(0).expand({num_views, -1, -1}).to(device);
    head_faces = FacesTensor(head->faces).to(device);
  }

  FitHairResult result;
  for (size_t v = 0; v < capture.cameras.size(); ++v) {
    result.iou_before.push_back(HairIou(tmpl, head, capture.cameras[v], capture.segs[v]));
  }

  // Parameters: J initialised to identity, t to the template centroid (reproduces the template).
  const int num_faces = tmpl.NumFaces();
  const torch::Tensor identity = torch::eye(3, torch::kFloat64).expand({1, num_faces, 3, 3});
  torch::Tensor jacobians = identity.clone().requires_grad_(true);
  const Eigen::Vector3d centroid = solver.TemplateCentroid();
  torch::Tensor translation =
      torch::tensor({centroid.x(), centroid.y(), centroid.z()}, torch::kFloat64).view({1, 3});
  translation.requires_grad_(true);
  const Eigen::MatrixX3d template_normals = FaceNormals(tmpl);
  const torch::Tensor normals = VerticesTensor(template_normals).view({1, num_faces, 3, 1});
  // Flip barrier terms: template unit normals and twice the template face areas.
  const torch::Tensor unit_normals = VerticesTensor(template_normals).unsqueeze(0);  // [1,F,3]
  torch::Tensor twice_area = torch::empty({1, num_faces}, torch::kFloat64);
  for (int f = 0; f < num_faces; ++f) {
    const Eigen::Vector3d a = tmpl.vertices.row(tmpl.faces(f, 0));
    const Eigen::Vector3d b = tmpl.vertices.row(tmpl.faces(f, 1));
    const Eigen::Vector3d c = tmpl.vertices.row(tmpl.faces(f, 2));
    twice_area[0][f] = (b - a).cross(c - a).norm();
  }
  const torch::Tensor corner0 = hair_faces.select(1, 0), corner1 = hair_faces.select(1, 1),
                      corner2 = hair_faces.select(1, 2);
  // Pairs of faces sharing an edge, for the Jacobian smoothness term.
  torch::Tensor pair_a, pair_b;
  if (options.smooth_weight > 0.0) {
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
    pair_a = torch::tensor(a, torch::kInt64);
    pair_b = torch::tensor(b, torch::kInt64);
  }
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(std::vector<torch::Tensor>{jacobians},
                      std::make_unique<torch::optim::AdamOptions>(options.lr_jacobian));
  groups.emplace_back(std::vector<torch::Tensor>{translation},
                      std::make_unique<torch::optim::AdamOptions>(options.lr_translation));
  torch::optim::Adam adam(std::move(groups), torch::optim::AdamOptions(options.lr_jacobian));

  Progress progress("fit-hair iterations", options.iterations);
  for (int it = 0; it < options.iterations; ++it) {
    adam.zero_grad();
    torch::Tensor vertices = solver.Solve(jacobians, translation);  // [1,V,3]
    std::vector<LabelMesh> meshes = {
        {vertices.to(device).expand({num_views, -1, -1}), hair_faces_render, 1.0f}};
    if (head) meshes.push_back({head_vertices, head_faces, 0.0f});
    torch::Tensor image = RenderMeshLabels(meshes, world_from_cam, k_norm, rw, rh);
    torch::Tensor data = (image - target).abs().mean().to(torch::kCPU);
    torch::Tensor offset = jacobians - identity;
    torch::Tensor loss = data + options.identity_weight * offset.pow(2).mean() +
                         options.normal_weight * torch::matmul(offset, normals).pow(2).mean();
    // The realised mesh, not J, is what may fold: J is only matched in the least-squares sense by
    // the Poisson solve, so a barrier on J's determinant would not see flips made by the solve.
    torch::Tensor v0 = vertices.index_select(1, corner0);
    torch::Tensor cross = torch::cross(vertices.index_select(1, corner1) - v0,
                                       vertices.index_select(1, corner2) - v0, -1);
    torch::Tensor area_ratio = (cross * unit_normals).sum(-1) / twice_area;  // [1,F]
    if (options.flip_weight > 0.0) {
      loss =
          loss + options.flip_weight * torch::relu(options.flip_margin - area_ratio).pow(2).mean();
    }
    if (options.smooth_weight > 0.0) {
      torch::Tensor j = jacobians[0];
      loss = loss + options.smooth_weight *
                        (j.index_select(0, pair_a) - j.index_select(0, pair_b)).pow(2).mean();
    }
    if (!std::isfinite(loss.item<double>())) {
      throw Error("fit-hair diverged at iteration " + std::to_string(it + 1) +
                  ": the loss is not finite (lower --lr-jacobian); " + options.out +
                  " was not written");
    }
    loss.backward();
    adam.step();
    result.loss_curve.push_back(data.item<double>());
    if ((it + 1) % options.log_every == 0 || it + 1 == options.iterations) {
      LogInfo("iteration %d/%d: L1 %.5f, loss %.5f, flipped faces %ld", it + 1, options.iterations,
              data.item<double>(), loss.item<double>(),
              static_cast<long>((area_ratio <= 0.0).sum().item<int64_t>()));
    }
    progress.Step();
  }
  progress.Finish();

  torch::NoGradGuard no_grad;
  result.fitted = tmpl;
  result.fitted.vertices = VerticesMatrix(solver.Solve(jacobians, translation)[0]);
  if (!result.fitted.vertices.allFinite() || result.fitted.vertices.cwiseAbs().maxCoeff() > 1e4) {
    throw Error(
        "fit-hair diverged: the fitted mesh has non-finite or huge vertices (lower "
        "--lr-jacobian); " +
        options.out + " was not written");
  }
  for (size_t v = 0; v < capture.cameras.size(); ++v) {
    result.iou_after.push_back(HairIou(result.fitted, head, capture.cameras[v], capture.segs[v]));
  }
  auto mean_of = [](const std::vector<double>& x) {
    double s = 0.0;
    for (double v : x) s += v;
    return x.empty() ? 0.0 : s / x.size();
  };
  result.mean_iou_before = mean_of(result.iou_before);
  result.mean_iou_after = mean_of(result.iou_after);
  result.flipped_faces = CountFlippedFaces(tmpl, result.fitted.vertices);
  result.seconds = timer.Seconds();

  // Outputs: mesh, report, overlay (before on top, after below), run record.
  const fs::path out(options.out);
  const fs::path dir = out.has_parent_path() ? out.parent_path() : fs::path(".");
  const std::string stem = out.stem().string();
  fs::create_directories(dir);
  WriteMesh(out.string(), result.fitted);
  Json report = MakeManifest("3dgh.hair_fit_report", 1);
  report["capture"] = options.capture;
  report["template"] = options.template_mesh;
  report["template_topology_hash"] = TopologyHash(tmpl);
  report["mesh"] = out.filename().string();
  report["cameras"] = capture.camera_names;
  report["views_used"] = num_views;
  report["render_size"] = {rw, rh};
  report["iterations"] = options.iterations;
  report["loss_curve_l1"] = result.loss_curve;
  report["iou_before"] = result.iou_before;
  report["iou_after"] = result.iou_after;
  report["mean_iou_before"] = result.mean_iou_before;
  report["mean_iou_after"] = result.mean_iou_after;
  report["flipped_faces"] = result.flipped_faces;
  report["seconds"] = result.seconds;
  report["threads"] = options.threads;
  WriteJsonAtomic(dir / (stem + ".fit.json"), report);
  if (options.overlay_views > 0) {
    const std::vector<int> shown =
        SpreadIndices(static_cast<int>(capture.cameras.size()), options.overlay_views);
    std::vector<Image> cells;
    for (int pass = 0; pass < 2; ++pass) {
      for (int v : shown) {
        const TriMesh& mesh = pass == 0 ? tmpl : result.fitted;
        Image cell = OverlayView(
            RenderHairMask(mesh, head, capture.cameras[v], capture.width, capture.height),
            capture.segs[v]);
        const int longest = std::max(cell.width, cell.height);
        if (longest > 256) {
          cell = ResizeBilinear(cell, cell.width * 256 / longest, cell.height * 256 / longest);
        }
        cells.push_back(std::move(cell));
      }
    }
    WriteImage((dir / (stem + ".overlay.png")).string(),
               MakeGrid(cells, static_cast<int>(shown.size())));
  }
  WriteRunRecord(dir, "fit-hair." + stem, Json(options));
  LogInfo("hair IoU %.4f -> %.4f over %zu views, %d flipped faces; wrote %s",
          result.mean_iou_before, result.mean_iou_after, capture.cameras.size(),
          result.flipped_faces, out.string().c_str());
  LogInfo("elapsed %s", FormatDuration(result.seconds).c_str());
  return result;
}

}  // namespace gh
