#pragma once
// Internal to the teacher: the head and hair signed distance functions of one subject, hash noise,
// and the baked distance grid. Float throughout (the renderer's hot loop).
#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <vector>

#include "teacher/style.h"

namespace gh::teacher::internal {

using V3 = Eigen::Vector3f;

// Plain comparisons (std::fmax is an out-of-line libm call without -ffinite-math-only).
inline float Maxf(float a, float b) { return a > b ? a : b; }
inline float Minf(float a, float b) { return a < b ? a : b; }
inline float Clampf(float x, float lo, float hi) { return x < lo ? lo : (x > hi ? hi : x); }
inline float Smoothstep(float e0, float e1, float x) {
  const float t = Clampf((x - e0) / (e1 - e0), 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);
}
// Polynomial smooth minimum / maximum with blend radius k.
inline float Smin(float a, float b, float k) {
  const float h = Maxf(k - std::fabs(a - b), 0.0f) / k;
  return Minf(a, b) - h * h * k * 0.25f;
}
inline float Smax(float a, float b, float k) { return -Smin(-a, -b, k); }

// Ellipsoid distance bound (first-order accurate near the surface).
__attribute__((always_inline)) inline float SdEllipsoid(const V3& p, const V3& r) {
  const float qx = p.x() / r.x(), qy = p.y() / r.y(), qz = p.z() / r.z();
  const float k0 = std::sqrt(qx * qx + qy * qy + qz * qz);
  const float k1 = std::sqrt((qx * qx) / (r.x() * r.x()) + (qy * qy) / (r.y() * r.y()) +
                             (qz * qz) / (r.z() * r.z()));
  return k1 > 1e-12f ? k0 * (k0 - 1.0f) / k1 : -r.minCoeff();
}
inline float SdSphere(const V3& p, float r) { return p.norm() - r; }
// Capsule from a to b with radius varying linearly from ra to rb.
inline float SdTaperedCapsule(const V3& p, const V3& a, const V3& b, float ra, float rb) {
  const V3 pa = p - a, ba = b - a;
  const float h = Clampf(pa.dot(ba) / ba.dot(ba), 0.0f, 1.0f);
  return (pa - ba * h).norm() - (ra + (rb - ra) * h);
}
// Vertical elliptic cylinder (axis along y through (cx, cz)), distance bound in the xz plane.
inline float SdEllipticCylinder(float x, float z, float rx, float rz) {
  return SdEllipsoid(V3(x, 0.0f, z), V3(rx, 1.0f, rz));
}

// Integer lattice hash (no shared state: the same point gives the same value on any thread).
inline uint32_t HashLattice(int x, int y, int z, uint32_t seed) {
  uint32_t h = seed ^ (static_cast<uint32_t>(x) * 0x8da6b343u) ^
               (static_cast<uint32_t>(y) * 0xd8163841u) ^ (static_cast<uint32_t>(z) * 0xcb1ab31fu);
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}
// Trilinear interpolation of the cell corners corner(dx, dy, dz), d in {0, 1}, at (tx, ty, tz).
template <typename Corner>
inline float Trilinear(const Corner& corner, float tx, float ty, float tz) {
  const float x00 = corner(0, 0, 0) + (corner(1, 0, 0) - corner(0, 0, 0)) * tx;
  const float x10 = corner(0, 1, 0) + (corner(1, 1, 0) - corner(0, 1, 0)) * tx;
  const float x01 = corner(0, 0, 1) + (corner(1, 0, 1) - corner(0, 0, 1)) * tx;
  const float x11 = corner(0, 1, 1) + (corner(1, 1, 1) - corner(0, 1, 1)) * tx;
  const float y0 = x00 + (x10 - x00) * ty;
  const float y1 = x01 + (x11 - x01) * ty;
  return y0 + (y1 - y0) * tz;
}

// Value noise in [0, 1], C1 (smoothstep interpolation).
inline float ValueNoise(const V3& p, uint32_t seed) {
  const float fx = std::floor(p.x()), fy = std::floor(p.y()), fz = std::floor(p.z());
  const int ix = static_cast<int>(fx), iy = static_cast<int>(fy), iz = static_cast<int>(fz);
  float tx = p.x() - fx, ty = p.y() - fy, tz = p.z() - fz;
  tx = tx * tx * (3 - 2 * tx);
  ty = ty * ty * (3 - 2 * ty);
  tz = tz * tz * (3 - 2 * tz);
  auto v = [&](int dx, int dy, int dz) {
    return static_cast<float>(HashLattice(ix + dx, iy + dy, iz + dz, seed) >> 8) *
           (1.0f / 16777216.0f);
  };
  return Trilinear(v, tx, ty, tz);
}

// One subject's implicit head, with every style parameter turned into primitive placements.
class HeadModel {
 public:
  explicit HeadModel(const teacher::TeacherStyle& style);

  // Head without hair; `material` (optional) receives kMatSkin, kMatEye or kMatLips.
  float Head(const V3& p, int* material = nullptr) const;
  float Hair(const V3& p) const;
  float Total(const V3& p, int* material = nullptr) const {
    int head_material = 0;
    const float h = Head(p, material ? &head_material : nullptr);
    const float hair = Hair(p);
    if (material) *material = hair < h ? 4 : head_material;
    return Minf(h, hair);
  }
  // Strand coordinates (world units) across and along the strands at a hair point.
  void HairCoords(const V3& p, float* across, float* along) const;
  // Unit strand direction of the hair at a surface point with normal n.
  V3 HairFlow(const V3& p, const V3& n) const;
  // Hairline height at azimuth |theta| (radians from the front, around the skull axis).
  float Hairline(float abs_theta, float x) const;

  const teacher::TeacherStyle& style() const { return style_; }
  uint32_t noise_seed() const { return noise_seed_; }

  // Primitive placements (world units), public for the shader.
  V3 skull_c, skull_r;
  V3 eye_c[2];
  float eye_r = 0.032f;
  float eye_open_up = 0.011f, eye_open_down = 0.016f;

 private:
  float FaceFeatures(const V3& p, float body, int* material) const;
  teacher::TeacherStyle style_;
  uint32_t noise_seed_ = 0;
  // Face parts.
  V3 jaw_c, jaw_r, chin_c, chin_r, cheek_c, cheek_r, brow_c, brow_r;
  V3 nose_a, nose_b, nose_tip_c, alar_c, nostril_c, nostril_r;
  float nose_bridge_r = 0.016f, nose_tip_r = 0.025f, alar_r = 0.017f;
  V3 socket_c, socket_r;
  V3 lip_up_c, lip_up_r, lip_lo_c, lip_lo_r, mouth_c, mouth_r;
  V3 ear_c, ear_r, concha_c, concha_r;
  float neck_rx = 0.145f, neck_rz = 0.13f, neck_cz = -0.055f;
  // Hair parts.
  float hair_t = 0.03f;
  bool hanging = false;
  float curl_amp = 0.0f, curl_freq = 30.0f;
  V3 pony_a, pony_b;
  float pony_ra = 0.05f, pony_rb = 0.025f;
  V3 bun_c, bun_r;
};

// A signed distance field sampled at the nodes of an n^3-cell grid over [lo, lo + n * h]^3.
struct DistanceGrid {
  int n = 0;
  float lo = -0.5f;
  float h = 1.0f / 128.0f;
  std::vector<float> values;  // (n+1)^3, index (k * (n+1) + j) * (n+1) + i

  float Sample(const V3& p) const;  // trilinear; positions outside are clamped to the box
};

// Samples f on an n^3 grid: exactly on a coarse grid (every `coarse` nodes, a power of two dividing
// n), then level by level exactly in the cells that may hold the surface and trilinearly elsewhere.
// Parallel; each node is written once, so the result does not depend on the thread count.
template <typename F>
DistanceGrid BakeGrid(const F& f, int n, int coarse, float lo, float size);

}  // namespace gh::teacher::internal

#include "teacher/sdf_model_inl.h"
