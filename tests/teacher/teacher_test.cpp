// The procedural teacher: styles and their hair-face correlation, rendering invariants, meshing.
#include "teacher/teacher.h"

#include <gtest/gtest.h>
#include <omp.h>

#include <array>
#include <cmath>
#include <cstdio>

#include "base/camera.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/mesh.h"
#include "base/rng.h"
#include "teacher/style.h"

namespace gh {
namespace {

// First seed from `start` whose style satisfies `pred`.
template <typename Pred>
uint32_t FindSeed(uint32_t start, Pred pred) {
  for (uint32_t s = start; s < start + 2000; ++s) {
    if (pred(teacher::StyleFromLatent(LatentFromSeed(s)))) return s;
  }
  ADD_FAILURE() << "no seed with the requested style";
  return start;
}

double Fraction(const LabelImage& seg, int label) {
  int n = 0, total = 0;
  for (uint8_t v : seg.data) {
    total += v != 0;
    n += v == label;
  }
  return total ? static_cast<double>(n) / total : 0.0;
}

TEST(TeacherStyle, IsAFunctionOfTheLatent) {
  const teacher::TeacherStyle a = teacher::StyleFromLatent(LatentFromSeed(5));
  const teacher::TeacherStyle b = teacher::StyleFromLatent(LatentFromSeed(5));
  EXPECT_EQ(Json(a).dump(), Json(b).dump());
  const teacher::TeacherStyle c = teacher::StyleFromLatent(LatentFromSeed(6));
  EXPECT_NE(Json(a).dump(), Json(c).dump());
  EXPECT_THROW(teacher::StyleFromLatent(std::vector<double>(10, 0.0)), Error);
}

// Each of z[0 .. kStyleLatentDims) changes some subject's style when moved to either tail, and
// no later dimension changes any: profiles size the student's z_dim by this.
TEST(TeacherStyle, ReadsExactlyTheFirstStyleLatentDims) {
  for (int k = 0; k < 64; ++k) {
    bool changed = false;
    for (uint32_t s = 0; s < 64 && !changed; ++s) {
      std::vector<double> z = LatentFromSeed(s);
      const std::string base = Json(teacher::StyleFromLatent(z)).dump();
      for (double tail : {-3.5, 3.5}) {
        z[k] = tail;
        changed = changed || Json(teacher::StyleFromLatent(z)).dump() != base;
      }
    }
    EXPECT_EQ(changed, k < teacher::kStyleLatentDims) << "z[" << k << "]";
  }
}

// The style reads raw z, not only its direction: z scaled to unit second moment over the read
// dimensions (what StyleGAN's mapping sees) moves the skin or hair colour of a fifth of the seeds
// by more than 0.02 in luma (79 of 400), so a student that normalises z loses some of it.
TEST(TeacherStyle, ReadsTheLengthOfTheLatentNotOnlyItsDirection) {
  auto luma = [](const std::array<double, 3>& rgb) {
    return 0.299 * rgb[0] + 0.587 * rgb[1] + 0.114 * rgb[2];
  };
  int moved = 0;
  const int seeds = 400;
  for (uint32_t s = 0; s < seeds; ++s) {
    std::vector<double> z = LatentFromSeed(s);
    const teacher::TeacherStyle raw = teacher::StyleFromLatent(z);
    double square_sum = 0.0;
    for (int k = 0; k < teacher::kStyleLatentDims; ++k) square_sum += z[k] * z[k];
    const double to_unit = std::sqrt(teacher::kStyleLatentDims / square_sum);
    for (int k = 0; k < teacher::kStyleLatentDims; ++k) z[k] *= to_unit;
    const teacher::TeacherStyle unit = teacher::StyleFromLatent(z);
    moved += std::abs(luma(raw.skin_rgb) - luma(unit.skin_rgb)) > 0.02 ||
             std::abs(luma(raw.hair_rgb) - luma(unit.hair_rgb)) > 0.02;
  }
  std::printf("%d of %d seeds change colour by > 0.02 in luma\n", moved, seeds);
  EXPECT_GT(moved, seeds / 10);
}

TEST(TeacherStyle, StylesCoverTheRanges) {
  int buzz = 0, long_hair = 0, curly = 0, fringe = 0, pony = 0;
  for (uint32_t s = 0; s < 2000; ++s) {
    const teacher::TeacherStyle st = teacher::StyleFromLatent(LatentFromSeed(s));
    ASSERT_GE(st.hair_length, 0.0);
    ASSERT_LE(st.hair_length, 1.0);
    ASSERT_GE(st.hair_end_y, -0.5 - 1e-9);
    for (double v : st.skin_rgb) ASSERT_TRUE(v >= 0.0 && v <= 1.0);
    buzz += st.hair_length < 0.12;
    long_hair += st.hair_end_y < -0.35;
    curly += st.curliness > 0.5;
    fringe += st.fringe > 0.3;
    pony += st.ponytail;
  }
  EXPECT_GT(buzz, 100);
  EXPECT_GT(long_hair, 100);
  EXPECT_GT(curly, 100);
  EXPECT_GT(fringe, 100);
  EXPECT_GT(pony, 10);
}

TEST(TeacherStyle, HairLengthCorrelatesWithTheFaceOver10000Seeds) {
  const teacher::HairFaceCorrelation c = teacher::MeasureHairFaceCorrelation(0, 10000);
  EXPECT_EQ(c.count, 10000);
  // The masculinity factor shortens the hair and widens the jaw / strengthens the brow.
  EXPECT_LT(c.length_vs_masculinity, -0.6);
  EXPECT_LT(c.length_vs_jaw, -0.4);
  EXPECT_LT(c.length_vs_brow, -0.3);
  // A feature the factor does not drive stays uncorrelated (the measurement can tell them apart).
  std::vector<double> length, nose;
  for (uint32_t s = 0; s < 10000; ++s) {
    const teacher::TeacherStyle st = teacher::StyleFromLatent(LatentFromSeed(s));
    length.push_back(st.hair_length);
    nose.push_back(st.nose_width);
  }
  EXPECT_LT(std::fabs(teacher::PearsonCorrelation(length, nose)), 0.05);
}

TEST(TeacherRender, SameSeedSameCameraSameBytesForAnyThreadCount) {
  const teacher::ProceduralTeacher teacher(LatentFromSeed(3));
  const Camera cam = OrbitCamera(30.0, -10.0);
  const int threads = omp_get_max_threads();
  omp_set_num_threads(1);
  const teacher::TeacherRender a = teacher.Render(cam, 48, 48);
  omp_set_num_threads(std::max(2, threads));
  const teacher::TeacherRender b =
      teacher::ProceduralTeacher(LatentFromSeed(3)).Render(cam, 48, 48);
  omp_set_num_threads(threads);
  EXPECT_EQ(a.rgb.data, b.rgb.data);
  EXPECT_EQ(a.mask.data, b.mask.data);
  EXPECT_EQ(a.seg.data, b.seg.data);
  const teacher::TeacherRender c =
      teacher::ProceduralTeacher(LatentFromSeed(4)).Render(cam, 48, 48);
  EXPECT_NE(a.rgb.data, c.rgb.data);
}

TEST(TeacherRender, LabelsAreConsistentWithTheMask) {
  const teacher::ProceduralTeacher teacher(LatentFromSeed(
      FindSeed(0, [](const teacher::TeacherStyle& s) { return s.hair_end_y < -0.25; })));
  for (double yaw : {0.0, 100.0, -150.0}) {
    const teacher::TeacherRender r = teacher.Render(OrbitCamera(yaw, 15.0), 64, 64);
    ASSERT_EQ(r.rgb.channels, 3);
    int face = 0, hair = 0, partial = 0;
    for (int i = 0; i < 64; ++i) {
      for (int j = 0; j < 64; ++j) {
        const uint8_t s = r.seg.at(i, j), m = r.mask.at(i, j);
        ASSERT_LE(s, 2);
        EXPECT_EQ(s > 0, m >= 128) << "pixel " << i << "," << j;
        face += s == 1;
        hair += s == 2;
        partial += m > 0 && m < 255;
        if (m == 0) {  // background is white
          for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(r.rgb.at(i, j, c), 1.0f);
        }
      }
    }
    EXPECT_GT(face, 50) << "yaw " << yaw;
    EXPECT_GT(hair, 50) << "yaw " << yaw;
    EXPECT_GT(partial, 10) << "antialiased edges at yaw " << yaw;
  }
  // Without antialiasing the mask is binary.
  teacher::TeacherRenderSettings hard;
  hard.antialias = false;
  const teacher::TeacherRender r = teacher.Render(OrbitCamera(0, 0), 32, 32, hard);
  for (uint8_t m : r.mask.data) EXPECT_TRUE(m == 0 || m == 255);
}

TEST(TeacherRender, LongHairCoversTheBackOfTheHead) {
  const uint32_t seed = FindSeed(0, [](const teacher::TeacherStyle& s) {
    return s.hair_end_y < -0.35 && !s.ponytail && !s.bun;
  });
  const teacher::ProceduralTeacher teacher(LatentFromSeed(seed));
  const teacher::TeacherRender back = teacher.Render(OrbitCamera(180.0, 0.0), 64, 64);
  EXPECT_GT(Fraction(back.seg, 2), 0.8) << "seed " << seed;
  EXPECT_EQ(back.seg.at(32, 32), 2);
  EXPECT_EQ(back.seg.at(50, 32), 2);  // below the head centre: hair hanging down
  const teacher::TeacherRender front = teacher.Render(OrbitCamera(0.0, 0.0), 64, 64);
  EXPECT_EQ(front.seg.at(34, 32), 1);  // the face is open
  EXPECT_GT(Fraction(front.seg, 2), 0.15);
  EXPECT_LT(Fraction(front.seg, 2), 0.7);
}

TEST(TeacherRender, ShortHairStillCoversTheBackOfTheSkull) {
  const uint32_t seed =
      FindSeed(0, [](const teacher::TeacherStyle& s) { return s.hair_length < 0.1; });
  const teacher::ProceduralTeacher teacher(LatentFromSeed(seed));
  const teacher::TeacherRender back = teacher.Render(OrbitCamera(180.0, 0.0), 64, 64);
  EXPECT_EQ(back.seg.at(20, 32), 2);  // crown and back of the skull
  EXPECT_EQ(back.seg.at(60, 32), 1);  // neck
  EXPECT_GT(Fraction(back.seg, 2), 0.3);
}

TEST(TeacherRender, HeadSitsWhereTheAnatomySays) {
  const teacher::ProceduralTeacher teacher(LatentFromSeed(
      FindSeed(0, [](const teacher::TeacherStyle& s) { return s.hair_length < 0.1; })));
  // Points inside and outside the mean head (base/anatomy.h).
  EXPECT_LT(teacher.HeadDistance(Eigen::Vector3d(0, 0.05, 0)), 0.0);
  EXPECT_LT(teacher.HeadDistance(Eigen::Vector3d(0, -0.065, 0.29)), 0.0);  // nose tip
  EXPECT_GT(teacher.HeadDistance(Eigen::Vector3d(0, 0.05, 0.4)), 0.0);
  EXPECT_NEAR(teacher.HeadDistance(Eigen::Vector3d(0, 0.295, -0.025)), 0.0, 0.02);  // crown
  EXPECT_NEAR(teacher.HeadDistance(Eigen::Vector3d(0, -0.25, 0.17)), 0.0, 0.02);    // chin
  EXPECT_EQ(teacher.MaterialAt(Eigen::Vector3d(0.083, 0.035, 0.222)), teacher::kMatEye);
  EXPECT_EQ(teacher.MaterialAt(Eigen::Vector3d(0.0, 0.32, -0.02)), teacher::kMatHair);
  // The hair never covers the face: the distance without hair equals the total in front.
  EXPECT_DOUBLE_EQ(teacher.Distance(Eigen::Vector3d(0, -0.05, 0.35)),
                   teacher.HeadDistance(Eigen::Vector3d(0, -0.05, 0.35)));
}

TEST(MarchingTetrahedra, SphereIsClosedOrientedAndOnTheSurface) {
  const int n = 24;
  const double h = 1.0 / n, r = 0.31;
  std::vector<float> values((n + 1) * (n + 1) * (n + 1));
  for (int k = 0; k <= n; ++k) {
    for (int j = 0; j <= n; ++j) {
      for (int i = 0; i <= n; ++i) {
        values[(k * (n + 1) + j) * (n + 1) + i] =
            static_cast<float>(Eigen::Vector3d(i * h - 0.5, j * h - 0.5, k * h - 0.5).norm() - r);
      }
    }
  }
  const TriMesh mesh = teacher::MarchingTetrahedra(values, n, Eigen::Vector3d::Constant(-0.5), h);
  const MeshTopology topo = AnalyseTopology(mesh);
  EXPECT_EQ(topo.num_components, 1);
  EXPECT_EQ(topo.num_boundary_loops, 0);
  EXPECT_TRUE(topo.IsManifold());
  EXPECT_EQ(topo.num_degenerate_faces, 0);
  EXPECT_EQ(topo.euler_characteristic, 2);
  for (int v = 0; v < mesh.NumVertices(); ++v) EXPECT_NEAR(mesh.vertices.row(v).norm(), r, 0.2 * h);
  double volume = 0.0;  // positive when the faces are counter-clockwise seen from outside
  for (int f = 0; f < mesh.NumFaces(); ++f) {
    const Eigen::Vector3d a = mesh.vertices.row(mesh.faces(f, 0)),
                          b = mesh.vertices.row(mesh.faces(f, 1)),
                          c = mesh.vertices.row(mesh.faces(f, 2));
    volume += a.dot(b.cross(c)) / 6.0;
  }
  EXPECT_NEAR(volume, 4.0 / 3.0 * kPi * r * r * r, 0.03 * 4.0 / 3.0 * kPi * r * r * r);
  EXPECT_THROW(teacher::MarchingTetrahedra(values, n + 1, Eigen::Vector3d::Zero(), h), Error);
}

TEST(TeacherMesh, HeadMeshIsClosedAndLiesOnTheHeadSurface) {
  const teacher::ProceduralTeacher teacher(LatentFromSeed(7));
  const TriMesh mesh = teacher.HeadMesh(48);
  const MeshTopology topo = AnalyseTopology(mesh);
  EXPECT_EQ(topo.num_boundary_loops, 0);
  EXPECT_TRUE(topo.IsManifold());
  EXPECT_EQ(topo.num_degenerate_faces, 0);
  const double cell = 1.0 / 48;
  double max_abs = 0.0;
  for (int v = 0; v < mesh.NumVertices(); ++v) {
    max_abs = std::max(max_abs, std::fabs(teacher.HeadDistance(mesh.vertices.row(v).transpose())));
  }
  EXPECT_LT(max_abs, cell);
  const Eigen::Vector3d lo = mesh.vertices.colwise().minCoeff(),
                        hi = mesh.vertices.colwise().maxCoeff();
  EXPECT_NEAR(hi.y(), 0.29, 0.03);   // crown
  EXPECT_GT(hi.z(), 0.27);           // nose
  EXPECT_NEAR(lo.y(), -0.48, 0.02);  // the neck is closed at the bottom of the cube
  EXPECT_GT(hi.x(), 0.21);           // ears
}

}  // namespace
}  // namespace gh
