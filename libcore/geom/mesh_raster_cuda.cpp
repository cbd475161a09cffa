// LibTorch glue of the CUDA mesh label rasterizer: the camera inverse is taken on the CPU in
// float64 (B small matrices, as ProjectToScreen does), then the launchers of geom/cuda run on
// LibTorch's current stream. Compiled only in CUDA builds.
#include "geom/mesh_raster_cuda.h"

#if defined(GH_WITH_CUDA)

#include "base/cuda_stream.h"
#include "geom/cuda/mesh_raster_cuda.h"

namespace gh::geom {
namespace {

namespace kc = gh::geom::cuda;

kc::MeshShape ShapeOf(const torch::Tensor& vertices, const torch::Tensor& faces, int64_t width,
                      int64_t height) {
  kc::MeshShape shape;
  shape.batch = vertices.size(0);
  shape.num_vertices = vertices.size(1);
  shape.num_faces = faces.size(0);
  shape.width = static_cast<int>(width);
  shape.height = static_cast<int>(height);
  return shape;
}

}  // namespace

MeshCudaForward RenderLabelsForwardCuda(const torch::Tensor& vertices, const torch::Tensor& faces,
                                        const torch::Tensor& face_labels,
                                        const torch::Tensor& world_from_cam,
                                        const torch::Tensor& k_norm, int64_t width,
                                        int64_t height) {
  const c10::DeviceGuard guard(vertices.device());
  void* stream = CurrentCudaStream();
  const auto device = vertices.device();
  const kc::MeshShape shape = ShapeOf(vertices, faces, width, height);
  MeshCudaForward out;
  const torch::Tensor wfc = world_from_cam.to(torch::kCPU, torch::kFloat64);
  torch::Tensor k_pixels = k_norm.to(torch::kCPU, torch::kFloat64).clone();
  k_pixels.select(1, 0).mul_(static_cast<double>(width));
  k_pixels.select(1, 1).mul_(static_cast<double>(height));
  out.cam_from_world = torch::inverse(wfc).to(device).contiguous();
  out.k_pixels = k_pixels.to(device).contiguous();
  const auto f64 = vertices.options().dtype(torch::kFloat64);
  out.screen = torch::empty({shape.batch, shape.num_vertices, 3}, f64);
  kc::ProjectVertices(shape, vertices.data_ptr<double>(), out.cam_from_world.data_ptr<double>(),
                      out.k_pixels.data_ptr<double>(), out.screen.data_ptr<double>(), stream);
  torch::Tensor zbuffer =
      torch::empty({shape.batch, height, width}, vertices.options().dtype(torch::kInt64));
  out.face_ids =
      torch::empty({shape.batch, height, width}, vertices.options().dtype(torch::kInt32));
  out.image = torch::empty({shape.batch, height, width}, vertices.options().dtype(torch::kFloat32));
  kc::RasterizeLabels(shape, out.screen.data_ptr<double>(), faces.data_ptr<int64_t>(),
                      face_labels.data_ptr<float>(),
                      reinterpret_cast<uint64_t*>(zbuffer.data_ptr<int64_t>()),
                      out.face_ids.data_ptr<int32_t>(), out.image.data_ptr<float>(), stream);
  return out;
}

torch::Tensor RenderLabelsBackwardCuda(const torch::Tensor& vertices, const torch::Tensor& faces,
                                       const MeshCudaForward& forward,
                                       const torch::Tensor& grad_image) {
  const c10::DeviceGuard guard(vertices.device());
  void* stream = CurrentCudaStream();
  const kc::MeshShape shape =
      ShapeOf(vertices, faces, forward.image.size(2), forward.image.size(1));
  const torch::Tensor grad = grad_image.to(torch::kFloat64).contiguous();
  const auto f64 = vertices.options().dtype(torch::kFloat64);
  torch::Tensor grad_screen = torch::zeros({shape.batch, shape.num_vertices, 2}, f64);
  kc::EdgeGradients(shape, forward.screen.data_ptr<double>(), faces.data_ptr<int64_t>(),
                    forward.face_ids.data_ptr<int32_t>(), forward.image.data_ptr<float>(),
                    grad.data_ptr<double>(), grad_screen.data_ptr<double>(), stream);
  torch::Tensor grad_vertices = torch::empty({shape.batch, shape.num_vertices, 3}, f64);
  kc::ChainToWorld(shape, vertices.data_ptr<double>(), forward.cam_from_world.data_ptr<double>(),
                   forward.k_pixels.data_ptr<double>(), grad_screen.data_ptr<double>(),
                   grad_vertices.data_ptr<double>(), stream);
  return grad_vertices;
}

}  // namespace gh::geom

#endif  // GH_WITH_CUDA
