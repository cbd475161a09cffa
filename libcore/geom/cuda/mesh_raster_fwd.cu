// Forward pass of the mesh label rasterizer: vertex projection, then a z-buffer in two passes
// (the nearest depth per pixel by atomicMin on the float64 bits, which order like positive
// depths, then the lowest face index at that depth), so the result does not depend on the
// schedule and matches the CPU's face-order loop with its strict depth test.
#include <cstdint>

#include "geom/cuda/mesh_common.cuh"

namespace gh::geom::cuda {
namespace {

constexpr int kThreads = 256;
constexpr int32_t kNoFace = 0x7fffffff;

__global__ void ProjectVerticesKernel(MeshShape shape, const double* __restrict__ vertices,
                                      const double* __restrict__ cam_from_world,
                                      const double* __restrict__ k_pixels, double* screen) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= shape.batch * shape.num_vertices) return;
  const CamVertex v = VertexInCamera(shape, vertices, cam_from_world, k_pixels, i);
  const double *k = v.k, *cam = v.cam;
  const double z = cam[2];
  double* out = screen + 3 * i;
  if (z <= kMinDepth) {
    out[0] = out[1] = 0.0;
    out[2] = z;
    return;
  }
  const double q[3] = {cam[0] / z, cam[1] / z, cam[2] / z};
  out[0] = k[0] * q[0] + k[1] * q[1] + k[2] * q[2];
  out[1] = k[3] * q[0] + k[4] * q[1] + k[5] * q[2];
  out[2] = z;
}

// One face's setup as in RasterizeScreen: positive-area vertex order, pixel rectangle.
struct FaceSetup {
  P2 p[3];
  double area2;
  int col0, col1, row0, row1;
  bool own12, own20, own01;
};

__device__ inline bool OwnsEdge(const P2& a, const P2& b) {
  const double dx = b.x - a.x, dy = b.y - a.y;
  return dy < 0.0 || (dy == 0.0 && dx > 0.0);
}

__device__ inline double SharedEdgeFn(const P2& a, const P2& b, double x, double y) {
  const bool ordered = a.x < b.x || (a.x == b.x && a.y < b.y);
  return ordered ? EdgeFn(a, b, x, y) : -EdgeFn(b, a, x, y);
}

__device__ bool SetupFace(const double* screen_b, const int64_t* faces, int64_t f, int width,
                          int height, FaceSetup* s) {
  for (int k = 0; k < 3; ++k) {
    s->p[k] = LoadPoint(screen_b, faces[3 * f + k]);
    const P2& q = s->p[k];
    if (!(q.z > kMinDepth) || !isfinite(q.x) || !isfinite(q.y) || !isfinite(q.z)) return false;
  }
  s->area2 = EdgeFn(s->p[0], s->p[1], s->p[2].x, s->p[2].y);
  if (s->area2 == 0.0 || !isfinite(s->area2)) return false;
  if (s->area2 < 0.0) {  // no culling: reorder so that the edge functions are positive inside
    const P2 t = s->p[1];
    s->p[1] = s->p[2];
    s->p[2] = t;
    s->area2 = -s->area2;
  }
  const double min_x = fmin(s->p[0].x, fmin(s->p[1].x, s->p[2].x));
  const double max_x = fmax(s->p[0].x, fmax(s->p[1].x, s->p[2].x));
  const double min_y = fmin(s->p[0].y, fmin(s->p[1].y, s->p[2].y));
  const double max_y = fmax(s->p[0].y, fmax(s->p[1].y, s->p[2].y));
  s->col0 = static_cast<int>(fmax(0.0, ceil(min_x - 0.5)));
  s->col1 = static_cast<int>(fmin(width - 1.0, floor(max_x - 0.5)));
  s->row0 = static_cast<int>(fmax(0.0, ceil(min_y - 0.5)));
  s->row1 = static_cast<int>(fmin(height - 1.0, floor(max_y - 0.5)));
  s->own12 = OwnsEdge(s->p[1], s->p[2]);
  s->own20 = OwnsEdge(s->p[2], s->p[0]);
  s->own01 = OwnsEdge(s->p[0], s->p[1]);
  return s->col0 <= s->col1 && s->row0 <= s->row1;
}

// Perspective-correct depth of the face at the pixel centre, or false when the pixel is outside.
__device__ inline bool CoveredDepth(const FaceSetup& s, int row, int col, double* depth) {
  const double x = col + 0.5, y = row + 0.5;
  const double e12 = SharedEdgeFn(s.p[1], s.p[2], x, y);
  const double e20 = SharedEdgeFn(s.p[2], s.p[0], x, y);
  const double e01 = SharedEdgeFn(s.p[0], s.p[1], x, y);
  if (e12 < 0.0 || e20 < 0.0 || e01 < 0.0) return false;
  if ((e12 == 0.0 && !s.own12) || (e20 == 0.0 && !s.own20) || (e01 == 0.0 && !s.own01)) {
    return false;
  }
  const double q0 = e12 / s.area2 * (1.0 / s.p[0].z);
  const double q1 = e20 / s.area2 * (1.0 / s.p[1].z);
  const double q2 = e01 / s.area2 * (1.0 / s.p[2].z);
  *depth = 1.0 / (q0 + q1 + q2);
  return true;
}

// pass 0: nearest depth; pass 1: lowest face index at that depth.
template <int kPass>
__global__ void ZBufferKernel(MeshShape shape, const double* __restrict__ screen,
                              const int64_t* __restrict__ faces, uint64_t* zbuffer,
                              int32_t* face_min) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= shape.batch * shape.num_faces) return;
  const int64_t b = i / shape.num_faces, f = i % shape.num_faces;
  FaceSetup s;
  if (!SetupFace(screen + 3 * b * shape.num_vertices, faces, f, shape.width, shape.height, &s)) {
    return;
  }
  const int64_t image = b * shape.height * int64_t(shape.width);
  for (int row = s.row0; row <= s.row1; ++row) {
    for (int col = s.col0; col <= s.col1; ++col) {
      double depth;
      if (!CoveredDepth(s, row, col, &depth) ||
          !(depth < __longlong_as_double(0x7ff0000000000000ll)))
        continue;
      const int64_t pixel = image + int64_t(row) * shape.width + col;
      const auto bits = static_cast<unsigned long long>(__double_as_longlong(depth));
      if (kPass == 0) {
        atomicMin(reinterpret_cast<unsigned long long*>(zbuffer + pixel), bits);
      } else if (zbuffer[pixel] == bits) {
        atomicMin(face_min + pixel, static_cast<int32_t>(f));
      }
    }
  }
}

__global__ void InitKernel(int64_t pixels, uint64_t* zbuffer, int32_t* face_min) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= pixels) return;
  zbuffer[i] = 0x7ff0000000000000ull;  // +inf
  face_min[i] = kNoFace;
}

__global__ void LabelKernel(int64_t pixels, const float* __restrict__ face_labels,
                            int32_t* face_ids, float* image) {
  const int64_t i = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (i >= pixels) return;
  const int32_t f = face_ids[i] == kNoFace ? -1 : face_ids[i];
  face_ids[i] = f;
  image[i] = f >= 0 ? face_labels[f] : 0.0f;
}

}  // namespace

void ProjectVertices(const MeshShape& shape, const double* vertices, const double* cam_from_world,
                     const double* k_pixels, double* screen, void* stream) {
  const int64_t n = shape.batch * shape.num_vertices;
  if (n == 0) return;
  ProjectVerticesKernel<<<BlocksFor(n, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, vertices, cam_from_world, k_pixels, screen);
  GH_CUDA_CHECK_LAUNCH("ProjectVerticesKernel");
}

void RasterizeLabels(const MeshShape& shape, const double* screen, const int64_t* faces,
                     const float* face_labels, uint64_t* zbuffer, int32_t* face_ids, float* image,
                     void* stream) {
  const int64_t pixels = shape.batch * shape.height * int64_t(shape.width);
  if (pixels == 0) return;
  const cudaStream_t s = AsStream(stream);
  InitKernel<<<BlocksFor(pixels, kThreads), kThreads, 0, s>>>(pixels, zbuffer, face_ids);
  GH_CUDA_CHECK_LAUNCH("InitKernel");
  const int64_t work = shape.batch * shape.num_faces;
  if (work > 0) {
    ZBufferKernel<0>
        <<<BlocksFor(work, kThreads), kThreads, 0, s>>>(shape, screen, faces, zbuffer, face_ids);
    GH_CUDA_CHECK_LAUNCH("ZBufferKernel<0>");
    ZBufferKernel<1>
        <<<BlocksFor(work, kThreads), kThreads, 0, s>>>(shape, screen, faces, zbuffer, face_ids);
    GH_CUDA_CHECK_LAUNCH("ZBufferKernel<1>");
  }
  LabelKernel<<<BlocksFor(pixels, kThreads), kThreads, 0, s>>>(pixels, face_labels, face_ids,
                                                               image);
  GH_CUDA_CHECK_LAUNCH("LabelKernel");
}

}  // namespace gh::geom::cuda
