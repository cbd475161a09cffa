#pragma once
// Device helpers shared by the splatting .cu files: error checks, small matrices, and the
// projection of splat/projection.cpp for device code: the scalar formulas are those of
// splat/projection_math.h, the matrix products written out here.
#include <cuda_runtime.h>

#include <stdexcept>
#include <string>

#include "base/cuda_check.cuh"
#include "base/host_device.h"
#include "splat/cuda/splat_cuda.h"
#include "splat/projection_math.h"
#include "splat/thresholds.h"

namespace gh::splat::cuda {

using gh::cuda::AsStream;
using gh::cuda::BlocksFor;

template <typename T>
struct M3 {
  T m[3][3];
  __host__ __device__ T& operator()(int r, int c) { return m[r][c]; }
  __host__ __device__ T operator()(int r, int c) const { return m[r][c]; }
};

template <typename T>
struct M23 {
  T m[2][3];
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
  SetPixelIntrinsics(k_norm, width, height, &cam);
  return cam;
}

// Intermediates of one Gaussian's projection (Projection<T> in projection.cpp).
template <typename T>
struct DevProjection {
  UnitQuat<T> quat;
  M3<T> rotation;  // world_from_gaussian
  M3<T> m;         // rotation * diag(scale)
  M3<T> cov_cam;   // camera-frame 3D covariance
  T mean_cam[3];
  ClampedTangent<T> tangent;  // clamped x/z, y/z
  M23<T> jac;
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
  p->quat = NormalizeQuat(quat);
  RotationFromUnitQuat(p->quat.w, p->quat.x, p->quat.y, p->quat.z, p->rotation);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) p->m(r, c) = p->rotation(r, c) * scale[c];
  const M3<T> m_cam = Mul(cam.rcw, p->m);
  p->cov_cam = Mul(m_cam, Transpose(m_cam));
  p->tangent = ClampTangent(cam, p->mean_cam[0], p->mean_cam[1], z);
  ProjectionJacobian(cam, z, p->tangent, p->jac);
  // cov2d = J W J^T
  T jw[2][3];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      jw[r][c] = p->jac(r, 0) * p->cov_cam(0, c) + p->jac(r, 1) * p->cov_cam(1, c) +
                 p->jac(r, 2) * p->cov_cam(2, c);
  T cov2d[2][2];
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c)
      cov2d[r][c] = jw[r][0] * p->jac(c, 0) + jw[r][1] * p->jac(c, 1) + jw[r][2] * p->jac(c, 2);
  p->cov_a = cov2d[0][0] + eps2d;
  p->cov_b = T(0.5) * (cov2d[0][1] + cov2d[1][0]);
  p->cov_c = cov2d[1][1] + eps2d;
  p->det = p->cov_a * p->cov_c - p->cov_b * p->cov_b;
  return true;
}

}  // namespace gh::splat::cuda
