#pragma once
// SIMD helpers of the CPU splatting passes (binning.cpp, rasterize_forward.cpp,
// rasterize_backward.cpp): one tile row of pixels (8 floats: one AVX register) as a GCC vector, so
// the pixel loops are vectorised by construction rather than left to the auto-vectoriser.
//
// Include it after finite_math.h: its functions are then compiled with the same options as their
// callers and inlined (GCC does not inline across differing options).
#include <immintrin.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <type_traits>

#include "base/host_device.h"
#include "splat/thresholds.h"

namespace gh::splat {

constexpr int kTile = splat::kSplatTileSize;  // pixels per tile side
constexpr int kTilePixels = kTile * kTile;
static_assert(kTile == 8, "the pixel loops hold one tile row per vector");
constexpr int kPrefetch = 16;  // Gaussians ahead in a tile list to prefetch in the pixel loops

// exp(x) for x <= 0 in double, for the gradient checks: exact, with the float version's clamp.
inline double ExpNonPositive(double x) { return std::exp(x < -30.0 ? -30.0 : (x > 0.0 ? 0.0 : x)); }

// V: one tile row of T; I: the matching lane mask and index type, Int its lane.
template <typename T>
struct Simd;
template <typename T, typename IntT>
struct SimdRow {
  typedef T V __attribute__((vector_size(kTile * sizeof(T))));
  typedef IntT I __attribute__((vector_size(kTile * sizeof(IntT))));
  using Int = IntT;
};
template <>
struct Simd<float> : SimdRow<float, int32_t> {
  // exp(x) lane by lane for x <= 0, branch-free; relative error below 2e-7. Clamped below at -30:
  // alpha = opacity * exp(-sigma) is then far under the 1/255 cut, and products with it never
  // become denormal (denormal arithmetic is ~100x slower). In place (a 64-byte vector return
  // would change the ABI without AVX-512: -Wpsabi).
  static void Exp(V& x) {
    const V lo = V{} - 30.0f, zero = V{};
    x = x < lo ? lo : x;
    x = x > zero ? zero : x;
    // x = n ln2 + r with |r| <= ln2 / 2 (Cody-Waite split of ln2), exp(r) by Cephes' polynomial.
    const V t = x * 1.44269504088896341f - 0.5f;
    const I n = __builtin_convertvector(t, I);  // truncation of a negative number: ceil(t)
    const V fn = __builtin_convertvector(n, V);
    V r = x - fn * 0.693359375f;
    r = r - fn * -2.12194440e-4f;
    V p = V{} + 1.9875691500e-4f;
    p = p * r + 1.3981999507e-3f;
    p = p * r + 8.3334519073e-3f;
    p = p * r + 4.1665795894e-2f;
    p = p * r + 1.6666665459e-1f;
    p = p * r + 5.0000001201e-1f;
    const V e = p * r * r + r + 1.0f;
    const I bits = (n + 127) << 23;
    V scale;
    std::memcpy(&scale, &bits, sizeof(scale));
    x = e * scale;
  }
};
template <>
struct Simd<double> : SimdRow<double, int64_t> {
  static void Exp(V& x) {
    for (int i = 0; i < kTile; ++i) x[i] = ExpNonPositive(x[i]);
  }
};

template <typename V, typename S>
inline V Load(const S* p) {
  V v;
  std::memcpy(&v, p, sizeof(V));
  return v;
}
template <typename V, typename S>
inline void Store(S* p, const V& v) {
  std::memcpy(p, &v, sizeof(V));
}
template <typename I>
inline bool AnyLane(const I& m) {
#if defined(__AVX__)
  if constexpr (sizeof(I) == 32) {
    return _mm256_movemask_ps(reinterpret_cast<__m256>(m)) != 0;
  }
#endif
  bool any = false;
  for (int i = 0; i < kTile; ++i) any |= m[i] != 0;
  return any;
}
template <typename V>
inline auto SumLanes(const V& v) {
  auto sum = v[0];
  for (int i = 1; i < kTile; ++i) sum += v[i];
  return sum;
}

// Adds the lane sums of the 8 vectors v[0..7] to out[0..7]: for float a transposing tree of
// shuffles (21 vector operations instead of 8 horizontal sums).
template <typename T, typename V>
inline void AddLaneSums(const V* v, T* out) {
  if constexpr (std::is_same_v<T, float>) {
    using I = typename Simd<T>::I;
    auto pair = [](const V& a, const V& b, I lo, I hi) {
      return __builtin_shuffle(a, b, lo) + __builtin_shuffle(a, b, hi);
    };
    const I lo1 = {0, 8, 2, 10, 4, 12, 6, 14}, hi1 = {1, 9, 3, 11, 5, 13, 7, 15};
    const I lo2 = {0, 1, 8, 9, 4, 5, 12, 13}, hi2 = {2, 3, 10, 11, 6, 7, 14, 15};
    const I lo3 = {0, 1, 2, 3, 8, 9, 10, 11}, hi3 = {4, 5, 6, 7, 12, 13, 14, 15};
    const V ab = pair(v[0], v[1], lo1, hi1), cd = pair(v[2], v[3], lo1, hi1);
    const V ef = pair(v[4], v[5], lo1, hi1), gh = pair(v[6], v[7], lo1, hi1);
    const V abcd = pair(ab, cd, lo2, hi2), efgh = pair(ef, gh, lo2, hi2);
    Store(out, Load<V>(out) + pair(abcd, efgh, lo3, hi3));
  } else {
    for (int j = 0; j < kTile; ++j) out[j] += SumLanes(v[j]);
  }
}

// sigma of one Gaussian over one tile row, the same expression forward and backward (so both
// passes agree on every threshold). dx = mean x - pixel x for the row's 8 pixels.
template <typename T, typename V = typename Simd<T>::V>
inline void RowSigma(const V& dx, const V& sigma_x, T dy, T cb, T cc, V* sigma) {
  *sigma = sigma_x + (T(0.5) * cc * dy * dy + cb * dy * dx);
}

}  // namespace gh::splat
