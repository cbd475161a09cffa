#include "base/raster.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "base/error.h"

namespace gh {
namespace {

// Counts pixel centres (j + 0.5) in [lo, hi) along one axis: what the top-left rule covers for an
// axis-aligned rectangle.
int CentresInHalfOpen(double lo, double hi) {
  int count = 0;
  for (int j = -1000; j < 1000; ++j) {
    if (j + 0.5 >= lo && j + 0.5 < hi) ++count;
  }
  return count;
}

int CountCovered(const RasterBuffers& buffers) {
  int count = 0;
  for (int32_t id : buffers.face_id) count += id >= 0;
  return count;
}

Eigen::MatrixX3i Faces(std::initializer_list<std::array<int, 3>> list) {
  Eigen::MatrixX3i faces(list.size(), 3);
  int f = 0;
  for (const auto& tri : list) faces.row(f++) << tri[0], tri[1], tri[2];
  return faces;
}

TEST(RasterTest, RectangleCoversExactlyTheCentresInside) {
  Eigen::MatrixX3d screen(4, 3);
  screen << 10.3, 5.2, 1.0, 50.7, 5.2, 1.0, 50.7, 40.9, 1.0, 10.3, 40.9, 1.0;
  for (const auto& faces : {Faces({{0, 1, 2}, {0, 2, 3}}), Faces({{0, 2, 1}, {0, 3, 2}})}) {
    RasterBuffers buffers = RasterizeScreen(screen, faces, 64, 48);
    EXPECT_EQ(CountCovered(buffers), CentresInHalfOpen(10.3, 50.7) * CentresInHalfOpen(5.2, 40.9));
  }
}

TEST(RasterTest, DiscAreaMatchesAnalyticValue) {
  const int segments = 256;
  const double radius = 40.0;
  Eigen::MatrixX3d screen(segments + 1, 3);
  screen.row(0) << 64.0, 64.0, 2.0;
  Eigen::MatrixX3i faces(segments, 3);
  for (int s = 0; s < segments; ++s) {
    const double angle = 2.0 * kPi * s / segments;
    screen.row(s + 1) << 64.0 + radius * std::cos(angle), 64.0 + radius * std::sin(angle), 2.0;
    faces.row(s) << 0, s + 1, (s + 1) % segments + 1;
  }
  RasterBuffers buffers = RasterizeScreen(screen, faces, 128, 128);
  // Every pixel centre strictly inside the polygon is covered exactly once (the fan's spokes pass
  // through pixel corners and diagonals, where rounding differs between neighbouring faces).
  int strictly_inside = 0, on_boundary_or_inside = 0;
  for (int row = 0; row < 128; ++row) {
    for (int col = 0; col < 128; ++col) {
      double min_cross = 1e30;
      for (int s = 0; s < segments; ++s) {
        const Eigen::Vector3d a = screen.row(s + 1), b = screen.row((s + 1) % segments + 1);
        min_cross = std::min(min_cross, (b.x() - a.x()) * (row + 0.5 - a.y()) -
                                            (b.y() - a.y()) * (col + 0.5 - a.x()));
      }
      strictly_inside += min_cross > 1e-9;
      on_boundary_or_inside += min_cross > -1e-9;
      if (min_cross > 1e-9) EXPECT_GE(buffers.FaceAt(row, col), 0) << row << " " << col;
    }
  }
  const int covered = CountCovered(buffers);
  EXPECT_GE(covered, strictly_inside);
  EXPECT_LE(covered, on_boundary_or_inside);
  const double polygon_area = 0.5 * segments * radius * radius * std::sin(2.0 * kPi / segments);
  // The lattice count of a disc this size is within about 1% of its area.
  EXPECT_NEAR(covered, polygon_area, 0.01 * polygon_area);
}

// A jittered grid whose vertices sit on pixel centres and corners puts many pixel centres exactly
// on shared edges: the fill rule must give each to exactly one face (no holes, no double cover).
TEST(RasterTest, SharedEdgesNeitherLeakNorOverlap) {
  const int n = 6;
  const double step = 8.0;
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> jitter(-2, 2);
  Eigen::MatrixX3d screen((n + 1) * (n + 1), 3);
  for (int r = 0; r <= n; ++r) {
    for (int c = 0; c <= n; ++c) {
      double x = 4.5 + c * step;
      double y = 3.5 + r * step;
      if (r > 0 && r < n && c > 0 && c < n) {
        x += jitter(rng) * 0.5;
        y += jitter(rng) * 0.5;
      }
      screen.row(r * (n + 1) + c) << x, y, 1.0;
    }
  }
  Eigen::MatrixX3i faces(2 * n * n, 3);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      const int v00 = r * (n + 1) + c, v01 = v00 + 1, v10 = v00 + n + 1, v11 = v10 + 1;
      faces.row(2 * (r * n + c)) << v00, v01, v11;
      faces.row(2 * (r * n + c) + 1) << v00, v11, v10;
    }
  }
  const int width = 60, height = 56;
  RasterBuffers all = RasterizeScreen(screen, faces, width, height);
  const int expected =
      CentresInHalfOpen(4.5, 4.5 + n * step) * CentresInHalfOpen(3.5, 3.5 + n * step);
  EXPECT_EQ(CountCovered(all), expected);
  int sum_single = 0;
  for (int f = 0; f < faces.rows(); ++f) {
    RasterBuffers single = RasterizeScreen(screen, faces.row(f), width, height);
    sum_single += CountCovered(single);
  }
  EXPECT_EQ(sum_single, expected);
}

TEST(RasterTest, PerspectiveCorrectBarycentricsReproduceThePoint) {
  Camera camera;
  camera.k_norm << 1.2, 0.0, 0.5, 0.0, 1.2, 0.5, 0.0, 0.0, 1.0;
  // Move the camera so that world and camera frames differ.
  camera.world_from_cam.block<3, 3>(0, 0) =
      Eigen::AngleAxisd(0.3, Eigen::Vector3d(0.2, 1.0, 0.1).normalized()).toRotationMatrix();
  camera.world_from_cam.block<3, 1>(0, 3) << 0.1, -0.2, -0.3;
  Eigen::MatrixX3d points_in_cam(3, 3);
  points_in_cam << -0.4, -0.3, 1.0, 0.5, -0.2, 3.0, 0.0, 0.5, 1.5;  // strongly slanted in depth
  Eigen::MatrixX3d vertices(3, 3);
  for (int v = 0; v < 3; ++v) {
    vertices.row(v) = (camera.world_from_cam.block<3, 3>(0, 0) * points_in_cam.row(v).transpose() +
                       camera.world_from_cam.block<3, 1>(0, 3))
                          .transpose();
  }
  const int width = 80, height = 60;
  RasterBuffers buffers = RasterizeMesh(vertices, Faces({{0, 1, 2}}), camera, width, height);
  int covered = 0;
  for (int row = 0; row < height; ++row) {
    for (int col = 0; col < width; ++col) {
      const size_t p = static_cast<size_t>(row) * width + col;
      if (buffers.face_id[p] < 0) continue;
      ++covered;
      const float* b = &buffers.bary[p * 3];
      EXPECT_NEAR(b[0] + b[1] + b[2], 1.0, 1e-5);
      const Eigen::Vector3d point =
          b[0] * vertices.row(0) + b[1] * vertices.row(1) + b[2] * vertices.row(2);
      Eigen::MatrixX3d screen = ProjectToScreen(point.transpose(), camera, width, height);
      EXPECT_NEAR(screen(0, 0), col + 0.5, 1e-3);
      EXPECT_NEAR(screen(0, 1), row + 0.5, 1e-3);
      EXPECT_NEAR(screen(0, 2), buffers.depth[p], 1e-5);
    }
  }
  EXPECT_GT(covered, 300);
}

TEST(RasterTest, NearerFaceWinsInEitherOrder) {
  Eigen::MatrixX3d screen(6, 3);
  screen << 5, 5, 2.0, 30, 5, 2.0, 5, 30, 2.0,  // far
      10, 10, 1.0, 40, 12, 1.0, 12, 40, 1.0;    // near
  for (const auto& faces : {Faces({{0, 1, 2}, {3, 4, 5}}), Faces({{3, 4, 5}, {0, 1, 2}})}) {
    RasterBuffers buffers = RasterizeScreen(screen, faces, 48, 48);
    const int near_id = faces(0, 0) == 3 ? 0 : 1;
    const int far_id = 1 - near_id;
    EXPECT_EQ(buffers.FaceAt(15, 15), near_id);  // both cover it
    EXPECT_EQ(buffers.FaceAt(6, 6), far_id);     // only the far one
    EXPECT_EQ(buffers.FaceAt(25, 25), near_id);  // only the near one
    EXPECT_EQ(buffers.FaceAt(45, 45), -1);
    EXPECT_FLOAT_EQ(buffers.depth[15 * 48 + 15], 1.0f);
    EXPECT_TRUE(std::isinf(buffers.depth[45 * 48 + 45]));
  }
}

TEST(RasterTest, SkipsFacesBehindTheCameraAndDegenerateFaces) {
  Eigen::MatrixX3d screen(4, 3);
  screen << 5, 5, 1.0, 30, 5, 0.0, 5, 30, 1.0, 30, 30, 1.0;
  EXPECT_EQ(CountCovered(RasterizeScreen(screen, Faces({{0, 1, 2}}), 40, 40)), 0);
  EXPECT_EQ(CountCovered(RasterizeScreen(screen, Faces({{0, 3, 3}}), 40, 40)), 0);
  EXPECT_GT(CountCovered(RasterizeScreen(screen, Faces({{0, 3, 2}}), 40, 40)), 0);
}

// Screen coordinates beyond the int range (a camera 1.8e19 world units away) used to cast to
// INT_MIN and loop for minutes; now such faces clip to the image like any other.
TEST(RasterTest, HugeScreenCoordinatesFinishAtOnce) {
  Eigen::MatrixX3d screen(3, 3);
  screen << 1.8e19, 5, 1.0, 2e19, 5, 1.0, 1.9e19, 30, 1.0;
  EXPECT_EQ(CountCovered(RasterizeScreen(screen, Faces({{0, 1, 2}}), 40, 40)), 0);
  screen << -1e30, -1e30, 1.0, 1e30, -1e30, 1.0, 0, 1e30, 1.0;
  EXPECT_EQ(CountCovered(RasterizeScreen(screen, Faces({{0, 1, 2}}), 40, 40)), 40 * 40);
}

TEST(RasterTest, RejectsBadIndicesAndSizes) {
  Eigen::MatrixX3d screen(3, 3);
  screen << 5, 5, 1.0, 30, 5, 1.0, 5, 30, 1.0;
  EXPECT_THROW(RasterizeScreen(screen, Faces({{0, 1, 3}}), 40, 40), Error);
  EXPECT_THROW(RasterizeScreen(screen, Faces({{0, 1, 2}}), 0, 40), Error);
}

}  // namespace
}  // namespace gh
