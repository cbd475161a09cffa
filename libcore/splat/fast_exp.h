#pragma once
// A branch-free exp for the splatting pixel loops (torch-free, so it can be tested on its own).
#include <cmath>
#include <cstdint>
#include <cstring>

namespace gh::splat {

// exp(x) for x <= 0, branch-free so that the pixel loops vectorise; relative
// error below 2e-7. Clamped below at -30: alpha = opacity * exp(-sigma) is then far under the 1/255
// cut, and products with it never become denormal (denormal arithmetic is ~100x slower).
inline float ExpNonPositive(float x) {
  x = x < -30.0f ? -30.0f : (x > 0.0f ? 0.0f : x);
  // x = n ln2 + r with |r| <= ln2 / 2 (Cody-Waite split of ln2), exp(r) by Cephes' polynomial.
  const float t = x * 1.44269504088896341f - 0.5f;
  const int n = static_cast<int>(t);  // truncation of a negative number: ceil(t), nearest to x/ln2
  const float fn = static_cast<float>(n);
  float r = x - fn * 0.693359375f;
  r = r - fn * -2.12194440e-4f;
  float p = 1.9875691500e-4f;
  p = p * r + 1.3981999507e-3f;
  p = p * r + 8.3334519073e-3f;
  p = p * r + 4.1665795894e-2f;
  p = p * r + 1.6666665459e-1f;
  p = p * r + 5.0000001201e-1f;
  const float e = p * r * r + r + 1.0f;
  const int32_t bits = (n + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof(scale));
  return e * scale;
}

inline double ExpNonPositive(double x) { return std::exp(x < -30.0 ? -30.0 : (x > 0.0 ? 0.0 : x)); }

}  // namespace gh::splat
