#include "splat/projection.h"

#include <cmath>
#include <cstring>
#include <type_traits>

#include "splat/projection_math.h"

namespace gh::splat {
namespace {

template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Mat2 = Eigen::Matrix<T, 2, 2>;
template <typename T>
using Mat23 = Eigen::Matrix<T, 2, 3>;

// True when every one of the n values is finite. Compiled without fast-math (this file has no
// optimize pragma), so the test is not folded away; written on the bits to be sure regardless:
// a float is infinite or NaN exactly when all its exponent bits are set.
template <typename T>
bool AllFinite(const T* values, int n) {
  using Bits = std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>;
  constexpr Bits kExponent = sizeof(T) == 4 ? Bits(0x7f800000u) : Bits(0x7ff0000000000000ull);
  Bits bad = 0;
  for (int i = 0; i < n; ++i) {
    Bits bits;
    std::memcpy(&bits, values + i, sizeof(T));
    bad |= Bits((bits & kExponent) == kExponent);
  }
  return bad == 0;
}

}  // namespace

template <typename T>
PixelCamera<T> MakePixelCamera(const T* world_from_cam, const T* k_norm, int width, int height) {
  PixelCamera<T> cam;
  Mat3<T> rotation;
  Vec3<T> centre;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) rotation(r, c) = world_from_cam[4 * r + c];
    centre(r) = world_from_cam[4 * r + 3];
  }
  // world_from_cam is rigid: its inverse is the transpose.
  cam.cam_from_world_rotation = rotation.transpose();
  cam.cam_from_world_translation = -(cam.cam_from_world_rotation * centre);
  SetPixelIntrinsics(k_norm, width, height, &cam);
  return cam;
}

namespace {

// Intermediates of one Gaussian's projection, shared by the forward and backward passes.
template <typename T>
struct Projection {
  UnitQuat<T> quat;  // normalised quaternion
  Mat3<T> rotation;  // world_from_gaussian
  Mat3<T> m;         // rotation * diag(scale)
  Mat3<T> cov_cam;   // camera-frame 3D covariance
  Vec3<T> mean_cam;
  ClampedTangent<T> tangent;  // clamped x/z, y/z
  Mat23<T> jacobian;
  T cov_a, cov_b, cov_c;  // 2D covariance after dilation
  T det;
};

// Returns false when the Gaussian is culled by the depth range.
template <typename T>
bool ProjectCore(const PixelCamera<T>& cam, const T* mean, const T* quat, const T* scale,
                 const splat::RasterSettings& settings, Projection<T>* p) {
  const Vec3<T> mean_world(mean[0], mean[1], mean[2]);
  p->mean_cam = cam.cam_from_world_rotation * mean_world + cam.cam_from_world_translation;
  const T z = p->mean_cam.z();
  if (!(z >= T(settings.near_plane) && z <= T(settings.far_plane))) return false;
  p->quat = NormalizeQuat(quat);
  RotationFromUnitQuat(p->quat.w, p->quat.x, p->quat.y, p->quat.z, p->rotation);
  p->m = p->rotation * Vec3<T>(scale[0], scale[1], scale[2]).asDiagonal();
  const Mat3<T> m_cam = cam.cam_from_world_rotation * p->m;
  p->cov_cam = m_cam * m_cam.transpose();
  p->tangent = ClampTangent(cam, p->mean_cam.x(), p->mean_cam.y(), z);
  ProjectionJacobian(cam, z, p->tangent, p->jacobian);
  const Mat2<T> cov2d = p->jacobian * p->cov_cam * p->jacobian.transpose();
  p->cov_a = cov2d(0, 0) + T(settings.eps2d);
  p->cov_b = T(0.5) * (cov2d(0, 1) + cov2d(1, 0));
  p->cov_c = cov2d(1, 1) + T(settings.eps2d);
  p->det = p->cov_a * p->cov_c - p->cov_b * p->cov_b;
  return true;
}

}  // namespace

template <typename T>
bool ProjectGaussian(const PixelCamera<T>& cam, const T* mean, const T* quat, const T* scale,
                     T opacity, const splat::RasterSettings& settings, Splat<T>* out) {
  if (!(AllFinite(mean, 3) && AllFinite(quat, 4) && AllFinite(scale, 3) && AllFinite(&opacity, 1)))
    return false;
  if (!(opacity >= T(splat::kSplatMinAlpha))) return false;
  Projection<T> p;
  if (!ProjectCore(cam, mean, quat, scale, settings, &p)) return false;
  if (!(p.det > T(0))) return false;
  return SplatOnScreen(cam, p.mean_cam.x(), p.mean_cam.y(), p.mean_cam.z(), p.cov_a, p.cov_b,
                       p.cov_c, p.det, opacity, settings.width, settings.height, out);
}

template <typename T>
void ProjectGaussianBackward(const PixelCamera<T>& cam, const T* mean, const T* quat,
                             const T* scale, const splat::RasterSettings& settings, T grad_mean_x,
                             T grad_mean_y, T grad_conic_a, T grad_conic_b, T grad_conic_c,
                             T grad_depth, T* grad_mean, T* grad_quat, T* grad_scale) {
  Projection<T> p;
  ProjectCore(cam, mean, quat, scale, settings, &p);
  const T z = p.mean_cam.z();
  const T x = p.mean_cam.x(), y = p.mean_cam.y();
  // Conic = Cov^-1: dL/dCov = -Conic G Conic, G the gradient of the symmetric conic matrix (the
  // off-diagonal conic term appears twice in it, hence the half).
  Mat2<T> conic;
  conic << p.cov_c / p.det, -p.cov_b / p.det, -p.cov_b / p.det, p.cov_a / p.det;
  Mat2<T> g_conic;
  g_conic << grad_conic_a, T(0.5) * grad_conic_b, T(0.5) * grad_conic_b, grad_conic_c;
  const Mat2<T> g_cov2d = -conic * g_conic * conic;
  // Cov2d = J W J^T (+ eps I): dW = J^T G J, dJ = 2 G J W (G and W symmetric).
  const Mat3<T> g_cov_cam = p.jacobian.transpose() * g_cov2d * p.jacobian;
  const Mat23<T> g_jac = T(2) * g_cov2d * p.jacobian * p.cov_cam;
  T g_mean[3];
  MeanCamGradient(cam, x, y, z, p.tangent, grad_mean_x, grad_mean_y, grad_depth, g_jac, g_mean);
  const Vec3<T> g_mean_cam(g_mean[0], g_mean[1], g_mean[2]);
  const Mat3<T>& rcw = cam.cam_from_world_rotation;
  const Vec3<T> g_mean_world = rcw.transpose() * g_mean_cam;
  // W = Rcw M M^T Rcw^T: dM = (dW + dW^T) Rcw M in the camera frame, then back to the world.
  const Mat3<T> g_sigma = rcw.transpose() * g_cov_cam * rcw;
  const Mat3<T> g_m = (g_sigma + g_sigma.transpose()) * p.m;
  Mat3<T> g_rot;
  for (int j = 0; j < 3; ++j) {
    grad_scale[j] = g_m.col(j).dot(p.rotation.col(j));
    g_rot.col(j) = g_m.col(j) * scale[j];
  }
  // dL/d(quaternion) with projection_math.h's formulas, as cuda/projection_bwd.cu. The copy of
  // the quaternion and the order of these lines keep GCC's float vectorisation (and so the last
  // bits of the gradients) what they were when the formulas stood here: through one function, or
  // with the mean's gradient written first, they change.
  const UnitQuat<T> q = p.quat;
  const UnitQuat<T> g_quat = RotationToUnitQuatGradient(q, g_rot);
  for (int i = 0; i < 3; ++i) grad_mean[i] = g_mean_world(i);
  UnitQuatToQuatGradient(q, g_quat, grad_quat);
}

#define GH_SPLAT_INSTANTIATE(T)                                                                 \
  template PixelCamera<T> MakePixelCamera(const T*, const T*, int, int);                        \
  template bool ProjectGaussian(const PixelCamera<T>&, const T*, const T*, const T*, T,         \
                                const splat::RasterSettings&, Splat<T>*);                       \
  template void ProjectGaussianBackward(const PixelCamera<T>&, const T*, const T*, const T*,    \
                                        const splat::RasterSettings&, T, T, T, T, T, T, T*, T*, \
                                        T*);
GH_SPLAT_INSTANTIATE(float)
GH_SPLAT_INSTANTIATE(double)
#undef GH_SPLAT_INSTANTIATE

}  // namespace gh::splat
