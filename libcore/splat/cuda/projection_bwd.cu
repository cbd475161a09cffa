// Backward of the EWA projection: screen-space gradients (pixel mean, conic, depth) to the mean,
// quaternion and scale of each Gaussian (ProjectGaussianBackward in splat/projection.cpp, one
// thread per Gaussian).
#include "splat/cuda/common.cuh"

namespace gh::splat::cuda {
namespace {

template <typename T>
__device__ void ProjectOneBackward(const DevCamera<T>& cam, const T* mean, const T* quat,
                                   const T* scale, const SplatShape& shape, const T* gs,
                                   T grad_depth, T* grad_mean, T* grad_quat, T* grad_scale) {
  DevProjection<T> p;
  ProjectCore(cam, mean, quat, scale, T(shape.near_plane), T(shape.far_plane), T(shape.eps2d), &p);
  const T z = p.mean_cam[2], x = p.mean_cam[0], y = p.mean_cam[1];
  const T grad_mean_x = gs[0], grad_mean_y = gs[1];
  // Conic = Cov^-1: dL/dCov = -Conic G Conic, G the symmetric conic gradient (b counts twice).
  const T ia = p.cov_c / p.det, ib = -p.cov_b / p.det, ic = p.cov_a / p.det;
  const T ga = gs[2], gb = T(0.5) * gs[3], gc = gs[4];
  // conic * g_conic
  const T t00 = ia * ga + ib * gb, t01 = ia * gb + ib * gc;
  const T t10 = ib * ga + ic * gb, t11 = ib * gb + ic * gc;
  T g_cov2d[2][2];
  g_cov2d[0][0] = -(t00 * ia + t01 * ib);
  g_cov2d[0][1] = -(t00 * ib + t01 * ic);
  g_cov2d[1][0] = -(t10 * ia + t11 * ib);
  g_cov2d[1][1] = -(t10 * ib + t11 * ic);
  // dW = J^T G J, dJ = 2 G J W.
  M3<T> g_cov_cam;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) {
      T s = 0;
      for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j) s += p.jac(i, r) * g_cov2d[i][j] * p.jac(j, c);
      g_cov_cam(r, c) = s;
    }
  T gj[2][3];  // G J
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      gj[r][c] = g_cov2d[r][0] * p.jac(0, c) + g_cov2d[r][1] * p.jac(1, c);
  M23<T> g_jac;
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 3; ++c)
      g_jac(r, c) = T(2) * (gj[r][0] * p.cov_cam(0, c) + gj[r][1] * p.cov_cam(1, c) +
                            gj[r][2] * p.cov_cam(2, c));
  T g_mean_cam[3];
  MeanCamGradient(cam, x, y, z, p.tangent, grad_mean_x, grad_mean_y, grad_depth, g_jac, g_mean_cam);
  const M3<T>& rcw = cam.rcw;
  for (int i = 0; i < 3; ++i) {
    grad_mean[i] =
        rcw(0, i) * g_mean_cam[0] + rcw(1, i) * g_mean_cam[1] + rcw(2, i) * g_mean_cam[2];
  }
  // W = Rcw M M^T Rcw^T: dM = (dSigma + dSigma^T) M, dSigma = Rcw^T dW Rcw.
  const M3<T> g_sigma = Mul(Transpose(rcw), Mul(g_cov_cam, rcw));
  M3<T> g_sym;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) g_sym(r, c) = g_sigma(r, c) + g_sigma(c, r);
  const M3<T> g_m = Mul(g_sym, p.m);
  M3<T> d;  // dL/d(rotation)
  for (int j = 0; j < 3; ++j) {
    grad_scale[j] =
        g_m(0, j) * p.rotation(0, j) + g_m(1, j) * p.rotation(1, j) + g_m(2, j) * p.rotation(2, j);
    for (int r = 0; r < 3; ++r) d(r, j) = g_m(r, j) * scale[j];
  }
  UnitQuatToQuatGradient(p.quat, RotationToUnitQuatGradient(p.quat, d), grad_quat);
}

template <typename T>
__global__ void ProjectBackwardKernel(SplatShape shape, const T* __restrict__ means,
                                      const T* __restrict__ quats, const T* __restrict__ scales,
                                      const T* __restrict__ world_from_cam,
                                      const T* __restrict__ k_norm,
                                      const ScreenSplat<T>* __restrict__ splats,
                                      const T* __restrict__ grad_screen,
                                      const T* __restrict__ grad_depth, T* grad_means,
                                      T* grad_quats, T* grad_scales, T* grad_opacities) {
  const int64_t g = blockIdx.x * int64_t(blockDim.x) + threadIdx.x;
  if (g >= shape.batch * shape.count) return;
  T* gm = grad_means + 3 * g;
  T* gq = grad_quats + 4 * g;
  T* gsc = grad_scales + 3 * g;
  if (!splats[g].visible) {  // culled Gaussians get zero gradients
    for (int i = 0; i < 3; ++i) gm[i] = gsc[i] = 0;
    for (int i = 0; i < 4; ++i) gq[i] = 0;
    grad_opacities[g] = 0;
    return;
  }
  const int64_t b = g / shape.count;
  const DevCamera<T> cam =
      LoadCamera(world_from_cam + 16 * b, k_norm + 9 * b, shape.width, shape.height);
  const T* gs = grad_screen + 6 * g;
  grad_opacities[g] = gs[5];
  ProjectOneBackward(cam, means + 3 * g, quats + 4 * g, scales + 3 * g, shape, gs, grad_depth[g],
                     gm, gq, gsc);
}

}  // namespace

template <typename T>
void ProjectBackward(const SplatShape& shape, const T* means, const T* quats, const T* scales,
                     const T* world_from_cam, const T* k_norm, const ScreenSplat<T>* splats,
                     const T* grad_screen, const T* grad_depth, T* grad_means, T* grad_quats,
                     T* grad_scales, T* grad_opacities, void* stream) {
  const int64_t total = shape.batch * shape.count;
  if (total == 0) return;
  constexpr int kThreads = 128;
  ProjectBackwardKernel<T><<<BlocksFor(total, kThreads), kThreads, 0, AsStream(stream)>>>(
      shape, means, quats, scales, world_from_cam, k_norm, splats, grad_screen, grad_depth,
      grad_means, grad_quats, grad_scales, grad_opacities);
  GH_CUDA_CHECK_LAUNCH("ProjectBackwardKernel");
}

#define GH_INSTANTIATE(T)                                                                       \
  template void ProjectBackward<T>(const SplatShape&, const T*, const T*, const T*, const T*,   \
                                   const T*, const ScreenSplat<T>*, const T*, const T*, T*, T*, \
                                   T*, T*, void*);
GH_INSTANTIATE(float)
GH_INSTANTIATE(double)
#undef GH_INSTANTIATE

}  // namespace gh::splat::cuda
