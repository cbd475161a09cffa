#pragma once
// EWA projection of 3D Gaussians to screen-space splats and its backward pass, for the splatting
// kernels (kernel.cpp). Kept in its own file, compiled with IEEE semantics (the raster file assumes
// finite math): Eigen inlines here, and Gaussians with non-finite parameters are culled reliably.
#include <Eigen/Core>
#include <cstdint>

#include "splat/render.h"

namespace gh::splat {

// One image's camera in pixels, with gsplat's clamp of the projected direction to the field of view
// plus 30% (keeps the Jacobian of Gaussians far outside the image bounded).
template <typename T>
struct PixelCamera {
  Eigen::Matrix<T, 3, 3> cam_from_world_rotation;
  Eigen::Matrix<T, 3, 1> cam_from_world_translation;
  T fx, fy, cx, cy;
  T lim_x_pos, lim_x_neg, lim_y_pos, lim_y_neg;
};

template <typename T>
PixelCamera<T> MakePixelCamera(const T* world_from_cam, const T* k_norm, int width, int height);

// Screen-space result of one Gaussian: pixel mean, conic, depth and its pixel rectangle.
template <typename T>
struct Splat {
  T mean_x, mean_y, conic_a, conic_b, conic_c, opacity, depth;
  T extent_sq;  // squared Mahalanobis radius where alpha falls to 1/255 (d^T conic d <= extent_sq)
  int32_t col0, row0, col1, row1;  // inclusive pixel range of the extent, clipped to the image
};

// Returns false when the Gaussian is culled: a non-finite mean, quaternion, scale or opacity, an
// opacity below 1/255, depth outside [near, far], a degenerate 2D covariance, or off the image.
template <typename T>
bool ProjectGaussian(const PixelCamera<T>& cam, const T* mean, const T* quat, const T* scale,
                     T opacity, const splat::RasterSettings& settings, Splat<T>* out);

// Backward of ProjectGaussian's pixel mean, conic and depth to mean, quaternion and scale.
template <typename T>
void ProjectGaussianBackward(const PixelCamera<T>& cam, const T* mean, const T* quat,
                             const T* scale, const splat::RasterSettings& settings, T grad_mean_x,
                             T grad_mean_y, T grad_conic_a, T grad_conic_b, T grad_conic_c,
                             T grad_depth, T* grad_mean, T* grad_quat, T* grad_scale);

}  // namespace gh::splat
