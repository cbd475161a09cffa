// Splatting kernels: EWA projection, depth sort, tile binning, front-to-back compositing and their
// hand-written backward passes. Layout and thresholds follow gsplat (../shared/notes/splatting.md).
// GCC if-converts the float selects of the pixel loops (and so vectorises them) only when it may
// assume no traps, no NaNs and no signed zeros; otherwise the scalar fallback runs, ~10x slower.
// Inputs must therefore be finite (a NaN Gaussian renders unpredictably rather than as nothing).
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-trapping-math", "no-signed-zeros", "finite-math-only")
#endif
#include "splat/kernel.h"

#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <limits>
#include <numeric>
#include <vector>

#include "base/error.h"
#include "splat/fast_exp.h"

namespace gh::splat {
namespace {

constexpr int kTile = kSplatTileSize;
constexpr int kTilePixels = kTile * kTile;
constexpr int kParams = 6;  // compact_params columns

template <typename T>
using Mat3 = Eigen::Matrix<T, 3, 3>;
template <typename T>
using Vec3 = Eigen::Matrix<T, 3, 1>;
template <typename T>
using Mat2 = Eigen::Matrix<T, 2, 2>;
template <typename T>
using Mat23 = Eigen::Matrix<T, 2, 3>;

int NumThreads() { return std::max(1, at::get_num_threads()); }

// std::min / std::max come from headers compiled before the optimize pragma above, and GCC does not
// inline across differing options: local versions keep the pixel loops call-free (and vectorised).
template <typename T>
inline T Min(T a, T b) {
  return b < a ? b : a;
}
template <typename T>
inline T Max(T a, T b) {
  return a < b ? b : a;
}

// One image's camera in pixels, with gsplat's clamp of the projected direction to the field of view
// plus 30% (keeps the Jacobian of Gaussians far outside the image bounded).
template <typename T>
struct PixelCamera {
  Mat3<T> cam_from_world_rotation;
  Vec3<T> cam_from_world_translation;
  T fx, fy, cx, cy;
  T lim_x_pos, lim_x_neg, lim_y_pos, lim_y_neg;
};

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
  cam.fx = k_norm[0] * width;
  cam.cx = k_norm[2] * width;
  cam.fy = k_norm[4] * height;
  cam.cy = k_norm[5] * height;
  const T tan_fovx = T(0.5) * width / cam.fx;
  const T tan_fovy = T(0.5) * height / cam.fy;
  cam.lim_x_pos = (width - cam.cx) / cam.fx + T(kSplatFovClampFraction) * tan_fovx;
  cam.lim_x_neg = cam.cx / cam.fx + T(kSplatFovClampFraction) * tan_fovx;
  cam.lim_y_pos = (height - cam.cy) / cam.fy + T(kSplatFovClampFraction) * tan_fovy;
  cam.lim_y_neg = cam.cy / cam.fy + T(kSplatFovClampFraction) * tan_fovy;
  return cam;
}

template <typename T>
Mat3<T> RotationFromUnitQuat(T w, T x, T y, T z) {
  Mat3<T> r;
  r << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return r;
}

// Intermediates of one Gaussian's projection, shared by the forward and backward passes.
template <typename T>
struct Projection {
  T quat_norm;
  T qw, qx, qy, qz;  // normalised quaternion
  Mat3<T> rotation;  // world_from_gaussian
  Mat3<T> m;         // rotation * diag(scale)
  Mat3<T> cov_cam;   // camera-frame 3D covariance
  Vec3<T> mean_cam;
  T u, v;  // clamped x/z, y/z
  bool u_clamped, v_clamped;
  Mat23<T> jacobian;
  T cov_a, cov_b, cov_c;  // 2D covariance after dilation
  T det;
};

// Returns false when the Gaussian is culled by the depth range.
template <typename T>
bool ProjectCore(const PixelCamera<T>& cam, const T* mean, const T* quat, const T* scale,
                 const RasterSettings& settings, Projection<T>* p) {
  const Vec3<T> mean_world(mean[0], mean[1], mean[2]);
  p->mean_cam = cam.cam_from_world_rotation * mean_world + cam.cam_from_world_translation;
  const T z = p->mean_cam.z();
  if (!(z >= T(settings.near_plane) && z <= T(settings.far_plane))) return false;
  const T norm =
      std::sqrt(quat[0] * quat[0] + quat[1] * quat[1] + quat[2] * quat[2] + quat[3] * quat[3]);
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
  p->m = p->rotation * Vec3<T>(scale[0], scale[1], scale[2]).asDiagonal();
  const Mat3<T> m_cam = cam.cam_from_world_rotation * p->m;
  p->cov_cam = m_cam * m_cam.transpose();
  const T x_over_z = p->mean_cam.x() / z;
  const T y_over_z = p->mean_cam.y() / z;
  p->u = Min(cam.lim_x_pos, Max(-cam.lim_x_neg, x_over_z));
  p->v = Min(cam.lim_y_pos, Max(-cam.lim_y_neg, y_over_z));
  p->u_clamped = p->u != x_over_z;
  p->v_clamped = p->v != y_over_z;
  p->jacobian << cam.fx / z, 0, -cam.fx * p->u / z,  //
      0, cam.fy / z, -cam.fy * p->v / z;
  const Mat2<T> cov2d = p->jacobian * p->cov_cam * p->jacobian.transpose();
  p->cov_a = cov2d(0, 0) + T(settings.eps2d);
  p->cov_b = T(0.5) * (cov2d(0, 1) + cov2d(1, 0));
  p->cov_c = cov2d(1, 1) + T(settings.eps2d);
  p->det = p->cov_a * p->cov_c - p->cov_b * p->cov_b;
  return true;
}

// Screen-space result of one Gaussian: pixel mean, conic, depth and its tile rectangle.
template <typename T>
struct Splat {
  T mean_x, mean_y, conic_a, conic_b, conic_c, opacity, depth;
  int32_t tile_x0, tile_y0, tile_x1, tile_y1;  // inclusive tile range
};

template <typename T>
bool ProjectGaussian(const PixelCamera<T>& cam, const T* mean, const T* quat, const T* scale,
                     T opacity, const RasterSettings& settings, Splat<T>* out) {
  if (!(opacity >= T(kSplatMinAlpha))) return false;
  Projection<T> p;
  if (!ProjectCore(cam, mean, quat, scale, settings, &p)) return false;
  if (!(p.det > T(0))) return false;
  const T z = p.mean_cam.z();
  out->mean_x = cam.fx * p.mean_cam.x() / z + cam.cx;
  out->mean_y = cam.fy * p.mean_cam.y() / z + cam.cy;
  out->conic_a = p.cov_c / p.det;
  out->conic_b = -p.cov_b / p.det;
  out->conic_c = p.cov_a / p.det;
  out->opacity = opacity;
  out->depth = z;
  // Beyond this many standard deviations alpha = opacity * exp(-sigma) is below 1/255.
  const T extent = Min(T(kSplatMaxSigmas), std::sqrt(T(2) * std::log(opacity / T(kSplatMinAlpha))));
  const T radius_x = extent * std::sqrt(p.cov_a);
  const T radius_y = extent * std::sqrt(p.cov_c);
  // Pixels whose centre j + 0.5 lies within the extent, with 0.01 px of slack for rounding.
  const T slack = T(0.01);
  const T col0 = std::ceil(out->mean_x - radius_x - T(0.5) - slack);
  const T col1 = std::floor(out->mean_x + radius_x - T(0.5) + slack);
  const T row0 = std::ceil(out->mean_y - radius_y - T(0.5) - slack);
  const T row1 = std::floor(out->mean_y + radius_y - T(0.5) + slack);
  const int width = settings.width, height = settings.height;
  if (!(col1 >= 0 && row1 >= 0 && col0 <= width - 1 && row0 <= height - 1)) return false;
  out->tile_x0 = static_cast<int32_t>(Max(T(0), col0)) / kTile;
  out->tile_y0 = static_cast<int32_t>(Max(T(0), row0)) / kTile;
  out->tile_x1 = static_cast<int32_t>(Min(T(width - 1), col1)) / kTile;
  out->tile_y1 = static_cast<int32_t>(Min(T(height - 1), row1)) / kTile;
  return true;
}

// Backward of ProjectGaussian's pixel mean, conic and depth to mean, quaternion and scale.
template <typename T>
void ProjectGaussianBackward(const PixelCamera<T>& cam, const T* mean, const T* quat,
                             const T* scale, const RasterSettings& settings, T grad_mean_x,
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
  Vec3<T> g_mean_cam(
      cam.fx / z * grad_mean_x, cam.fy / z * grad_mean_y,
      -cam.fx * x / (z * z) * grad_mean_x - cam.fy * y / (z * z) * grad_mean_y + grad_depth);
  // J = [[fx/z, 0, -fx u/z], [0, fy/z, -fy v/z]] with u = clamp(x/z), v = clamp(y/z).
  g_mean_cam.z() += -cam.fx / (z * z) * g_jac(0, 0) - cam.fy / (z * z) * g_jac(1, 1) +
                    cam.fx * p.u / (z * z) * g_jac(0, 2) + cam.fy * p.v / (z * z) * g_jac(1, 2);
  const T g_u = -cam.fx / z * g_jac(0, 2);
  const T g_v = -cam.fy / z * g_jac(1, 2);
  if (!p.u_clamped) {
    g_mean_cam.x() += g_u / z;
    g_mean_cam.z() += -g_u * x / (z * z);
  }
  if (!p.v_clamped) {
    g_mean_cam.y() += g_v / z;
    g_mean_cam.z() += -g_v * y / (z * z);
  }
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
  const T w = p.qw, qx = p.qx, qy = p.qy, qz = p.qz;
  const Mat3<T>& d = g_rot;
  T g_w = 2 * (-qz * d(0, 1) + qy * d(0, 2) + qz * d(1, 0) - qx * d(1, 2) - qy * d(2, 0) +
               qx * d(2, 1));
  T g_x = 2 * (qy * d(0, 1) + qz * d(0, 2) + qy * d(1, 0) - 2 * qx * d(1, 1) - w * d(1, 2) +
               qz * d(2, 0) + w * d(2, 1) - 2 * qx * d(2, 2));
  T g_y = 2 * (-2 * qy * d(0, 0) + qx * d(0, 1) + w * d(0, 2) + qx * d(1, 0) + qz * d(1, 2) -
               w * d(2, 0) + qz * d(2, 1) - 2 * qy * d(2, 2));
  T g_z = 2 * (-2 * qz * d(0, 0) - w * d(0, 1) + qx * d(0, 2) + w * d(1, 0) - 2 * qz * d(1, 1) +
               qy * d(1, 2) + qx * d(2, 0) + qy * d(2, 1));
  for (int i = 0; i < 3; ++i) grad_mean[i] = g_mean_world(i);
  if (p.quat_norm > T(0)) {
    // Through q / |q|: remove the radial part, divide by |q|.
    const T radial = w * g_w + qx * g_x + qy * g_y + qz * g_z;
    grad_quat[0] = (g_w - w * radial) / p.quat_norm;
    grad_quat[1] = (g_x - qx * radial) / p.quat_norm;
    grad_quat[2] = (g_y - qy * radial) / p.quat_norm;
    grad_quat[3] = (g_z - qz * radial) / p.quat_norm;
  } else {
    grad_quat[0] = grad_quat[1] = grad_quat[2] = grad_quat[3] = 0;
  }
}

// Stable order of `ids` by increasing key.
void SortByDepth(std::vector<float>& keys, std::vector<int32_t>& ids) {
  // LSD radix sort on the float bits: depths are positive, so their bit patterns sort like them.
  const size_t n = ids.size();
  std::vector<uint32_t> bits(n), bits_tmp(n);
  std::vector<int32_t> ids_tmp(n);
  std::memcpy(bits.data(), keys.data(), n * sizeof(float));
  constexpr int kRadixBits = 11;
  constexpr uint32_t kBuckets = 1u << kRadixBits;
  std::vector<uint32_t> counts(kBuckets);
  for (int shift = 0; shift < 32; shift += kRadixBits) {
    std::fill(counts.begin(), counts.end(), 0);
    for (size_t i = 0; i < n; ++i) ++counts[(bits[i] >> shift) & (kBuckets - 1)];
    uint32_t sum = 0;
    for (uint32_t& c : counts) {
      const uint32_t here = c;
      c = sum;
      sum += here;
    }
    for (size_t i = 0; i < n; ++i) {
      const uint32_t slot = counts[(bits[i] >> shift) & (kBuckets - 1)]++;
      bits_tmp[slot] = bits[i];
      ids_tmp[slot] = ids[i];
    }
    bits.swap(bits_tmp);
    ids.swap(ids_tmp);
  }
}

void SortByDepth(std::vector<double>& keys, std::vector<int32_t>& ids) {
  std::vector<size_t> order(ids.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return keys[a] < keys[b]; });
  std::vector<int32_t> sorted(ids.size());
  for (size_t i = 0; i < order.size(); ++i) sorted[i] = ids[order[i]];
  ids.swap(sorted);
}

template <typename T>
ForwardResult ForwardImpl(const Inputs& in, const RasterSettings& settings) {
  const int64_t batch = in.means.size(0), count = in.means.size(1);
  const int channels = static_cast<int>(in.features.size(2));
  const int channels_ext = channels + 1;  // the features, then the camera depth
  const int width = settings.width, height = settings.height;
  const int tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const int64_t num_tiles = int64_t(tiles_x) * tiles_y;
  const int threads = NumThreads();
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  const T* opacities = in.opacities.data_ptr<T>();
  const T* features = in.features.data_ptr<T>();
  const T* background = in.background.data_ptr<T>();

  std::vector<PixelCamera<T>> cameras(batch);
  for (int64_t b = 0; b < batch; ++b) {
    cameras[b] = MakePixelCamera(in.world_from_cam.data_ptr<T>() + 16 * b,
                                 in.k_norm.data_ptr<T>() + 9 * b, width, height);
  }

  // 1. Project every Gaussian.
  const int64_t total = batch * count;
  std::vector<Splat<T>> splats(total);
  std::vector<uint8_t> visible(total);
#pragma omp parallel for schedule(static) num_threads(threads)
  for (int64_t i = 0; i < total; ++i) {
    const int64_t b = i / count;
    visible[i] = ProjectGaussian(cameras[b], means + 3 * i, quats + 4 * i, scales + 3 * i,
                                 opacities[i], settings, &splats[i]);
  }

  // 2. Depth-sort the visible Gaussians of each image.
  std::vector<std::vector<int32_t>> order(batch);
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    std::vector<int32_t>& ids = order[b];
    std::vector<T> keys;
    for (int64_t n = 0; n < count; ++n) {
      if (!visible[b * count + n]) continue;
      ids.push_back(static_cast<int32_t>(n));
      keys.push_back(splats[b * count + n].depth);
    }
    SortByDepth(keys, ids);
  }
  ForwardState state;
  state.image_offsets = torch::zeros({batch + 1}, torch::kInt64);
  int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  for (int64_t b = 0; b < batch; ++b) image_offsets[b + 1] = image_offsets[b] + order[b].size();
  const int64_t num_visible = image_offsets[batch];
  const auto scalar_options = in.means.options();
  state.compact_ids = torch::empty({num_visible}, torch::kInt32);
  state.compact_params = torch::empty({num_visible, kParams}, scalar_options);
  state.compact_features = torch::empty({num_visible, channels_ext}, scalar_options);
  int32_t* compact_ids = state.compact_ids.data_ptr<int32_t>();
  T* params = state.compact_params.data_ptr<T>();
  T* feats = state.compact_features.data_ptr<T>();

  // 3. Gather the visible ones in depth order, and count their tiles.
  state.tile_offsets = torch::zeros({batch * num_tiles + 1}, torch::kInt64);
  int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    int64_t* counts = tile_offsets + 1 + b * num_tiles;
    for (size_t k = 0; k < order[b].size(); ++k) {
      const int64_t slot = image_offsets[b] + k;
      const int64_t src = b * count + order[b][k];
      const Splat<T>& s = splats[src];
      compact_ids[slot] = static_cast<int32_t>(src);
      T* pr = params + kParams * slot;
      pr[0] = s.mean_x;
      pr[1] = s.mean_y;
      pr[2] = s.conic_a;
      pr[3] = s.conic_b;
      pr[4] = s.conic_c;
      pr[5] = s.opacity;
      T* fe = feats + channels_ext * slot;
      for (int c = 0; c < channels; ++c) fe[c] = features[src * channels + c];
      fe[channels] = s.depth;
      for (int ty = s.tile_y0; ty <= s.tile_y1; ++ty) {
        for (int tx = s.tile_x0; tx <= s.tile_x1; ++tx) ++counts[int64_t(ty) * tiles_x + tx];
      }
    }
  }
  for (int64_t t = 0; t < batch * num_tiles; ++t) tile_offsets[t + 1] += tile_offsets[t];
  const int64_t num_pairs = tile_offsets[batch * num_tiles];
  state.tile_lists = torch::empty({num_pairs}, torch::kInt32);
  int32_t* tile_lists = state.tile_lists.data_ptr<int32_t>();

  // 4. Fill the tile lists in depth order, so every list comes out sorted.
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (int64_t b = 0; b < batch; ++b) {
    std::vector<int64_t> cursor(tile_offsets + b * num_tiles, tile_offsets + (b + 1) * num_tiles);
    for (size_t k = 0; k < order[b].size(); ++k) {
      const int64_t slot = image_offsets[b] + k;
      const Splat<T>& s = splats[b * count + order[b][k]];
      for (int ty = s.tile_y0; ty <= s.tile_y1; ++ty) {
        for (int tx = s.tile_x0; tx <= s.tile_x1; ++tx) {
          tile_lists[cursor[int64_t(ty) * tiles_x + tx]++] = static_cast<int32_t>(slot);
        }
      }
    }
  }

  // 5. Composite front to back, one (image, tile) per task.
  ForwardResult result;
  result.features = torch::empty({batch, height, width, channels}, scalar_options);
  result.alpha = torch::empty({batch, height, width}, scalar_options);
  result.depth_sum = torch::empty({batch, height, width}, scalar_options);
  state.final_transmittance = torch::empty({batch, height, width}, scalar_options);
  state.last_contributor = torch::empty({batch, height, width}, torch::kInt32);
  T* out_features = result.features.data_ptr<T>();
  T* out_alpha = result.alpha.data_ptr<T>();
  T* out_depth = result.depth_sum.data_ptr<T>();
  T* out_transmittance = state.final_transmittance.data_ptr<T>();
  int32_t* out_last = state.last_contributor.data_ptr<int32_t>();

#pragma omp parallel num_threads(threads)
  {
    // Per-pixel state in fixed-size local arrays: the compiler then knows they do not alias and
    // runs the vectorised loops (with pointers into one buffer it took the scalar fallback).
    std::vector<T> acc_buffer(size_t(channels_ext) * kTilePixels);
    T* acc = acc_buffer.data();
    alignas(64) T px[kTilePixels], py[kTilePixels], trans[kTilePixels], active[kTilePixels],
        weight[kTilePixels];
    alignas(64) int32_t last[kTilePixels];

#pragma omp for schedule(dynamic)
    for (int64_t job = 0; job < batch * num_tiles; ++job) {
      const int64_t b = job / num_tiles;
      const int tile = static_cast<int>(job % num_tiles);
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
        px[p] = T(x) + T(0.5);
        py[p] = T(y) + T(0.5);
        trans[p] = 1;
        active[p] = (x < width && y < height) ? T(1) : T(0);
        last[p] = -1;
      }
      std::fill(acc, acc + size_t(channels_ext) * kTilePixels, T(0));
      const int64_t begin = tile_offsets[job], end = tile_offsets[job + 1];
      const int32_t* list = tile_lists + begin;
      const int32_t length = static_cast<int32_t>(end - begin);
      for (int32_t k = 0; k < length; ++k) {
        const T* pr = params + kParams * int64_t(list[k]);
        const T mx = pr[0], my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
        int any = 0;
#pragma omp simd reduction(| : any)
        for (int p = 0; p < kTilePixels; ++p) {
          const T dx = mx - px[p], dy = my - py[p];
          const T sigma = T(0.5) * (ca * dx * dx + cc * dy * dy) + cb * dx * dy;
          const T alpha = Min(T(kSplatMaxAlpha), op * ExpNonPositive(-sigma));
          const bool valid = (active[p] != T(0)) & (sigma >= T(0)) & (alpha >= T(kSplatMinAlpha));
          const T next = trans[p] * (T(1) - alpha);
          const bool stop = valid & (next <= T(kSplatMinTransmittance));
          const bool contributes = valid & !stop;
          active[p] = stop ? T(0) : active[p];
          weight[p] = contributes ? alpha * trans[p] : T(0);
          trans[p] = contributes ? next : trans[p];
          last[p] = contributes ? k : last[p];
          any |= static_cast<int>(contributes);
        }
        if (any) {
          const T* fe = feats + channels_ext * int64_t(list[k]);
          for (int c = 0; c < channels_ext; ++c) {
            const T f = fe[c];
            T* ac = acc + size_t(c) * kTilePixels;
#pragma omp simd
            for (int p = 0; p < kTilePixels; ++p) ac[p] += weight[p] * f;
          }
        }
        if ((k & 15) == 15) {
          T still = 0;
#pragma omp simd reduction(+ : still)
          for (int p = 0; p < kTilePixels; ++p) still += active[p];
          if (still == T(0)) break;
        }
      }
      const T* bg = background + b * channels;
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
        if (x >= width || y >= height) continue;
        const int64_t pixel = (b * height + y) * width + x;
        for (int c = 0; c < channels; ++c) {
          out_features[pixel * channels + c] = acc[size_t(c) * kTilePixels + p] + trans[p] * bg[c];
        }
        out_depth[pixel] = acc[size_t(channels) * kTilePixels + p];
        out_alpha[pixel] = T(1) - trans[p];
        out_transmittance[pixel] = trans[p];
        out_last[pixel] = last[p];
      }
    }
  }
  result.state = std::move(state);
  return result;
}

template <typename T>
Gradients BackwardImpl(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                       const torch::Tensor& grad_features_in, const torch::Tensor& grad_alpha_in,
                       const torch::Tensor& grad_depth_in) {
  const int64_t batch = in.means.size(0), count = in.means.size(1);
  const int channels = static_cast<int>(in.features.size(2));
  const int channels_ext = channels + 1;
  const int width = settings.width, height = settings.height;
  const int tiles_x = (width + kTile - 1) / kTile, tiles_y = (height + kTile - 1) / kTile;
  const int64_t num_tiles = int64_t(tiles_x) * tiles_y;
  const int threads = NumThreads();
  const auto scalar_options = in.means.options();
  const auto pixel_shape = std::vector<int64_t>{batch, height, width};

  const torch::Tensor grad_features =
      grad_features_in.defined() ? grad_features_in.contiguous()
                                 : torch::zeros({batch, height, width, channels}, scalar_options);
  const torch::Tensor grad_alpha = grad_alpha_in.defined()
                                       ? grad_alpha_in.contiguous()
                                       : torch::zeros(pixel_shape, scalar_options);
  const torch::Tensor grad_depth = grad_depth_in.defined()
                                       ? grad_depth_in.contiguous()
                                       : torch::zeros(pixel_shape, scalar_options);
  const T* g_features = grad_features.data_ptr<T>();
  const T* g_alpha = grad_alpha.data_ptr<T>();
  const T* g_depth = grad_depth.data_ptr<T>();

  const int64_t num_visible = state.compact_ids.size(0);
  const int32_t* compact_ids = state.compact_ids.data_ptr<int32_t>();
  const int64_t* image_offsets = state.image_offsets.data_ptr<int64_t>();
  const T* params = state.compact_params.data_ptr<T>();
  const T* feats = state.compact_features.data_ptr<T>();
  const int64_t* tile_offsets = state.tile_offsets.data_ptr<int64_t>();
  const int32_t* tile_lists = state.tile_lists.data_ptr<int32_t>();
  const T* final_trans = state.final_transmittance.data_ptr<T>();
  const int32_t* last_contributor = state.last_contributor.data_ptr<int32_t>();
  const T* background = in.background.data_ptr<T>();

  // Per-thread gradient buffers over the compact Gaussians (no atomics), reduced afterwards.
  const int64_t stride = kParams + channels_ext;
  std::vector<std::vector<T>> thread_grads(threads);

#pragma omp parallel num_threads(threads)
  {
    std::vector<T>& grads = thread_grads[omp_get_thread_num()];
    grads.assign(size_t(num_visible * stride), T(0));
    std::vector<T> g_buffer(size_t(channels_ext) * kTilePixels);
    T* g_pix = g_buffer.data();  // [channels_ext][64] dL/d(feature), the depth channel last
    alignas(64) T px[kTilePixels], py[kTilePixels];
    alignas(64) T trans[kTilePixels];    // transmittance after the current Gaussian
    alignas(64) T final_t[kTilePixels];  // transmittance after the last one
    alignas(64) T g_a[kTilePixels];      // dL/d(alpha output)
    alignas(64) T behind[kTilePixels];   // sum_c dL/dC_c * (colour behind, background included)
    alignas(64) T weight[kTilePixels], f_dot_g[kTilePixels];
    alignas(64) int32_t last[kTilePixels];

#pragma omp for schedule(dynamic)
    for (int64_t job = 0; job < batch * num_tiles; ++job) {
      const int64_t b = job / num_tiles;
      const int tile = static_cast<int>(job % num_tiles);
      const int x0 = (tile % tiles_x) * kTile, y0 = (tile / tiles_x) * kTile;
      const T* bg = background + b * channels;
      int32_t max_last = -1;
      for (int p = 0; p < kTilePixels; ++p) {
        const int x = x0 + p % kTile, y = y0 + p / kTile;
        px[p] = T(x) + T(0.5);
        py[p] = T(y) + T(0.5);
        if (x < width && y < height) {
          const int64_t pixel = (b * height + y) * width + x;
          T bg_dot = 0;
          for (int c = 0; c < channels; ++c) {
            const T g = g_features[pixel * channels + c];
            g_pix[size_t(c) * kTilePixels + p] = g;
            bg_dot += g * bg[c];
          }
          g_pix[size_t(channels) * kTilePixels + p] = g_depth[pixel];
          final_t[p] = trans[p] = final_trans[pixel];
          g_a[p] = g_alpha[pixel];
          behind[p] = final_t[p] * bg_dot;
          last[p] = last_contributor[pixel];
        } else {
          for (int c = 0; c < channels_ext; ++c) g_pix[size_t(c) * kTilePixels + p] = 0;
          final_t[p] = trans[p] = 1;
          g_a[p] = behind[p] = 0;
          last[p] = -1;
        }
        max_last = Max(max_last, last[p]);
      }
      const int32_t* list = tile_lists + tile_offsets[job];
      for (int32_t k = max_last; k >= 0; --k) {
        const int64_t id = list[k];
        const T* pr = params + kParams * id;
        const T mx = pr[0], my = pr[1], ca = pr[2], cb = pr[3], cc = pr[4], op = pr[5];
        const T* fe = feats + channels_ext * id;
#pragma omp simd
        for (int p = 0; p < kTilePixels; ++p) f_dot_g[p] = 0;
        for (int c = 0; c < channels_ext; ++c) {
          const T f = fe[c];
          const T* gc = g_pix + size_t(c) * kTilePixels;
#pragma omp simd
          for (int p = 0; p < kTilePixels; ++p) f_dot_g[p] += f * gc[p];
        }
        T s_mx = 0, s_my = 0, s_a = 0, s_b = 0, s_c = 0, s_o = 0;
        int any = 0;
#pragma omp simd reduction(+ : s_mx, s_my, s_a, s_b, s_c, s_o) reduction(| : any)
        for (int p = 0; p < kTilePixels; ++p) {
          const T dx = mx - px[p], dy = my - py[p];
          const T sigma = T(0.5) * (ca * dx * dx + cc * dy * dy) + cb * dx * dy;
          const T e = ExpNonPositive(-sigma);
          const T raw = op * e;
          const T alpha = Min(T(kSplatMaxAlpha), raw);
          const bool valid = (k <= last[p]) & (sigma >= T(0)) & (alpha >= T(kSplatMinAlpha));
          const T inv = T(1) / (T(1) - alpha);
          const T before = trans[p] * inv;  // transmittance in front of this Gaussian
          const T g_alpha_p = before * f_dot_g[p] - behind[p] * inv + g_a[p] * final_t[p] * inv;
          const bool unclamped = valid & (raw <= T(kSplatMaxAlpha));
          const T g_sigma = unclamped ? -g_alpha_p * alpha : T(0);
          s_o += unclamped ? g_alpha_p * e : T(0);
          s_a += T(0.5) * g_sigma * dx * dx;
          s_b += g_sigma * dx * dy;
          s_c += T(0.5) * g_sigma * dy * dy;
          s_mx += g_sigma * (ca * dx + cb * dy);
          s_my += g_sigma * (cb * dx + cc * dy);
          const T w = valid ? alpha * before : T(0);
          weight[p] = w;
          behind[p] += w * f_dot_g[p];
          trans[p] = valid ? before : trans[p];
          any |= static_cast<int>(valid);
        }
        if (!any) continue;
        T* gr = grads.data() + stride * id;
        gr[0] += s_mx;
        gr[1] += s_my;
        gr[2] += s_a;
        gr[3] += s_b;
        gr[4] += s_c;
        gr[5] += s_o;
        for (int c = 0; c < channels_ext; ++c) {
          const T* gc = g_pix + size_t(c) * kTilePixels;
          T s = 0;
#pragma omp simd reduction(+ : s)
          for (int p = 0; p < kTilePixels; ++p) s += weight[p] * gc[p];
          gr[kParams + c] += s;
        }
      }
    }
  }

  Gradients out;
  out.means = torch::zeros_like(in.means);
  out.quats = torch::zeros_like(in.quats);
  out.scales = torch::zeros_like(in.scales);
  out.opacities = torch::zeros_like(in.opacities);
  out.features = torch::zeros_like(in.features);
  T* g_means = out.means.data_ptr<T>();
  T* g_quats = out.quats.data_ptr<T>();
  T* g_scales = out.scales.data_ptr<T>();
  T* g_opacities = out.opacities.data_ptr<T>();
  T* g_feats = out.features.data_ptr<T>();
  const T* means = in.means.data_ptr<T>();
  const T* quats = in.quats.data_ptr<T>();
  const T* scales = in.scales.data_ptr<T>();
  std::vector<PixelCamera<T>> cameras(batch);
  for (int64_t b = 0; b < batch; ++b) {
    cameras[b] = MakePixelCamera(in.world_from_cam.data_ptr<T>() + 16 * b,
                                 in.k_norm.data_ptr<T>() + 9 * b, width, height);
  }

  // Reduce the thread buffers and carry the screen-space gradients back through the projection.
#pragma omp parallel num_threads(threads)
  {
    std::vector<T> gs(stride);
#pragma omp for schedule(static)
    for (int64_t slot = 0; slot < num_visible; ++slot) {
      for (int64_t j = 0; j < stride; ++j) {
        T sum = 0;
        for (int t = 0; t < threads; ++t) sum += thread_grads[t][slot * stride + j];
        gs[j] = sum;
      }
      const int64_t src = compact_ids[slot];
      const int64_t b =
          std::upper_bound(image_offsets, image_offsets + batch + 1, slot) - image_offsets - 1;
      g_opacities[src] = gs[5];
      for (int c = 0; c < channels; ++c) g_feats[src * channels + c] = gs[kParams + c];
      ProjectGaussianBackward(cameras[b], means + 3 * src, quats + 4 * src, scales + 3 * src,
                              settings, gs[0], gs[1], gs[2], gs[3], gs[4], gs[kParams + channels],
                              g_means + 3 * src, g_quats + 4 * src, g_scales + 3 * src);
    }
  }
  (void)count;
  // dL/d(background_c) = sum over pixels of T_final * dL/dC_c.
  out.background = (grad_features * state.final_transmittance.unsqueeze(-1)).sum({1, 2});
  return out;
}

}  // namespace

ForwardResult Forward(const Inputs& in, const RasterSettings& settings) {
  if (in.means.scalar_type() == torch::kFloat32) return ForwardImpl<float>(in, settings);
  if (in.means.scalar_type() == torch::kFloat64) return ForwardImpl<double>(in, settings);
  throw Error("splat::Forward: tensors must be float32 or float64");
}

Gradients Backward(const Inputs& in, const RasterSettings& settings, const ForwardState& state,
                   const torch::Tensor& grad_features, const torch::Tensor& grad_alpha,
                   const torch::Tensor& grad_depth_sum) {
  if (in.means.scalar_type() == torch::kFloat32) {
    return BackwardImpl<float>(in, settings, state, grad_features, grad_alpha, grad_depth_sum);
  }
  if (in.means.scalar_type() == torch::kFloat64) {
    return BackwardImpl<double>(in, settings, state, grad_features, grad_alpha, grad_depth_sum);
  }
  throw Error("splat::Backward: tensors must be float32 or float64");
}

}  // namespace gh::splat
