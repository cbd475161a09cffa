#pragma once
// Which pixel centres a splat's extent ellipse d^T C d <= extent^2 (C the conic) reaches within a
// band of pixel rows or columns: the geometry of the tile binning, written once for the CPU
// (binning.cpp, 8 px tiles) and the CUDA kernels (cuda/tile_binning.cu, 16 px tiles). Torch-free,
// so that nvcc compiles it. Slack as for the pixel rectangle of ProjectGaussian (0.01 px, and 0.1%
// on the level), so no pixel with alpha >= 1/255 is missed.
#include "base/host_device.h"

namespace gh::splat {

// The extent ellipse of one splat, with the bounds the band tests share.
template <typename T>
struct ExtentEllipse {
  T mean_x, mean_y, a, b, c;  // centre (pixels) and conic [[a, b], [b, c]]
  T level;                    // the extent's squared radius with the slack
  T det;                      // a c - b^2
  T radius_x, radius_y;       // half width and half height of the ellipse
};

// S: the CPU's Splat<T> or the CUDA ScreenSplat<T> (mean_x, mean_y, conic_*, extent_sq).
template <typename T, typename S>
GH_HD inline ExtentEllipse<T> MakeExtentEllipse(const S& s) {
  ExtentEllipse<T> e;
  e.mean_x = s.mean_x;
  e.mean_y = s.mean_y;
  e.a = s.conic_a;
  e.b = s.conic_b;
  e.c = s.conic_c;
  e.level = s.extent_sq * T(1.001);
  e.det = e.a * e.c - e.b * e.b;
  e.radius_x = Sqrt(e.level * e.c / e.det);
  e.radius_y = Sqrt(e.level * e.a / e.det);
  return e;
}

// Along axis u (x or y; v the other axis): the first and last pixel index whose centre i + 0.5
// the ellipse reaches within the band of pixel centres band_start + 0.5 .. band_end - 0.5 on v.
// The ellipse cut to the band is convex, so those pixels form one interval, found at the band's
// heights nearest to the ellipse's two extreme points along u (at v offset -+v_extreme). False when
// the band misses the ellipse. conic_uu, conic_uv: the conic's entries for u; radius_v: the
// ellipse's half size along v.
template <typename T>
GH_HD inline bool BandReach(T mean_u, T mean_v, T conic_uu, T conic_uv, T level, T det, T radius_v,
                            T v_extreme, int band_start, int band_end, int* first, int* last) {
  const T slack = T(0.01);
  const T lo = Max(T(band_start) + T(0.5) - slack - mean_v, -radius_v);
  const T hi = Min(T(band_end) - T(0.5) + slack - mean_v, radius_v);
  if (lo > hi) return false;
  const T d_high = Min(hi, Max(lo, v_extreme)), d_low = Min(hi, Max(lo, -v_extreme));
  const T w_high = Sqrt(Max(T(0), conic_uu * level - det * d_high * d_high));
  const T w_low = Sqrt(Max(T(0), conic_uu * level - det * d_low * d_low));
  const T u_max = mean_u + (-conic_uv * d_high + w_high) / conic_uu + slack;
  const T u_min = mean_u + (-conic_uv * d_low - w_low) / conic_uu - slack;
  *first = static_cast<int>(Ceil(u_min - T(0.5)));
  *last = static_cast<int>(Floor(u_max - T(0.5)));
  return true;
}

// Height of the ellipse's rightmost point (the leftmost is at -it), for ColumnsInRows.
template <typename T>
GH_HD inline T RightmostDy(const ExtentEllipse<T>& e) {
  return -e.b * e.radius_x / e.c;
}
// Horizontal offset of the ellipse's lowest point (the highest is at -it), for RowsInColumns.
template <typename T>
GH_HD inline T LowestDx(const ExtentEllipse<T>& e) {
  return -e.b * e.radius_y / e.a;
}

// The pixel columns the ellipse reaches in pixel rows [row_start, row_end).
template <typename T>
GH_HD inline bool ColumnsInRows(const ExtentEllipse<T>& e, T dy_right, int row_start, int row_end,
                                int* col0, int* col1) {
  return BandReach(e.mean_x, e.mean_y, e.a, e.b, e.level, e.det, e.radius_y, dy_right, row_start,
                   row_end, col0, col1);
}
// The pixel rows the ellipse reaches in pixel columns [col_start, col_end).
template <typename T>
GH_HD inline bool RowsInColumns(const ExtentEllipse<T>& e, T dx_bottom, int col_start, int col_end,
                                int* row0, int* row1) {
  return BandReach(e.mean_y, e.mean_x, e.c, e.b, e.level, e.det, e.radius_x, dx_bottom, col_start,
                   col_end, row0, row1);
}

}  // namespace gh::splat
