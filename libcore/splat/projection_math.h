#pragma once
// The scalar formulas of the EWA projection and its backward pass, written once for the CPU
// (projection.cpp, where Eigen does the matrix products) and the CUDA kernels
// (cuda/projection_fwd.cu, cuda/projection_bwd.cu). Torch-free and Eigen-free, so that nvcc
// compiles it. Camera: PixelCamera (projection.h) or cuda::DevCamera (fields fx, fy, cx, cy,
// lim_x_pos, lim_x_neg, lim_y_pos, lim_y_neg); Mat3: a 3x3 matrix with operator()(row, col).
#include "base/host_device.h"
#include "splat/thresholds.h"

namespace gh::splat {

// The intrinsics k_norm [3,3] (normalised by the image size) in pixels, and gsplat's clamp of the
// projected direction to the field of view plus 30% (keeps the Jacobian of Gaussians far outside
// the image bounded), into cam.
template <typename T, typename Camera>
GH_HD inline void SetPixelIntrinsics(const T* k_norm, int width, int height, Camera* cam) {
  cam->fx = k_norm[0] * width;
  cam->cx = k_norm[2] * width;
  cam->fy = k_norm[4] * height;
  cam->cy = k_norm[5] * height;
  const T tan_fovx = T(0.5) * width / cam->fx;
  const T tan_fovy = T(0.5) * height / cam->fy;
  const T clamp = T(splat::kSplatFovClampFraction);
  cam->lim_x_pos = (width - cam->cx) / cam->fx + clamp * tan_fovx;
  cam->lim_x_neg = cam->cx / cam->fx + clamp * tan_fovx;
  cam->lim_y_pos = (height - cam->cy) / cam->fy + clamp * tan_fovy;
  cam->lim_y_neg = cam->cy / cam->fy + clamp * tan_fovy;
}

// The unit quaternion q / |q| (w, x, y, z) of quat [4], and |q|; a zero quaternion is read as the
// identity rotation.
template <typename T>
struct UnitQuat {
  T norm;
  T w, x, y, z;
};
template <typename T>
GH_HD inline UnitQuat<T> NormalizeQuat(const T* quat) {
  UnitQuat<T> q;
  q.norm = Sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
  if (q.norm > T(0)) {
    q.w = quat[0] / q.norm;
    q.x = quat[1] / q.norm;
    q.y = quat[2] / q.norm;
    q.z = quat[3] / q.norm;
  } else {
    q.w = 1;
    q.x = q.y = q.z = 0;
  }
  return q;
}

// The rotation matrix of the unit quaternion (w, x, y, z) into r.
template <typename T, typename Mat3>
GH_HD inline void RotationFromUnitQuat(T w, T x, T y, T z, Mat3& r) {
  r(0, 0) = 1 - 2 * (y * y + z * z);
  r(0, 1) = 2 * (x * y - w * z);
  r(0, 2) = 2 * (x * z + w * y);
  r(1, 0) = 2 * (x * y + w * z);
  r(1, 1) = 1 - 2 * (x * x + z * z);
  r(1, 2) = 2 * (y * z - w * x);
  r(2, 0) = 2 * (x * z - w * y);
  r(2, 1) = 2 * (y * z + w * x);
  r(2, 2) = 1 - 2 * (x * x + y * y);
}

// dL/d(w, x, y, z) of the unit quaternion q from d = dL/d(rotation) of its rotation
// (RotationFromUnitQuat), as a UnitQuat (norm unset).
template <typename T, typename Mat3>
GH_HD inline UnitQuat<T> RotationToUnitQuatGradient(const UnitQuat<T>& q, const Mat3& d) {
  const T w = q.w, qx = q.x, qy = q.y, qz = q.z;
  UnitQuat<T> g;
  g.w = 2 *
        (-qz * d(0, 1) + qy * d(0, 2) + qz * d(1, 0) - qx * d(1, 2) - qy * d(2, 0) + qx * d(2, 1));
  g.x = 2 * (qy * d(0, 1) + qz * d(0, 2) + qy * d(1, 0) - 2 * qx * d(1, 1) - w * d(1, 2) +
             qz * d(2, 0) + w * d(2, 1) - 2 * qx * d(2, 2));
  g.y = 2 * (-2 * qy * d(0, 0) + qx * d(0, 1) + w * d(0, 2) + qx * d(1, 0) + qz * d(1, 2) -
             w * d(2, 0) + qz * d(2, 1) - 2 * qy * d(2, 2));
  g.z = 2 * (-2 * qz * d(0, 0) - w * d(0, 1) + qx * d(0, 2) + w * d(1, 0) - 2 * qz * d(1, 1) +
             qy * d(1, 2) + qx * d(2, 0) + qy * d(2, 1));
  g.norm = 0;
  return g;
}

// dL/d(quat) [4] of the raw quaternion from g, that of q = NormalizeQuat(quat): through q / |q|,
// which drops the radial part and divides by |q|. Zero for a zero quaternion.
template <typename T>
GH_HD inline void UnitQuatToQuatGradient(const UnitQuat<T>& q, const UnitQuat<T>& g, T* grad_quat) {
  if (q.norm > T(0)) {
    const T radial = q.w * g.w + q.x * g.x + q.y * g.y + q.z * g.z;
    grad_quat[0] = (g.w - q.w * radial) / q.norm;
    grad_quat[1] = (g.x - q.x * radial) / q.norm;
    grad_quat[2] = (g.y - q.y * radial) / q.norm;
    grad_quat[3] = (g.z - q.z * radial) / q.norm;
  } else {
    grad_quat[0] = grad_quat[1] = grad_quat[2] = grad_quat[3] = 0;
  }
}

// x/z and y/z clamped to the camera's field of view plus 30% (gsplat), where the Jacobian of the
// perspective projection is taken.
template <typename T>
struct ClampedTangent {
  T u, v;
  bool u_clamped, v_clamped;
};
template <typename T, typename Camera>
GH_HD inline ClampedTangent<T> ClampTangent(const Camera& cam, T x, T y, T z) {
  ClampedTangent<T> t;
  const T x_over_z = x / z;
  const T y_over_z = y / z;
  t.u = Min(cam.lim_x_pos, Max(-cam.lim_x_neg, x_over_z));
  t.v = Min(cam.lim_y_pos, Max(-cam.lim_y_neg, y_over_z));
  t.u_clamped = t.u != x_over_z;
  t.v_clamped = t.v != y_over_z;
  return t;
}

// The Jacobian j (2x3, j(row, col)) of the perspective projection at depth z, tangent t.
template <typename T, typename Camera, typename Jac>
GH_HD inline void ProjectionJacobian(const Camera& cam, T z, const ClampedTangent<T>& t, Jac& j) {
  j(0, 0) = cam.fx / z;
  j(0, 1) = 0;
  j(0, 2) = -cam.fx * t.u / z;
  j(1, 0) = 0;
  j(1, 1) = cam.fy / z;
  j(1, 2) = -cam.fy * t.v / z;
}

// The screen-space splat of a Gaussian at camera-frame mean (x, y, z) with dilated 2D covariance
// [[cov_a, cov_b], [cov_b, cov_c]] (det > 0): pixel mean, conic, opacity, depth, the squared extent
// and its pixel rectangle, into out (Splat, or cuda::ScreenSplat). False when the rectangle misses
// the width x height image.
template <typename T, typename Camera, typename S>
GH_HD inline bool SplatOnScreen(const Camera& cam, T x, T y, T z, T cov_a, T cov_b, T cov_c, T det,
                                T opacity, int width, int height, S* out) {
  out->mean_x = cam.fx * x / z + cam.cx;
  out->mean_y = cam.fy * y / z + cam.cy;
  out->conic_a = cov_c / det;
  out->conic_b = -cov_b / det;
  out->conic_c = cov_a / det;
  out->opacity = opacity;
  out->depth = z;
  // Beyond this many standard deviations alpha = opacity * exp(-sigma) is below 1/255 (the 3.33
  // cap binds only for opacities above 1).
  const T extent =
      Min(T(splat::kSplatMaxSigmas), Sqrt(T(2) * Log(opacity / T(splat::kSplatMinAlpha))));
  out->extent_sq = extent * extent;
  const T radius_x = extent * Sqrt(cov_a);
  const T radius_y = extent * Sqrt(cov_c);
  // Pixels whose centre j + 0.5 lies within the extent, with 0.01 px of slack for rounding.
  const T slack = T(0.01);
  const T col0 = Ceil(out->mean_x - radius_x - T(0.5) - slack);
  const T col1 = Floor(out->mean_x + radius_x - T(0.5) + slack);
  const T row0 = Ceil(out->mean_y - radius_y - T(0.5) - slack);
  const T row1 = Floor(out->mean_y + radius_y - T(0.5) + slack);
  if (!(col1 >= 0 && row1 >= 0 && col0 <= width - 1 && row0 <= height - 1)) return false;
  out->col0 = static_cast<int32_t>(Max(T(0), col0));
  out->row0 = static_cast<int32_t>(Max(T(0), row0));
  out->col1 = static_cast<int32_t>(Min(T(width - 1), col1));
  out->row1 = static_cast<int32_t>(Min(T(height - 1), row1));
  return true;
}

// dL/d(camera-frame mean) g [3] from the gradients of the pixel mean, of the depth and of the
// Jacobian g_jac(r, c) (2x3) of the projection at camera-frame mean (x, y, z) with tangent t.
template <typename T, typename Camera, typename Jac>
GH_HD inline void MeanCamGradient(const Camera& cam, T x, T y, T z, const ClampedTangent<T>& t,
                                  T grad_mean_x, T grad_mean_y, T grad_depth, const Jac& g_jac,
                                  T* g) {
  g[0] = cam.fx / z * grad_mean_x;
  g[1] = cam.fy / z * grad_mean_y;
  g[2] = -cam.fx * x / (z * z) * grad_mean_x - cam.fy * y / (z * z) * grad_mean_y + grad_depth;
  // J = [[fx/z, 0, -fx u/z], [0, fy/z, -fy v/z]] with u = clamp(x/z), v = clamp(y/z).
  g[2] += -cam.fx / (z * z) * g_jac(0, 0) - cam.fy / (z * z) * g_jac(1, 1) +
          cam.fx * t.u / (z * z) * g_jac(0, 2) + cam.fy * t.v / (z * z) * g_jac(1, 2);
  const T g_u = -cam.fx / z * g_jac(0, 2);
  const T g_v = -cam.fy / z * g_jac(1, 2);
  if (!t.u_clamped) {
    g[0] += g_u / z;
    g[2] += -g_u * x / (z * z);
  }
  if (!t.v_clamped) {
    g[1] += g_v / z;
    g[2] += -g_v * y / (z * z);
  }
}

}  // namespace gh::splat
