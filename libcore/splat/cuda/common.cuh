#pragma once
// Device helpers shared by the splatting .cu files: error checks, small 3x3 matrices, and the
// projection math of splat/projection.cpp written for device code (same operations, same order).
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "splat/cuda/splat_cuda.h"
#include "splat/thresholds.h"

namespace gh::splat::cuda {

inline void Check(cudaError_t status, const char* what, const char* file, int line) {
  if (status != cudaSuccess) {
    throw std::runtime_error(std::string(what) + " failed at " + file + ":" + std::to_string(line) +
                             ": " + cudaGetErrorString(status));
  }
}
#define GH_CUDA_CHECK(expr) ::gh::splat::cuda::Check((expr), #expr, __FILE__, __LINE__)
#define GH_CUDA_CHECK_LAUNCH(name) \
  ::gh::splat::cuda::Check(cudaGetLastError(), "launch of " name, __FILE__, __LINE__)

inline cudaStream_t AsStream(void* stream) { return static_cast<cudaStream_t>(stream); }
inline unsigned BlocksFor(int64_t n, int threads) {
  return static_cast<unsigned>((n + threads - 1) / threads);
}

template <typename T>
struct M3 {
  T m[3][3];
  __host__ __device__ T& operator()(int r, int c) { return m[r][c]; }
  __host__ __device__ T operator()(int r, int c) const { return m[r][c]; }
};

template <typename T>
__device__ inline M3<T> Mul(const M3<T>& a, const M3<T>& b) {
  M3<T> o;
#pragma unroll
  for (int r = 0; r < 3; ++r)
#pragma unroll
    for (int c = 0; c < 3; ++c) o(r, c) = a(r, 0) * b(0, c) + a(r, 1) * b(1, c) + a(r, 2) * b(2, c);
  return o;
}
template <typename T>
__device__ inline M3<T> Transpose(const M3<T>& a) {
  M3<T> o;
#pragma unroll
  for (int r = 0; r < 3; ++r)
#pragma unroll
    for (int c = 0; c < 3; ++c) o(r, c) = a(c, r);
  return o;
}

template <typename T>
__device__ inline T DevMin(T a, T b) {
  return b < a ? b : a;
}
template <typename T>
__device__ inline T DevMax(T a, T b) {
  return a < b ? b : a;
}

// One image's camera in pixels (PixelCamera in splat/projection.h).
template <typename T>
struct DevCamera {
  M3<T> rcw;  // cam_from_world rotation
  T tcw[3];   // cam_from_world translation
  T fx, fy, cx, cy;
  T lim_x_pos, lim_x_neg, lim_y_pos, lim_y_neg;
};

template <typename T>
__device__ inline DevCamera<T> LoadCamera(const T* world_from_cam, const T* k_norm, int width,
                                          int height) {
  DevCamera<T> cam;
  T centre[3];
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) cam.rcw(c, r) = world_from_cam[4 * r + c];  // transpose: rigid
    centre[r] = world_from_cam[4 * r + 3];
  }
  for (int r = 0; r < 3; ++r) {
    cam.tcw[r] =
        -(cam.rcw(r, 0) * centre[0] + cam.rcw(r, 1) * centre[1] + cam.rcw(r, 2) * centre[2]);
  }
  cam.fx = k_norm[0] * width;
  cam.cx = k_norm[2] * width;
  cam.fy = k_norm[4] * height;
  cam.cy = k_norm[5] * height;
  const T tan_fovx = T(0.5) * width / cam.fx;
  const T tan_fovy = T(0.5) * height / cam.fy;
  const T clamp = T(kSplatFovClampFraction);
  cam.lim_x_pos = (width - cam.cx) / cam.fx + clamp * tan_fovx;
  cam.lim_x_neg = cam.cx / cam.fx + clamp * tan_fovx;
  cam.lim_y_pos = (height - cam.cy) / cam.fy + clamp * tan_fovy;
  cam.lim_y_neg = cam.cy / cam.fy + clamp * tan_fovy;
  return cam;
}

template <typename T>
__device__ inline M3<T> RotationFromUnitQuat(T w, T x, T y, T z) {
  M3<T> r;
  r(0, 0) = 1 - 2 * (y * y + z * z);
  r(0, 1) = 2 * (x * y - w * z);
  r(0, 2) = 2 * (x * z + w * y);
  r(1, 0) = 2 * (x * y + w * z);
  r(1, 1) = 1 - 2 * (x * x + z * z);
  r(1, 2) = 2 * (y * z - w * x);
  r(2, 0) = 2 * (x * z - w * y);
  r(2, 1) = 2 * (y * z + w * x);
  r(2, 2) = 1 - 2 * (x * x + y * y);
  return r;
}

// Intermediates of one Gaussian's projection (Projection<T> in projection.cpp).
template <typename T>
struct DevProjection {
  T quat_norm;
  T qw, qx, qy, qz;
  M3<T> rotation;  // world_from_gaussian
  M3<T> m;         // rotation * diag(scale)
  M3<T> cov_cam;   // camera-frame 3D covariance
  T mean_cam[3];
  T u, v;
  bool u_clamped, v_clamped;
  T jac[2][3];
  T cov_a, cov_b, cov_c;  // dilated 2D covariance
  T det;
};

// Returns false when the depth range culls the Gaussian (ProjectCore in projection.cpp).
template <typename T>
__device__ inline bool ProjectCore(const DevCamera<T>& cam, const T* mean, const T* quat,
                                   const T* scale, T near_plane, T far_plane, T eps2d,
                                   DevProjection<T>* p) {
  for (int r = 0; r < 3; ++r) {
    p->mean_cam[r] =
        cam.rcw(r, 0) * mean[0] + cam.rcw(r, 1) * mean[1] + cam.rcw(r, 2) * mean[2] + cam.tcw[r];
  }
  const T z = p->mean_cam[2];
  if (!(z >= near_plane && z <= far_plane)) return false;
  const T norm =
      sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  p->quat_norm = norm;
  if (norm > T(0)) {
    p->qw = quat[0] / norm;
    p->qx = quat[1] / norm;
    p->qy = quat[2] / norm;
    p->qz = quat[3] / norm;
  } else {  // a zero quaternion is read as the identity rotation
    p->qw = 1;
    p->qx = p->qy = p->qz = 0;
  }
  p->rotation = RotationFromUnitQuat(p->qw, p->qx, p->qy, p->qz);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p->m(r, c) = p->rotation(r, c) * scale[c];
  const M3<T> m_cam = Mul(cam.rcw, p->m);
  p->cov_cam = Mul(m_cam, Transpose(m_cam));
  const T x_over_z = p->mean_cam[0] / z;
  const T y_over_z = p->mean_cam[1] / z;
  p->u = DevMin(cam.lim_x_pos, DevMax(-cam.lim_x_neg, x_over_z));
  p->v = DevMin(cam.lim_y_pos, DevMax(-cam.lim_y_neg, y_over_z));
  p->u_clamped = p->u != x_over_z;
  p->v_clamped = p->v != y_over_z;
  p->jac[0][0] = cam.fx / z;
  p->jac[0][1] = 0;
  p->jac[0][2] = -cam.fx * p->u / z;
  p->jac[1][0] = 0;
  p->jac[1][1] = cam.fy / z;
  p->jac[1][2] = -cam.fy * p->v / z;
  // cov2d = J W J^T
  T jw[2][3];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      jw[r][c] = p->jac[r][0] * p->cov_cam(0, c) + p->jac[r][1] * p->cov_cam(1, c) +
                 p->jac[r][2] * p->cov_cam(2, c);
  T cov2d[2][2];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c)
      cov2d[r][c] = jw[r][0] * p->jac[c][0] + jw[r][1] * p->jac[c][1] + jw[r][2] * p->jac[c][2];
  p->cov_a = cov2d[0][0] + eps2d;
  p->cov_b = T(0.5) * (cov2d[0][1] + cov2d[1][0]);
  p->cov_c = cov2d[1][1] + eps2d;
  p->det = p->cov_a * p->cov_c - p->cov_b * p->cov_b;
  return true;
}

}  // namespace gh::splat::cuda
