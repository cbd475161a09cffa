#include "geom/mesh_raster.h"

#include <string>

#include "base/error.h"
#include "base/torch_device.h"
#include "geom/mesh_raster_cuda.h"
#include "geom/mesh_raster_math.h"

namespace gh::geom {
namespace {

[[maybe_unused]] constexpr const char* kNoCudaBuild =
    "RenderMeshLabels: the vertices are CUDA tensors but this build has no CUDA kernels "
    "(configure with a CUDA LibTorch and nvcc, GH_CUDA=ON), or use the CPU";

// Every mesh tensor on `device` (that of mesh 0's vertices): the CPU, or CUDA in a CUDA build.
void RequireDevice(const torch::Tensor& tensor, const std::string& name,
                   const torch::Device& device) {
  if (tensor.device() != device) {
    throw Error("RenderMeshLabels: '" + name + "' is on " + tensor.device().str() +
                " but mesh 0's vertices are on " + device.str() + "; move them to one device");
  }
}

Camera CameraAt(const torch::TensorAccessor<double, 3>& world_from_cam,
                const torch::TensorAccessor<double, 3>& k_norm, int64_t b) {
  Camera camera;
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) camera.world_from_cam(r, c) = world_from_cam[b][r][c];
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) camera.k_norm(r, c) = k_norm[b][r][c];
  }
  return camera;
}

class RenderLabelsFunction : public torch::autograd::Function<RenderLabelsFunction> {
 public:
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, torch::Tensor vertices,
                               torch::Tensor faces, torch::Tensor face_label,
                               torch::Tensor world_from_cam, torch::Tensor k_norm, int64_t width,
                               int64_t height) {
    const int64_t batch = vertices.size(0);
    const int64_t num_vertices = vertices.size(1);
    const int64_t num_faces = faces.size(0);
    torch::Tensor v64 = vertices.detach().to(torch::kFloat64).contiguous();
    ctx->saved_data["dtype"] = static_cast<int64_t>(vertices.scalar_type());
    if (v64.is_cuda()) {
#if defined(GH_WITH_CUDA)
      geom::MeshCudaForward r = geom::RenderLabelsForwardCuda(
          v64, faces, face_label, world_from_cam, k_norm, width, height);
      ctx->save_for_backward(
          {v64, faces, face_label, r.cam_from_world, r.k_pixels, r.face_ids, r.screen, r.image});
      ctx->saved_data["cuda"] = true;
      return r.image;
#else
      throw Error(kNoCudaBuild);
#endif
    }
    torch::Tensor wfc = world_from_cam.to(torch::kCPU, torch::kFloat64).contiguous();
    torch::Tensor kn = k_norm.to(torch::kCPU, torch::kFloat64).contiguous();
    auto wfc_a = wfc.accessor<double, 3>();
    auto kn_a = kn.accessor<double, 3>();
    Eigen::MatrixX3i faces_eigen(num_faces, 3);
    const int64_t* fp = faces.data_ptr<int64_t>();
    for (int64_t f = 0; f < num_faces; ++f) {
      for (int k = 0; k < 3; ++k) faces_eigen(f, k) = static_cast<int>(fp[3 * f + k]);
    }
    const float* labels = face_label.data_ptr<float>();
    torch::Tensor image = torch::zeros({batch, height, width}, torch::kFloat32);
    torch::Tensor face_ids = torch::empty({batch, height, width}, torch::kInt32);
    torch::Tensor screen_all = torch::empty({batch, num_vertices, 3}, torch::kFloat64);
    const int64_t num_pixels = width * height;
#pragma omp parallel for schedule(dynamic, 1) if (batch > 1)
    for (int64_t b = 0; b < batch; ++b) {
      const Camera camera = CameraAt(wfc_a, kn_a, b);
      Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor>> vb(
          v64.data_ptr<double>() + b * num_vertices * 3, num_vertices, 3);
      const Eigen::MatrixX3d screen =
          ProjectToScreen(vb, camera, static_cast<int>(width), static_cast<int>(height));
      const RasterBuffers buffers =
          RasterizeScreen(screen, faces_eigen, static_cast<int>(width), static_cast<int>(height));
      float* out = image.data_ptr<float>() + b * num_pixels;
      int32_t* ids = face_ids.data_ptr<int32_t>() + b * num_pixels;
      for (int64_t p = 0; p < num_pixels; ++p) {
        ids[p] = buffers.face_id[p];
        out[p] = ids[p] >= 0 ? labels[ids[p]] : 0.0f;
      }
      double* s = screen_all.data_ptr<double>() + b * num_vertices * 3;
      for (int64_t v = 0; v < num_vertices; ++v) {
        for (int c = 0; c < 3; ++c) s[3 * v + c] = screen(v, c);
      }
    }
    ctx->save_for_backward({v64, faces, face_label, wfc, kn, face_ids, screen_all, image});
    return image;
  }

  static torch::autograd::variable_list backward(torch::autograd::AutogradContext* ctx,
                                                 torch::autograd::variable_list grad_outputs) {
    const auto saved = ctx->get_saved_variables();
    const torch::Tensor& v64 = saved[0];
    const torch::Tensor& faces = saved[1];
    const torch::Tensor& wfc = saved[3];
    const torch::Tensor& kn = saved[4];
    const torch::Tensor& face_ids = saved[5];
    const torch::Tensor& screen_all = saved[6];
    const torch::Tensor& image = saved[7];
    const auto dtype = static_cast<torch::ScalarType>(ctx->saved_data["dtype"].toInt());
    if (ctx->saved_data.count("cuda")) {
#if defined(GH_WITH_CUDA)
      geom::MeshCudaForward r{image, face_ids, screen_all, wfc, kn};
      return {geom::RenderLabelsBackwardCuda(v64, faces, r, grad_outputs[0]).to(dtype),
              torch::Tensor(),
              torch::Tensor(),
              torch::Tensor(),
              torch::Tensor(),
              torch::Tensor(),
              torch::Tensor()};
#else
      throw Error(kNoCudaBuild);
#endif
    }
    const torch::Tensor grad_image = grad_outputs[0].to(torch::kFloat64).contiguous();
    const int64_t batch = v64.size(0);
    const int64_t num_vertices = v64.size(1);
    const int64_t height = image.size(1);
    const int64_t width = image.size(2);
    const int64_t num_pixels = width * height;
    const int64_t* fp = faces.data_ptr<int64_t>();
    torch::Tensor grad_vertices = torch::zeros({batch, num_vertices, 3}, torch::kFloat64);
    auto wfc_a = wfc.accessor<double, 3>();
    auto kn_a = kn.accessor<double, 3>();

#pragma omp parallel for schedule(dynamic, 1) if (batch > 1)
    for (int64_t b = 0; b < batch; ++b) {
      const int32_t* ids = face_ids.data_ptr<int32_t>() + b * num_pixels;
      const float* img = image.data_ptr<float>() + b * num_pixels;
      const double* grad = grad_image.data_ptr<double>() + b * num_pixels;
      const double* screen = screen_all.data_ptr<double>() + b * num_vertices * 3;
      std::vector<double> grad_screen(2 * num_vertices, 0.0);
      // One neighbouring pair (pixel a, pixel b one step along `axis`, 0 = x, 1 = y).
      auto pair = [&](int64_t row_a, int64_t col_a, int64_t row_b, int64_t col_b, int axis) {
        int32_t owner;
        double s, l[3];
        if (!geom::PairEdgeGradient(screen, fp, ids, img, grad, width, row_a, col_a, row_b, col_b,
                                    &owner, &s, l)) {
          return;
        }
        for (int i = 0; i < 3; ++i) grad_screen[2 * fp[3 * owner + i] + axis] += -s * l[i];
      };
      for (int64_t row = 0; row < height; ++row) {
        for (int64_t col = 0; col + 1 < width; ++col) pair(row, col, row, col + 1, 0);
      }
      for (int64_t row = 0; row + 1 < height; ++row) {
        for (int64_t col = 0; col < width; ++col) pair(row, col, row + 1, col, 1);
      }
      // Chain through the projection: pixel = K (R p + t) / z.
      const Camera camera = CameraAt(wfc_a, kn_a, b);
      const Eigen::Matrix4d cam_from_world = camera.world_from_cam.inverse();
      const Eigen::Matrix3d rotation = cam_from_world.block<3, 3>(0, 0);
      const Eigen::Vector3d translation = cam_from_world.block<3, 1>(0, 3);
      Eigen::Matrix3d k = camera.k_norm;
      k.row(0) *= static_cast<double>(width);
      k.row(1) *= static_cast<double>(height);
      const double* vw = v64.data_ptr<double>() + b * num_vertices * 3;
      double* gv = grad_vertices.data_ptr<double>() + b * num_vertices * 3;
      for (int64_t v = 0; v < num_vertices; ++v) {
        const double gx = grad_screen[2 * v], gy = grad_screen[2 * v + 1];
        if (gx == 0.0 && gy == 0.0) continue;
        const Eigen::Vector3d p =
            rotation * Eigen::Vector3d(vw[3 * v], vw[3 * v + 1], vw[3 * v + 2]) + translation;
        const double z = p.z();
        const double u = k(0, 0) * p.x() + k(0, 1) * p.y();
        const double w = k(1, 0) * p.x() + k(1, 1) * p.y();
        const Eigen::Vector3d grad_cam((gx * k(0, 0) + gy * k(1, 0)) / z,
                                       (gx * k(0, 1) + gy * k(1, 1)) / z,
                                       -(gx * u + gy * w) / (z * z));
        const Eigen::Vector3d grad_world = rotation.transpose() * grad_cam;
        for (int c = 0; c < 3; ++c) gv[3 * v + c] = grad_world[c];
      }
    }
    return {grad_vertices.to(dtype), torch::Tensor(), torch::Tensor(), torch::Tensor(),
            torch::Tensor(),         torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

torch::Tensor RenderMeshLabels(const std::vector<LabelMesh>& meshes,
                               const torch::Tensor& world_from_cam, const torch::Tensor& k_norm,
                               int width, int height) {
  if (meshes.empty()) throw Error("RenderMeshLabels: no meshes");
  if (width <= 0 || height <= 0) throw Error("RenderMeshLabels: image size must be positive");
  const torch::Device device = meshes[0].vertices.device();
  RequireKernelDevice(device, "RenderMeshLabels: mesh 0's vertices");
  const int64_t batch = world_from_cam.size(0);
  if (world_from_cam.dim() != 3 || world_from_cam.size(1) != 4 || world_from_cam.size(2) != 4 ||
      k_norm.dim() != 3 || k_norm.size(0) != batch || k_norm.size(1) != 3 || k_norm.size(2) != 3) {
    throw Error("RenderMeshLabels: world_from_cam must be [B,4,4] and k_norm [B,3,3]");
  }
  std::vector<torch::Tensor> all_vertices, all_faces, all_labels;
  int64_t offset = 0;
  for (size_t m = 0; m < meshes.size(); ++m) {
    const LabelMesh& mesh = meshes[m];
    const std::string name = "mesh " + std::to_string(m);
    RequireDevice(mesh.vertices, name + " vertices", device);
    if (mesh.vertices.dim() != 3 || mesh.vertices.size(0) != batch || mesh.vertices.size(2) != 3) {
      throw Error("RenderMeshLabels: " + name +
                  " vertices must be [B,V,3] with B = " + std::to_string(batch) + " cameras");
    }
    if (mesh.faces.dim() != 2 || mesh.faces.size(1) != 3) {
      throw Error("RenderMeshLabels: " + name + " faces must be [F,3]");
    }
    torch::Tensor faces = mesh.faces.to(device, torch::kInt64);
    if (faces.numel() > 0 &&
        (faces.min().item<int64_t>() < 0 || faces.max().item<int64_t>() >= mesh.vertices.size(1))) {
      throw Error("RenderMeshLabels: " + name + " has face indices outside its vertices");
    }
    all_vertices.push_back(mesh.vertices.to(meshes[0].vertices.scalar_type()));
    all_faces.push_back(faces + offset);
    all_labels.push_back(
        torch::full({faces.size(0)}, mesh.label, torch::dtype(torch::kFloat32).device(device)));
    offset += mesh.vertices.size(1);
  }
  return RenderLabelsFunction::apply(torch::cat(all_vertices, 1),
                                     torch::cat(all_faces, 0).contiguous(),
                                     torch::cat(all_labels, 0).contiguous(), world_from_cam, k_norm,
                                     static_cast<int64_t>(width), static_cast<int64_t>(height));
}

namespace {
// The N x N matrix `matrix_of(camera)` of every camera as one [B,N,N] float64 tensor.
template <int N, typename MatrixOf>
torch::Tensor CameraMatrices(const std::vector<Camera>& cameras, const MatrixOf& matrix_of) {
  torch::Tensor out = torch::empty({static_cast<int64_t>(cameras.size()), N, N}, torch::kFloat64);
  auto a = out.accessor<double, 3>();
  for (size_t b = 0; b < cameras.size(); ++b) {
    const auto& m = matrix_of(cameras[b]);
    for (int r = 0; r < N; ++r) {
      for (int c = 0; c < N; ++c) a[b][r][c] = m(r, c);
    }
  }
  return out;
}
}  // namespace

torch::Tensor WorldFromCamTensor(const std::vector<Camera>& cameras) {
  return CameraMatrices<4>(
      cameras, [](const Camera& c) -> const auto& { return c.world_from_cam; });
}

torch::Tensor KNormTensor(const std::vector<Camera>& cameras) {
  return CameraMatrices<3>(
      cameras, [](const Camera& c) -> const auto& { return c.k_norm; });
}

}  // namespace gh::geom
