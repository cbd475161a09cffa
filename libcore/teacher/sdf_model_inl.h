#pragma once
#include <algorithm>

namespace gh::teacher::internal {

template <typename F>
DistanceGrid BakeGrid(const F& f, int n, int coarse, float lo, float size) {
  DistanceGrid grid;
  grid.n = n;
  grid.lo = lo;
  grid.h = size / n;
  const int nn = n + 1;
  auto index = [nn](int i, int j, int k) { return (static_cast<size_t>(k) * nn + j) * nn + i; };
  auto position = [&](int i, int j, int k) {
    return V3(lo + i * grid.h, lo + j * grid.h, lo + k * grid.h);
  };
  grid.values.assign(static_cast<size_t>(nn) * nn * nn, 0.0f);
  // Level 0: every `coarse`-th node exactly.
#pragma omp parallel for schedule(dynamic, 1)
  for (int k = 0; k <= n; k += coarse) {
    for (int j = 0; j <= n; j += coarse) {
      for (int i = 0; i <= n; i += coarse) grid.values[index(i, j, k)] = f(position(i, j, k));
    }
  }
  // Halve the spacing until it is one node: a cell whose corners come within `near` of the surface
  // (the SDFs here are bounds with Lipschitz constants up to about 1.5) gets its new nodes exactly,
  // the others trilinearly.
  std::vector<uint8_t> near_cell;
  for (int s = coarse; s > 1; s /= 2) {
    const int half = s / 2, cells = n / s;
    const float near = 1.5f * s * grid.h * std::sqrt(3.0f);
    near_cell.assign(static_cast<size_t>(cells) * cells * cells, 0);
    for (int k = 0; k < cells; ++k) {
      for (int j = 0; j < cells; ++j) {
        for (int i = 0; i < cells; ++i) {
          float m = 1e30f;
          for (int c = 0; c < 8; ++c) {
            const float v = grid.values[index((i + (c & 1)) * s, (j + (c >> 1 & 1)) * s,
                                              (k + (c >> 2 & 1)) * s)];
            m = std::min(m, std::fabs(v));
          }
          near_cell[(static_cast<size_t>(k) * cells + j) * cells + i] = m <= near;
        }
      }
    }
    // The cells that hold a node: along each axis one cell, or two when it lies on a cell face.
    auto cell_range = [s, cells](int c, int* c0, int* c1) {
      if (c % s == 0) {
        *c0 = std::max(0, c / s - 1);
        *c1 = std::min(cells - 1, c / s);
      } else {
        *c0 = *c1 = c / s;
      }
    };
#pragma omp parallel for schedule(dynamic, 1)
    for (int k = 0; k <= n; k += half) {
      for (int j = 0; j <= n; j += half) {
        for (int i = 0; i <= n; i += half) {
          if (i % s == 0 && j % s == 0 && k % s == 0) continue;  // known from the level above
          int i0, i1, j0, j1, k0, k1;
          cell_range(i, &i0, &i1);
          cell_range(j, &j0, &j1);
          cell_range(k, &k0, &k1);
          bool exact = false;
          for (int ck = k0; ck <= k1 && !exact; ++ck) {
            for (int cj = j0; cj <= j1 && !exact; ++cj) {
              for (int ci = i0; ci <= i1 && !exact; ++ci) {
                exact = near_cell[(static_cast<size_t>(ck) * cells + cj) * cells + ci] != 0;
              }
            }
          }
          if (exact) {
            grid.values[index(i, j, k)] = f(position(i, j, k));
            continue;
          }
          const float tx = (i - i0 * s) / static_cast<float>(s);
          const float ty = (j - j0 * s) / static_cast<float>(s);
          const float tz = (k - k0 * s) / static_cast<float>(s);
          auto c = [&](int di, int dj, int dk) {
            return grid.values[index((i0 + di) * s, (j0 + dj) * s, (k0 + dk) * s)];
          };
          grid.values[index(i, j, k)] = Trilinear(c, tx, ty, tz);
        }
      }
    }
  }
  return grid;
}

inline float DistanceGrid::Sample(const V3& p) const {
  const float inv = 1.0f / h;
  const float gx = Clampf((p.x() - lo) * inv, 0.0f, n - 1e-3f);
  const float gy = Clampf((p.y() - lo) * inv, 0.0f, n - 1e-3f);
  const float gz = Clampf((p.z() - lo) * inv, 0.0f, n - 1e-3f);
  const int i = static_cast<int>(gx), j = static_cast<int>(gy), k = static_cast<int>(gz);
  const float tx = gx - i, ty = gy - j, tz = gz - k;
  const int nn = n + 1;
  const float* v = values.data() + (static_cast<size_t>(k) * nn + j) * nn + i;
  const size_t sy = nn, sz = static_cast<size_t>(nn) * nn;
  const float x00 = v[0] + (v[1] - v[0]) * tx;
  const float x10 = v[sy] + (v[sy + 1] - v[sy]) * tx;
  const float x01 = v[sz] + (v[sz + 1] - v[sz]) * tx;
  const float x11 = v[sz + sy] + (v[sz + sy + 1] - v[sz + sy]) * tx;
  const float y0 = x00 + (x10 - x00) * ty;
  const float y1 = x01 + (x11 - x01) * ty;
  return y0 + (y1 - y0) * tz;
}

}  // namespace gh::teacher::internal
