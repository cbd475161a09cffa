#include "teacher/style.h"

#include <algorithm>
#include <cmath>

#include "base/error.h"
#include "base/rng.h"

namespace gh::teacher {
namespace {

double Phi(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }  // N(0,1) -> U(0,1)
double Clamp(double x, double lo, double hi) { return std::min(hi, std::max(lo, x)); }

using Rgb = std::array<double, 3>;
Rgb Lerp(const Rgb& a, const Rgb& b, double t) {
  return {a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t, a[2] + (b[2] - a[2]) * t};
}
// Piecewise-linear palette lookup, t in [0, 1].
template <size_t N>
Rgb Palette(const Rgb (&stops)[N], double t) {
  static_assert(N >= 2, "a palette has two stops or more");
  t = Clamp(t, 0.0, 1.0) * (N - 1);
  const size_t i = std::min(N - 2, static_cast<size_t>(t));
  return Lerp(stops[i], stops[i + 1], t - i);
}

// The palettes' stops, t = 0 first: skin from light to dark, eyes and hair from dark to light.
constexpr Rgb kSkinStops[] = {
    {0.96, 0.80, 0.70}, {0.87, 0.66, 0.53}, {0.70, 0.49, 0.36}, {0.45, 0.29, 0.20}};
constexpr Rgb kEyeStops[] = {{0.13, 0.07, 0.035},
                             {0.30, 0.17, 0.07},
                             {0.42, 0.34, 0.16},
                             {0.30, 0.42, 0.28},
                             {0.32, 0.47, 0.66}};
constexpr Rgb kHairStops[] = {{0.035, 0.03, 0.028},
                              {0.12, 0.075, 0.045},
                              {0.27, 0.17, 0.09},
                              {0.50, 0.36, 0.21},
                              {0.80, 0.66, 0.42}};

}  // namespace

TeacherStyle StyleFromLatent(const std::vector<double>& z) {
  if (z.size() < 64) throw Error("StyleFromLatent: the latent needs at least 64 dimensions");
  TeacherStyle s;
  const double g = z[0];
  s.masculinity = g;
  // Face: the masculinity factor widens the jaw and chin and strengthens the brow ridge.
  s.jaw_half_width = 0.145 + 0.012 * (0.8 * g + 0.6 * z[1]);
  s.brow_ridge = Clamp(0.028 + 0.008 * (0.7 * g + 0.7 * z[2]), 0.01, 0.05);
  s.chin_width = Clamp(0.045 + 0.008 * (0.6 * g + 0.8 * z[3]), 0.03, 0.065);
  s.skull_scale_x = Clamp(1.0 + 0.035 * z[4], 0.9, 1.1);
  s.skull_scale_y = Clamp(1.0 + 0.03 * z[5], 0.92, 1.08);
  s.skull_scale_z = Clamp(1.0 + 0.03 * z[6], 0.92, 1.08);
  s.cheek_fullness = Clamp(1.0 + 0.12 * z[7] - 0.04 * g, 0.75, 1.3);
  s.nose_length = Clamp(1.0 + 0.12 * z[8] + 0.04 * g, 0.75, 1.3);
  s.nose_width = Clamp(1.0 + 0.12 * z[9], 0.75, 1.3);
  s.eye_scale = Clamp(1.0 + 0.06 * z[16] - 0.03 * g, 0.85, 1.15);
  s.lip_fullness = Clamp(1.0 + 0.15 * z[17] - 0.06 * g, 0.7, 1.35);
  s.ear_scale = Clamp(1.0 + 0.08 * z[18] + 0.03 * g, 0.85, 1.2);
  s.neck_scale = Clamp(1.0 + 0.05 * z[19] + 0.04 * g, 0.88, 1.15);

  // Colours: skin tone from light to dark; eyes and hair biased darker for darker skin.
  const double skin_t = Phi(z[10]);
  s.skin_rgb = Palette(kSkinStops, skin_t);
  const double warmth = 0.03 * z[11];
  s.skin_rgb[0] = Clamp(s.skin_rgb[0] + warmth, 0.0, 1.0);
  s.skin_rgb[2] = Clamp(s.skin_rgb[2] - warmth, 0.0, 1.0);
  const double eye_t = Phi(z[12]) * (1.0 - 0.7 * skin_t);
  s.eye_rgb = Palette(kEyeStops, eye_t);
  const double blond_t = Phi(z[13]) * (1.0 - 0.75 * skin_t);
  s.hair_rgb = Palette(kHairStops, blond_t);
  if (Phi(z[14]) < 0.06) s.hair_rgb = {0.52, 0.19, 0.07};                              // auburn
  if (Phi(z[15]) < 0.05 + 0.03 * Clamp(g, 0.0, 2.0)) s.hair_rgb = {0.58, 0.57, 0.55};  // grey
  s.brow_rgb = {s.hair_rgb[0] * 0.65, s.hair_rgb[1] * 0.65, s.hair_rgb[2] * 0.65};
  s.lip_rgb = {s.skin_rgb[0] * 0.86, s.skin_rgb[1] * 0.52, s.skin_rgb[2] * 0.55};

  // Hair length: its distribution shifts with the masculinity factor (short for g > 0).
  s.hair_length = Phi(-0.85 * g + 0.55 * z[20]);
  const double len = s.hair_length;
  s.hair_end_y = len <= 0.35 ? -0.12 : -0.12 - (len - 0.35) / 0.65 * 0.38;
  s.hair_volume = len < 0.12 ? 0.006 + 0.02 * len : 0.012 + 0.03 * Phi(z[21]) * (0.6 + 0.4 * len);
  s.fringe = len > 0.25 ? Clamp(Phi(z[22]) * 1.6 - 0.6, 0.0, 1.0) : 0.0;
  s.part_x = Clamp(0.035 * z[23], -0.08, 0.08);
  s.curliness = len > 0.12 ? Clamp(Phi(z[24]) * 1.5 - 0.5, 0.0, 1.0) : 0.0;
  s.part_depth = (len > 0.25 && s.curliness < 0.3) ? 0.006 : 0.0;
  s.ponytail = len > 0.6 && Phi(z[25]) < 0.15;
  s.bun = len > 0.5 && !s.ponytail && Phi(z[26]) < 0.08;
  if (s.ponytail || s.bun) {
    s.hair_volume = 0.012;  // gathered hair lies tight on the scalp
    s.fringe = 0.0;
  }
  return s;
}

double PearsonCorrelation(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size() || a.size() < 2) throw Error("PearsonCorrelation: bad sizes");
  const double n = static_cast<double>(a.size());
  double ma = 0, mb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    ma += a[i];
    mb += b[i];
  }
  ma /= n;
  mb /= n;
  double sab = 0, saa = 0, sbb = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    sab += (a[i] - ma) * (b[i] - mb);
    saa += (a[i] - ma) * (a[i] - ma);
    sbb += (b[i] - mb) * (b[i] - mb);
  }
  if (saa <= 0 || sbb <= 0) return 0.0;
  return sab / std::sqrt(saa * sbb);
}

HairFaceCorrelation MeasureHairFaceCorrelation(uint32_t first_seed, int count) {
  std::vector<double> length, jaw, brow, masc;
  for (int i = 0; i < count; ++i) {
    const TeacherStyle s = StyleFromLatent(LatentFromSeed(first_seed + static_cast<uint32_t>(i)));
    length.push_back(s.hair_length);
    jaw.push_back(s.jaw_half_width);
    brow.push_back(s.brow_ridge);
    masc.push_back(s.masculinity);
  }
  HairFaceCorrelation c;
  c.count = count;
  c.length_vs_jaw = PearsonCorrelation(length, jaw);
  c.length_vs_brow = PearsonCorrelation(length, brow);
  c.length_vs_masculinity = PearsonCorrelation(length, masc);
  return c;
}

}  // namespace gh::teacher
