#pragma once
// The implicit shapes the procedural templates are built from: signed distance-like functions
// (negative inside, roughly unit gradient near the surface) in world units, built around the mean
// head of base/anatomy.h.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>

namespace gh::templates {

// The head without hair: cranium, face (brow, eye sockets with eyeballs, nose, lips, chin), ears,
// and a neck that continues below the cut plane y = anatomy::kNeckBottomY.
double FaceSdf(const Eigen::Vector3d& p);
// The same without the ears: star-shaped around the head centre (the ears' bowls are not), so
// rays from the centre reach every point of it once.
double FaceSdfWithoutEars(const Eigen::Vector3d& p);

// The outer surface of the hair shell: the cranium dilated by `kHairOffset`, blended into a
// curtain that hangs down from the occiput behind the neck.
double HairSdf(const Eigen::Vector3d& p);
constexpr double kHairOffset = 0.012;  // world units (~4.5 mm) between scalp and hair shell

// Central-difference gradient of an implicit function.
template <typename Fn>
Eigen::Vector3d SdfGradient(const Fn& sdf, const Eigen::Vector3d& p, double h = 1e-5) {
  Eigen::Vector3d g;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = p, b = p;
    a[k] += h;
    b[k] -= h;
    g[k] = (sdf(a) - sdf(b)) / (2.0 * h);
  }
  return g;
}

// Newton steps along the gradient onto the zero level set. With `keep_y`, the y coordinate is held
// fixed (the point moves inside its horizontal plane: the neck's cut rim).
template <typename Fn>
Eigen::Vector3d ProjectToSurface(const Fn& sdf, Eigen::Vector3d p, bool keep_y = false,
                                 int iterations = 8) {
  for (int it = 0; it < iterations; ++it) {
    double f = sdf(p);
    if (std::abs(f) < 1e-10) break;
    Eigen::Vector3d g = SdfGradient(sdf, p);
    if (keep_y) g.y() = 0.0;
    double g2 = g.squaredNorm();
    if (g2 < 1e-12) break;
    p -= (f / g2) * g;
  }
  return p;
}

// The outermost zero crossing of `sdf` on the ray origin + t * dir, t in [0, t_max] (dir unit),
// found by stepping inward from t_max and bisecting. Returns t, or -1 when the ray stays outside.
template <typename Fn>
double RayHitFromOutside(const Fn& sdf, const Eigen::Vector3d& origin, const Eigen::Vector3d& dir,
                         double t_max) {
  double t_out = t_max;
  if (sdf(origin + t_out * dir) <= 0.0) return t_max;
  double t = t_out;
  while (t > 0.0) {
    double f = sdf(origin + t * dir);
    if (f <= 0.0) break;
    t_out = t;
    t -= std::max(0.5 * f, 0.0005);
  }
  if (t <= 0.0) {
    if (sdf(origin) > 0.0) return -1.0;
    t = 0.0;
  }
  double t_in = t;
  for (int it = 0; it < 60; ++it) {
    double mid = 0.5 * (t_in + t_out);
    if (sdf(origin + mid * dir) <= 0.0) {
      t_in = mid;
    } else {
      t_out = mid;
    }
  }
  return 0.5 * (t_in + t_out);
}

}  // namespace gh::templates
