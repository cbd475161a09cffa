#pragma once
// The 3D Gaussian Splatting .ply format (../shared/notes/conventions.md), as written by the
// original 3DGS code and read by SuperSplat, antimatter15/splat and GaussianSplats3D: one `vertex`
// element, little-endian binary floats, properties
//   x y z nx ny nz f_dc_0 f_dc_1 f_dc_2 [f_rest_*] opacity scale_0 scale_1 scale_2 rot_0..rot_3
// with zero normals, colour as SH DC (rgb = 0.5 + C0 f_dc), opacity as a logit, scales as logs and
// the quaternion w, x, y, z. This header is plain C++ (no torch).
#include <string>
#include <vector>

namespace gh::splat {

constexpr double kShC0 = 0.28209479177387814;  // degree-0 spherical harmonic, 1 / (2 sqrt(pi))

// Gaussians in linear (activated) values; N = opacities.size().
struct GaussianCloud {
  std::vector<float> means;      // N*3, world units
  std::vector<float> quats;      // N*4, w x y z (need not be normalised; viewers normalise)
  std::vector<float> scales;     // N*3, world units, standard deviations (> 0)
  std::vector<float> opacities;  // N, in [0, 1]
  std::vector<float> rgb;        // N*3, linear colour 0..1 (the SH DC term)
  std::vector<float> f_rest;     // N*num_rest, higher SH coefficients, channel-major per Gaussian
  int num_rest = 0;              // f_rest properties per Gaussian (0, 9, 24 or 45 for degree 0-3)

  size_t size() const { return opacities.size(); }
  // Throws gh::Error when the array sizes disagree or a value is not finite.
  void Check() const;
};

// Opacities are clamped into [1e-6, 1 - 1e-6] and scales to at least 1e-30 so that the stored logit
// and log stay finite. Written atomically. Throws gh::Error for an inconsistent cloud.
void WriteGaussianPly(const std::string& path, const GaussianCloud& cloud);

// Reads any vertex-only binary little-endian float .ply with the properties above, in any order
// (extra properties are ignored). Throws InputError naming the path and what is wrong.
GaussianCloud ReadGaussianPly(const std::string& path);

// The exact header WriteGaussianPly writes for `count` Gaussians with `num_rest` f_rest properties.
std::string GaussianPlyHeader(size_t count, int num_rest);

}  // namespace gh::splat
