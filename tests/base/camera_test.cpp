#include "base/camera.h"

#include <gtest/gtest.h>

#include <functional>

#include "base/error.h"
#include "test_util.h"

namespace gh {
namespace {

TEST(Camera, FrontalOrbitLooksDownMinusZFromPlusZ) {
  const Camera cam = OrbitCamera(0, 0);
  EXPECT_NEAR((cam.CentreInWorld() - Eigen::Vector3d(0, 0, kOrbitRadius)).norm(), 0, 1e-12);
  // Camera x = world +x, camera y (down) = world -y, camera z (forward) = world -z.
  const Eigen::Matrix3d r = cam.world_from_cam.block<3, 3>(0, 0);
  EXPECT_NEAR((r - Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix()).norm(), 0, 1e-12);
}

TEST(Camera, FrontalLabelProjectsOriginToImageCentre) {
  const CameraLabel label = ToLabel(OrbitCamera(0, 0));
  const Camera cam = FromLabel(label);
  for (int res : {64, 512}) {
    Eigen::Vector2d px;
    double depth;
    ASSERT_TRUE(ProjectToPixel(cam, res, res, Eigen::Vector3d::Zero(), &px, &depth));
    EXPECT_NEAR(px.x(), res / 2.0, 1e-4);
    EXPECT_NEAR(px.y(), res / 2.0, 1e-4);
    EXPECT_NEAR(depth, kOrbitRadius, 1e-5);
  }
  // A point above the head (+y) lands in the upper half of the image (smaller row).
  Eigen::Vector2d px;
  ASSERT_TRUE(ProjectToPixel(cam, 512, 512, Eigen::Vector3d(0, 0.2, 0), &px));
  EXPECT_LT(px.y(), 256);
  // The subject's left (+x) appears on the image's right for a frontal camera.
  ASSERT_TRUE(ProjectToPixel(cam, 512, 512, Eigen::Vector3d(0.2, 0, 0), &px));
  EXPECT_GT(px.x(), 256);
}

TEST(Camera, LabelRoundTrip) {
  const Camera cam = OrbitCamera(37, -12);
  const Camera back = FromLabel(ToLabel(cam));
  EXPECT_NEAR((back.world_from_cam - cam.world_from_cam).cwiseAbs().maxCoeff(), 0, 1e-6);
  EXPECT_NEAR((back.k_norm - cam.k_norm).cwiseAbs().maxCoeff(), 0, 1e-6);
  const CameraLabel label = ToLabel(cam);
  EXPECT_EQ(label[16], static_cast<float>(kDefaultFocalNorm));
  EXPECT_EQ(label[18], 0.5f);
  EXPECT_EQ(label[24], 1.0f);
}

TEST(Camera, YawPitchRoundTripAndSigns) {
  for (double yaw : {-179.0, -135.0, -90.0, -30.0, 0.0, 45.0, 90.0, 120.0, 180.0}) {
    for (double pitch : {-40.0, -10.0, 0.0, 25.0}) {
      double y, p;
      YawPitchDeg(OrbitCamera(yaw, pitch), &y, &p);
      const double expect_yaw = yaw <= -180 ? yaw + 360 : yaw;
      EXPECT_NEAR(y, expect_yaw, 1e-9) << yaw << " " << pitch;
      EXPECT_NEAR(p, pitch, 1e-9) << yaw << " " << pitch;
    }
  }
  EXPECT_GT(OrbitCamera(30, 0).CentreInWorld().x(), 0);   // positive yaw toward +x
  EXPECT_LT(OrbitCamera(0, 20).CentreInWorld().y(), 0);   // positive pitch looks from below
  EXPECT_LT(OrbitCamera(180, 0).CentreInWorld().z(), 0);  // back view
  EXPECT_TRUE(IsBackView(180));
  EXPECT_TRUE(IsBackView(-90));
  EXPECT_FALSE(IsBackView(89.9));
  EXPECT_FALSE(IsBackView(360));
}

TEST(Camera, IntrinsicsScaleWithResolution) {
  const Camera cam = OrbitCamera(0, 0);
  const Eigen::Matrix3d k64 = cam.PixelK(64, 64), k512 = cam.PixelK(512, 512);
  EXPECT_NEAR(k512(0, 0) / k64(0, 0), 8.0, 1e-12);
  EXPECT_NEAR(k512(1, 2), 256.0, 1e-12);
  // The same world point keeps its relative image position at every resolution.
  Eigen::Vector2d a, b;
  const Eigen::Vector3d p(0.1, -0.15, 0.2);
  ProjectToPixel(cam, 64, 64, p, &a);
  ProjectToPixel(cam, 512, 512, p, &b);
  EXPECT_NEAR(a.x() / 64, b.x() / 512, 1e-12);
  EXPECT_NEAR(a.y() / 64, b.y() / 512, 1e-12);
}

TEST(Camera, MirrorReflectsTheImage) {
  const Camera cam = OrbitCamera(40, 10);
  const Camera mirrored = Mirror(cam);
  // Mirroring the world across x = 0 and the image left-right gives the same picture.
  const Eigen::Vector3d p(0.12, 0.05, 0.1);
  Eigen::Vector2d a, b;
  ASSERT_TRUE(ProjectToPixel(cam, 256, 256, p, &a));
  ASSERT_TRUE(ProjectToPixel(mirrored, 256, 256, Eigen::Vector3d(-p.x(), p.y(), p.z()), &b));
  EXPECT_NEAR(a.x(), 256 - b.x(), 1e-9);
  EXPECT_NEAR(a.y(), b.y(), 1e-9);
  double yaw;
  YawPitchDeg(mirrored, &yaw, nullptr);
  EXPECT_NEAR(yaw, -40, 1e-9);
  const CameraLabel label = ToLabel(cam);
  const CameraLabel ml = MirrorLabel(label);
  const CameraLabel direct = ToLabel(mirrored);
  for (int i = 0; i < 25; ++i) EXPECT_EQ(ml[i], direct[i]) << i;
  EXPECT_EQ(MirrorLabel(ml), label);
}

TEST(Camera, BehindTheCameraDoesNotProject) {
  const Camera cam = OrbitCamera(0, 0);
  Eigen::Vector2d px;
  EXPECT_FALSE(ProjectToPixel(cam, 64, 64, Eigen::Vector3d(0, 0, 3.0), &px));
}

TEST(Camera, FromLabelRejectsBadLabels) {
  CameraLabel label = ToLabel(OrbitCamera(0, 0));
  CameraLabel nan_label = label;
  nan_label[5] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(FromLabel(nan_label), Error);
  CameraLabel scaled = label;
  scaled[0] = 2.0f;  // not a rotation
  EXPECT_THROW(FromLabel(scaled), Error);
  CameraLabel bad_k = label;
  bad_k[16] = -1.0f;
  EXPECT_THROW(FromLabel(bad_k), Error);
}

TEST(Krt, RoundTripWithPixelCentreShift) {
  test::TempDir dir;
  std::vector<KrtCamera> cams;
  for (int i = 0; i < 3; ++i) {
    cams.push_back(
        KrtFromCamera(OrbitCamera(i * 50.0, -5.0 * i), 1334, 2048, "40" + std::to_string(i)));
  }
  // Our frontal camera has c = 0.5, i.e. the centre (W/2, H/2); in KRT that is W/2 - 0.5.
  EXPECT_NEAR(cams[0].k_pixels(0, 2), 1334 / 2.0 - 0.5, 1e-9);
  EXPECT_NEAR(cams[0].k_pixels(1, 2), 2048 / 2.0 - 0.5, 1e-9);
  const std::string path = (dir / "KRT").string();
  WriteKrt(path, cams);
  const auto read = ReadKrt(path);
  ASSERT_EQ(read.size(), cams.size());
  for (size_t i = 0; i < cams.size(); ++i) {
    EXPECT_EQ(read[i].name, cams[i].name);
    EXPECT_EQ(read[i].k_pixels, cams[i].k_pixels);
    EXPECT_EQ(read[i].cam_from_world, cams[i].cam_from_world);
    EXPECT_EQ(read[i].distortion, cams[i].distortion);
    const Camera back = CameraFromKrt(read[i], 1334, 2048);
    const Camera orig = OrbitCamera(i * 50.0, -5.0 * i);
    EXPECT_NEAR((back.world_from_cam - orig.world_from_cam).cwiseAbs().maxCoeff(), 0, 1e-12);
    EXPECT_NEAR((back.k_norm - orig.k_norm).cwiseAbs().maxCoeff(), 0, 1e-12);
  }
}

TEST(Krt, ReadRejectsMalformedFiles) {
  test::TempDir dir;
  const std::string path = (dir / "KRT").string();
  std::FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("400001\n1 0 0\n0 1 0\n", f);
  std::fclose(f);
  try {
    ReadKrt(path);
    FAIL() << "truncated KRT accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.path(), path);
  }
  EXPECT_THROW(ReadKrt((dir / "missing").string()), InputError);
}

// Each camera that this pipeline cannot use correctly is refused with its name and the reason.
TEST(Krt, ReadRejectsUnusableCameras) {
  test::TempDir dir;
  const KrtCamera good = KrtFromCamera(OrbitCamera(10.0, 5.0), 512, 512, "400001");
  struct Case {
    const char* reason;
    std::function<void(std::vector<KrtCamera>*)> change;
  };
  const std::vector<Case> cases = {
      {"focal lengths", [](auto* c) { (*c)[0].k_pixels.setZero(); }},
      {"focal lengths", [](auto* c) { (*c)[0].k_pixels(1, 1) = -100; }},
      {"distortion", [](auto* c) { (*c)[0].distortion[0] = 0.01; }},
      {"not a rotation", [](auto* c) { (*c)[0].cam_from_world(0, 0) *= 2; }},
      {"not a rotation", [](auto* c) { (*c)[0].cam_from_world.row(0) *= -1; }},
      {"from the head centre", [](auto* c) { (*c)[0].cam_from_world.col(3).setZero(); }},
      {"from the head centre",
       [](auto* c) { (*c)[0].cam_from_world(0, 3) = 18446744073709551616.0; }},
      {"appears twice", [](auto* c) { c->push_back(c->front()); }},
  };
  for (const Case& test_case : cases) {
    std::vector<KrtCamera> cams = {good};
    test_case.change(&cams);
    const std::string path = (dir / "cameras.krt").string();
    WriteKrt(path, cams);
    try {
      ReadKrt(path);
      ADD_FAILURE() << "accepted a camera with bad " << test_case.reason;
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), path);
      EXPECT_NE(std::string(e.what()).find(test_case.reason), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("400001"), std::string::npos) << e.what();
    }
  }
  WriteKrt((dir / "ok.krt").string(), {good});
  EXPECT_EQ(ReadKrt((dir / "ok.krt").string()).size(), 1u);
}

TEST(PoseSampler, CoversTheFullCircleWithBackViews) {
  PoseSamplerOptions opts;
  std::mt19937_64 rng(3);
  int back = 0, n = 4000;
  double min_yaw = 1e9, max_yaw = -1e9, max_pitch = 0;
  for (int i = 0; i < n; ++i) {
    const Pose p = SamplePose(opts, rng);
    back += IsBackView(p.yaw_deg);
    min_yaw = std::min(min_yaw, p.yaw_deg);
    max_yaw = std::max(max_yaw, p.yaw_deg);
    max_pitch = std::max(max_pitch, std::abs(p.pitch_deg));
  }
  EXPECT_NEAR(back / double(n), 0.5, 0.05);
  EXPECT_LT(min_yaw, -170);
  EXPECT_GT(max_yaw, 170);
  EXPECT_LE(max_pitch, opts.pitch_max_deg);
  // Same seed, same poses.
  std::mt19937_64 a(11), b(11);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(SamplePose(opts, a).yaw_deg, SamplePose(opts, b).yaw_deg);
}

}  // namespace
}  // namespace gh
