// Template invariants and the texel map (the stage end to end: tests/stages/templates_test.cpp).
#include <gtest/gtest.h>

#include <cmath>

#include "base/anatomy.h"
#include "base/error.h"
#include "base/fileio.h"
#include "base/image.h"
#include "base/log.h"
#include "base/mesh.h"
#include "templates/implicit_head.h"
#include "templates/procedural.h"
#include "templates/texel_map.h"
#include "templates/uv_layout.h"
#include "test_util.h"

namespace gh {
namespace {

namespace an = gh::anatomy;

// Built once per test binary (each takes seconds).
const TriMesh& Face() {
  static const TriMesh mesh = templates::MakeFaceTemplate();
  return mesh;
}
const TriMesh& Hair() {
  static const TriMesh mesh = templates::MakeHairTemplate();
  return mesh;
}

void ExpectValidTemplate(const TriMesh& mesh) {
  MeshTopology topo = AnalyseTopology(mesh);
  EXPECT_EQ(topo.num_components, 1);
  EXPECT_TRUE(topo.IsManifold());
  EXPECT_EQ(topo.num_degenerate_faces, 0);
  EXPECT_EQ(topo.num_boundary_loops, 1);
  EXPECT_EQ(topo.euler_characteristic, 1);  // a disc
  ASSERT_TRUE(mesh.HasUvs());
  EXPECT_GE(mesh.uvs.minCoeff(), 0.0);
  EXPECT_LE(mesh.uvs.maxCoeff(), 1.0);
  EXPECT_EQ(mesh.face_uvs.rows(), mesh.faces.rows());
  templates::UvDistortion uv = templates::MeasureUvDistortion(mesh);
  EXPECT_EQ(uv.num_flipped_faces, 0);
  EXPECT_EQ(templates::CountUvOverlaps(mesh, 1024), 0);
  // Texel density roughly uniform: 90% of the surface within a factor 3 band.
  EXPECT_LT(uv.area_ratio_spread, 3.0);
  templates::TexelMap map = templates::BuildTexelMap(mesh, 256);
  EXPECT_GT(map.NumCovered(), 0.3 * 256 * 256);
  EXPECT_TRUE(mesh.vertices.allFinite());
  EXPECT_LE(mesh.vertices.cwiseAbs().maxCoeff(), 0.5 + 1e-12);
}

TEST(FaceTemplate, IsAManifoldDiscWithAValidUvLayout) {
  const TriMesh& face = Face();
  EXPECT_GE(face.NumVertices(), 5000);
  EXPECT_LE(face.NumVertices(), 15000);
  ExpectValidTemplate(face);
}

TEST(FaceTemplate, SitsOnTheMeanHeadOfAnatomy) {
  const TriMesh& m = Face();
  const double mm = 0.0026827;
  // Nose tip: the most anterior vertex.
  int tip;
  m.vertices.col(2).maxCoeff(&tip);
  EXPECT_NEAR(m.vertices(tip, 0), 0.0, 3 * mm);
  EXPECT_NEAR(m.vertices(tip, 1), an::kNoseTipY, 8 * mm);
  EXPECT_NEAR(m.vertices(tip, 2), an::kNoseTipZ, 5 * mm);
  EXPECT_NEAR(m.vertices.col(1).maxCoeff(), an::kCrownY, 5 * mm);
  // Chin: the lowest point of the front of the face.
  double chin_y = 1.0;
  for (int v = 0; v < m.NumVertices(); ++v) {
    if (std::abs(m.vertices(v, 0)) < 0.03 && m.vertices(v, 2) > 0.15)
      chin_y = std::min(chin_y, m.vertices(v, 1));
  }
  EXPECT_NEAR(chin_y, an::kChinY, 8 * mm);
  // Ears stand out of the skull on both sides, symmetrically.
  EXPECT_GT(m.vertices.col(0).maxCoeff(), an::kSkullHalfWidth + 10 * mm);
  EXPECT_NEAR(m.vertices.col(0).maxCoeff(), -m.vertices.col(0).minCoeff(), 2 * mm);
  // The neck is cut flat: the lowest vertices lie on the cut plane, and the face looks to +z.
  EXPECT_DOUBLE_EQ(m.vertices.col(1).minCoeff(), an::kNeckBottomY);
  EXPECT_LT(m.vertices.col(2).minCoeff(), -0.2);
}

TEST(FaceTemplate, FaceNormalsPointOutOfTheImplicitHead) {
  const TriMesh& m = Face();
  Eigen::MatrixX3d normals = FaceNormals(m);
  int inward = 0;
  for (int f = 0; f < m.NumFaces(); ++f) {
    Eigen::Vector3d c = (m.vertices.row(m.faces(f, 0)) + m.vertices.row(m.faces(f, 1)) +
                         m.vertices.row(m.faces(f, 2)))
                            .transpose() /
                        3.0;
    Eigen::Vector3d g =
        templates::SdfGradient([](const Eigen::Vector3d& p) { return templates::FaceSdf(p); }, c);
    if (normals.row(f).dot(g.normalized()) < 0.0) ++inward;
  }
  EXPECT_EQ(inward, 0);  // no folds, consistent outward orientation
}

TEST(HairTemplate, IsAManifoldDiscOutsideTheScalp) {
  const TriMesh& hair = Hair();
  EXPECT_GE(hair.NumVertices(), 3000);
  EXPECT_LE(hair.NumVertices(), 8000);
  ExpectValidTemplate(hair);
  const double mm = 0.0026827;
  // Outside the head everywhere, a few mm above the scalp.
  double min_clearance = 1.0;
  for (int v = 0; v < hair.NumVertices(); ++v) {
    min_clearance = std::min(min_clearance, templates::FaceSdf(hair.vertices.row(v).transpose()));
  }
  EXPECT_GT(min_clearance, 1.0 * mm);
  // The curtain reaches down the back; the front border is the hairline.
  EXPECT_NEAR(hair.vertices.col(1).minCoeff(), templates::kHairCurtainBottomY, 3 * mm);
  double front_y = 1.0;
  for (int v = 0; v < hair.NumVertices(); ++v) {
    if (std::abs(hair.vertices(v, 0)) < 0.03 && hair.vertices(v, 2) > 0.1)
      front_y = std::min(front_y, hair.vertices(v, 1));
  }
  EXPECT_NEAR(front_y, an::kHairlineFrontY, 5 * mm);
}

TEST(HairTemplate, IsDeterministic) {
  TriMesh again = templates::MakeHairTemplate();
  EXPECT_EQ(TopologyHash(again), TopologyHash(Hair()));
  EXPECT_TRUE(again.vertices == Hair().vertices);
  EXPECT_TRUE(again.uvs == Hair().uvs);
}

// A unit square in the z = 0 plane whose UVs equal its x, y.
TriMesh UnitSquare() {
  TriMesh m;
  m.vertices.resize(4, 3);
  m.vertices << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0;
  m.faces.resize(2, 3);
  m.faces << 0, 1, 2, 0, 2, 3;
  m.uvs = m.vertices.leftCols(2);
  m.face_uvs = m.faces;
  return m;
}

TEST(TexelMap, FullSquareCoversEveryTexelAtItsCentre) {
  TriMesh square = UnitSquare();
  const int t = 16;
  templates::TexelMap map = templates::BuildTexelMap(square, t);
  ASSERT_EQ(map.resolution, t);
  EXPECT_EQ(map.NumCovered(), t * t);
  Eigen::MatrixX3d points = templates::TexelPoints(square, map);
  ASSERT_EQ(points.rows(), t * t);
  for (int r = 0; r < t; ++r) {
    for (int c = 0; c < t; ++c) {
      EXPECT_FLOAT_EQ(map.coverage[r * t + c], 1.0f);
      EXPECT_NEAR(points(r * t + c, 0), (c + 0.5) / t, 1e-6);
      EXPECT_NEAR(points(r * t + c, 1), (r + 0.5) / t, 1e-6);
      EXPECT_NEAR(points(r * t + c, 2), 0.0, 1e-12);
    }
  }
}

TEST(TexelMap, HalfSquareKeepsOnlyFullyCoveredTexels) {
  TriMesh half = UnitSquare();
  half.faces.conservativeResize(1, 3);  // the triangle below the diagonal u = v
  half.face_uvs.conservativeResize(1, 3);
  const int t = 32;
  templates::TexelMap map = templates::BuildTexelMap(half, t);
  for (int r = 0; r < t; ++r) {
    for (int c = 0; c < t; ++c) {
      float cov = map.coverage[r * t + c];
      if (c > r) {
        EXPECT_FLOAT_EQ(cov, 1.0f) << r << " " << c;
      }
      if (c < r) {
        EXPECT_FLOAT_EQ(cov, 0.0f) << r << " " << c;
      }
      if (c == r) {  // the diagonal cuts these texels in half
        EXPECT_GT(cov, 0.3f);
        EXPECT_LT(cov, 0.8f);
        EXPECT_EQ(map.face[r * t + c], -1);
      }
    }
  }
  EXPECT_EQ(map.NumCovered(), t * (t - 1) / 2);
}

TEST(TexelMap, PointsLieOnTheTemplateAtTheirTexelUv) {
  const TriMesh& m = Face();
  const int t = 64;
  templates::TexelMap map = templates::BuildTexelMap(m, t);
  Eigen::MatrixX3d points = templates::TexelPoints(m, map);
  ASSERT_EQ(points.rows(), map.NumCovered());
  Eigen::MatrixX3d normals = FaceNormals(m);
  int row = 0;
  for (int i = 0; i < t * t; ++i) {
    int f = map.face[i];
    if (f < 0) continue;
    Eigen::Vector3d p = points.row(row++).transpose();
    const float* b = &map.bary[3 * i];
    EXPECT_NEAR(b[0] + b[1] + b[2], 1.0, 1e-5);
    EXPECT_GE(std::min({b[0], b[1], b[2]}), 0.0f);
    // On the face's plane...
    Eigen::Vector3d a = m.vertices.row(m.faces(f, 0)).transpose();
    EXPECT_NEAR((p - a).dot(normals.row(f).transpose()), 0.0, 1e-7);  // float barycentrics
    // ...and mapped back through the UVs, at the texel centre.
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    for (int k = 0; k < 3; ++k) uv += b[k] * m.uvs.row(m.face_uvs(f, k)).transpose();
    EXPECT_NEAR(uv.x(), ((i % t) + 0.5) / t, 1e-5);
    EXPECT_NEAR(uv.y(), ((i / t) + 0.5) / t, 1e-5);
  }
}

TEST(TexelMap, PointsFollowTheVerticesOfADeformedMesh) {
  const TriMesh& m = Hair();
  templates::TexelMap map = templates::BuildTexelMap(m, 32);
  TriMesh moved = m;
  Eigen::RowVector3d shift(0.1, -0.2, 0.3);
  moved.vertices.rowwise() += shift;
  moved.vertices.col(0) *= 2.0;
  Eigen::MatrixX3d before = templates::TexelPoints(m, map),
                   after = templates::TexelPoints(moved, map);
  ASSERT_EQ(before.rows(), after.rows());
  for (int i = 0; i < before.rows(); ++i) {
    EXPECT_NEAR(after(i, 0), 2.0 * (before(i, 0) + 0.1), 1e-6);
    EXPECT_NEAR(after(i, 1), before(i, 1) - 0.2, 1e-6);
    EXPECT_NEAR(after(i, 2), before(i, 2) + 0.3, 1e-6);
  }
}

TEST(TexelMap, RejectsBadInput) {
  TriMesh no_uvs = UnitSquare();
  no_uvs.uvs.resize(0, 2);
  no_uvs.face_uvs.resize(0, 3);
  EXPECT_THROW(templates::BuildTexelMap(no_uvs, 8), Error);
  EXPECT_THROW(templates::BuildTexelMap(UnitSquare(), 0), Error);
  templates::TexelMap map = templates::BuildTexelMap(UnitSquare(), 8);
  TriMesh one_face = UnitSquare();
  one_face.faces.conservativeResize(1, 3);
  EXPECT_THROW(templates::TexelPoints(one_face, map), Error);
}

TEST(UvLayout, DistortionAndOverlapMeasures) {
  TriMesh square = UnitSquare();
  templates::UvDistortion d = templates::MeasureUvDistortion(square);
  EXPECT_NEAR(d.area_ratio_p5, 1.0, 1e-12);
  EXPECT_NEAR(d.area_ratio_p95, 1.0, 1e-12);
  EXPECT_NEAR(d.angle_error_mean_deg, 0.0, 1e-9);
  EXPECT_EQ(d.num_flipped_faces, 0);
  EXPECT_EQ(templates::CountUvOverlaps(square, 64), 0);
  // Squash one triangle's UVs to half its area (a third of the UV area for half the surface),
  // then fold one over the other.
  TriMesh squashed = square;
  squashed.uvs.conservativeResize(5, 2);
  squashed.uvs.row(4) << 1.0, 0.5;
  squashed.face_uvs.row(0) << 0, 1, 4;
  d = templates::MeasureUvDistortion(squashed);
  EXPECT_GT(d.angle_error_mean_deg, 1.0);
  EXPECT_NEAR(templates::RegionDensityRatio(squashed, {true, false}), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(templates::RegionDensityRatio(squashed, {false, true}), 4.0 / 3.0, 1e-12);
  EXPECT_NEAR(templates::RegionDensityRatio(square, {true, false}), 1.0, 1e-12);
  TriMesh folded = square;
  folded.face_uvs.row(1) << 0, 1, 2;  // the same UV triangle twice
  EXPECT_GT(templates::CountUvOverlaps(folded, 64), 100);
}

}  // namespace
}  // namespace gh
