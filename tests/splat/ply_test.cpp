// The 3DGS .ply: exact header, stored values as the format defines them, round trip, bad files.
#include "splat/ply.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>

#include "base/error.h"
#include "test_util.h"

namespace gh {
namespace {

splat::GaussianCloud RandomCloud(size_t n, int num_rest, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> g;
  splat::GaussianCloud c;
  c.num_rest = num_rest;
  for (size_t i = 0; i < n; ++i) {
    for (int k = 0; k < 3; ++k) c.means.push_back(u(rng) - 0.5f);
    for (int k = 0; k < 4; ++k) c.quats.push_back(g(rng));
    for (int k = 0; k < 3; ++k) c.scales.push_back(std::exp(-8.0f + 5.0f * u(rng)));
    c.opacities.push_back(0.01f + 0.98f * u(rng));
    for (int k = 0; k < 3; ++k) c.rgb.push_back(u(rng));
    for (int k = 0; k < num_rest; ++k) c.f_rest.push_back(0.1f * g(rng));
  }
  return c;
}

std::string ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

void WriteBytes(const std::filesystem::path& p, const std::string& bytes) {
  std::ofstream out(p, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

TEST(GaussianPly, HeaderIsExactlyTheStandardOne) {
  std::string expected =
      "ply\nformat binary_little_endian 1.0\nelement vertex 2\n"
      "property float x\nproperty float y\nproperty float z\n"
      "property float nx\nproperty float ny\nproperty float nz\n"
      "property float f_dc_0\nproperty float f_dc_1\nproperty float f_dc_2\n"
      "property float f_rest_0\nproperty float f_rest_1\nproperty float f_rest_2\n"
      "property float opacity\n"
      "property float scale_0\nproperty float scale_1\nproperty float scale_2\n"
      "property float rot_0\nproperty float rot_1\nproperty float rot_2\nproperty float rot_3\n"
      "end_header\n";
  EXPECT_EQ(splat::GaussianPlyHeader(2, 3), expected);
  test::TempDir dir;
  splat::WriteGaussianPly((dir / "a.ply").string(), RandomCloud(2, 3, 1));
  const std::string bytes = ReadBytes(dir / "a.ply");
  EXPECT_EQ(bytes.substr(0, expected.size()), expected);
  EXPECT_EQ(bytes.size(), expected.size() + 2 * 20 * sizeof(float));
}

TEST(GaussianPly, StoredValuesFollowTheFormat) {
  const splat::GaussianCloud cloud = RandomCloud(5, 0, 2);
  test::TempDir dir;
  splat::WriteGaussianPly((dir / "a.ply").string(), cloud);
  const std::string bytes = ReadBytes(dir / "a.ply");
  const size_t start = splat::GaussianPlyHeader(5, 0).size();
  ASSERT_EQ(bytes.size(), start + 5 * 17 * sizeof(float));
  for (size_t i = 0; i < 5; ++i) {
    float r[17];
    std::memcpy(r, bytes.data() + start + i * sizeof(r), sizeof(r));
    for (int k = 0; k < 3; ++k) EXPECT_EQ(r[k], cloud.means[3 * i + k]);
    for (int k = 3; k < 6; ++k) EXPECT_EQ(r[k], 0.0f);  // normals
    for (int k = 0; k < 3; ++k) {
      // What a viewer does with f_dc: 0.5 + C0 f_dc is the colour.
      EXPECT_NEAR(0.5 + 0.28209479177387814 * r[6 + k], cloud.rgb[3 * i + k], 1e-7);
    }
    const double o = cloud.opacities[i];
    EXPECT_FLOAT_EQ(r[9], float(std::log(o / (1 - o))));
    for (int k = 0; k < 3; ++k) EXPECT_FLOAT_EQ(r[10 + k], std::log(cloud.scales[3 * i + k]));
    for (int k = 0; k < 4; ++k) EXPECT_EQ(r[13 + k], cloud.quats[4 * i + k]);  // rot_0 = w
  }
}

TEST(GaussianPly, RoundTrip) {
  for (int num_rest : {0, 45}) {
    const splat::GaussianCloud cloud = RandomCloud(300, num_rest, 3 + num_rest);
    test::TempDir dir;
    const std::string path = (dir / "cloud.ply").string();
    splat::WriteGaussianPly(path, cloud);
    const splat::GaussianCloud back = splat::ReadGaussianPly(path);
    ASSERT_EQ(back.size(), cloud.size());
    EXPECT_EQ(back.num_rest, num_rest);
    // Stored as is: bit exact.
    EXPECT_EQ(back.means, cloud.means);
    EXPECT_EQ(back.quats, cloud.quats);
    EXPECT_EQ(back.f_rest, cloud.f_rest);
    // Through log, logit and the SH scale: exact up to the one float rounding of each direction.
    for (size_t i = 0; i < cloud.opacities.size(); ++i) {
      EXPECT_NEAR(back.opacities[i], cloud.opacities[i], 2e-7 / (1 - cloud.opacities[i]));
    }
    for (size_t i = 0; i < cloud.scales.size(); ++i) {
      EXPECT_NEAR(back.scales[i], cloud.scales[i], 1e-6 * cloud.scales[i]);
    }
    for (size_t i = 0; i < cloud.rgb.size(); ++i) EXPECT_NEAR(back.rgb[i], cloud.rgb[i], 1e-7);
    // The file itself round-trips: rewriting what was read stores the same values (to a float ulp).
    const std::string path2 = (dir / "again.ply").string();
    splat::WriteGaussianPly(path2, back);
    const splat::GaussianCloud again = splat::ReadGaussianPly(path2);
    EXPECT_EQ(again.means, cloud.means);
    EXPECT_EQ(again.quats, cloud.quats);
    for (size_t i = 0; i < cloud.rgb.size(); ++i) EXPECT_NEAR(again.rgb[i], back.rgb[i], 1e-7);
  }
}

TEST(GaussianPly, ReadsOtherPropertyOrdersAndExtraProperties) {
  // A file as other tools write it: properties shuffled, an extra one, comments, CRLF line ends.
  test::TempDir dir;
  const char* names[] = {"opacity", "x",       "y",       "z",      "extra",
                         "scale_0", "scale_1", "scale_2", "rot_0",  "rot_1",
                         "rot_2",   "rot_3",   "f_dc_0",  "f_dc_1", "f_dc_2"};
  std::string header =
      "ply\r\nformat binary_little_endian 1.0\r\ncomment made by hand\r\n"
      "element vertex 1\r\n";
  for (const char* n : names) header += std::string("property float ") + n + "\r\n";
  header += "end_header\r\n";
  const float row[15] = {0.0f, 1, 2, 3, 99, std::log(0.5f), 0, std::log(2.0f), 1, 0,
                         0,    0, 0, 1, -1};
  std::string bytes = header;
  bytes.append(reinterpret_cast<const char*>(row), sizeof(row));
  WriteBytes(dir / "other.ply", bytes);
  const splat::GaussianCloud c = splat::ReadGaussianPly((dir / "other.ply").string());
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c.means, (std::vector<float>{1, 2, 3}));
  EXPECT_FLOAT_EQ(c.opacities[0], 0.5f);
  EXPECT_FLOAT_EQ(c.scales[0], 0.5f);
  EXPECT_FLOAT_EQ(c.scales[1], 1.0f);
  EXPECT_FLOAT_EQ(c.scales[2], 2.0f);
  EXPECT_EQ(c.quats, (std::vector<float>{1, 0, 0, 0}));
  EXPECT_FLOAT_EQ(c.rgb[0], 0.5f);
  EXPECT_FLOAT_EQ(c.rgb[1], float(0.5 + splat::kShC0));
  EXPECT_FLOAT_EQ(c.rgb[2], float(0.5 - splat::kShC0));
}

TEST(GaussianPly, ClampsOpacityAndScaleToFiniteStoredValues) {
  splat::GaussianCloud c = RandomCloud(2, 0, 4);
  c.opacities = {1.0f, 0.0f};
  c.scales[0] = 0.0f;
  test::TempDir dir;
  splat::WriteGaussianPly((dir / "a.ply").string(), c);
  const splat::GaussianCloud back = splat::ReadGaussianPly((dir / "a.ply").string());
  EXPECT_NEAR(back.opacities[0], 1.0f, 2e-6);
  EXPECT_NEAR(back.opacities[1], 0.0f, 2e-6);
  EXPECT_LT(back.scales[0], 1e-20f);
}

TEST(GaussianPly, BadFilesAndCloudsGiveClearErrors) {
  test::TempDir dir;
  const std::string good = (dir / "good.ply").string();
  splat::WriteGaussianPly(good, RandomCloud(4, 0, 5));
  const std::string bytes = ReadBytes(good);
  auto expect_input_error = [&](const std::string& content, const std::string& needle) {
    const std::filesystem::path p = dir / "bad.ply";
    WriteBytes(p, content);
    try {
      splat::ReadGaussianPly(p.string());
      ADD_FAILURE() << "no error for " << needle;
    } catch (const InputError& e) {
      EXPECT_EQ(e.path(), p.string());
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  expect_input_error(bytes.substr(0, bytes.size() - 3), "truncated");
  expect_input_error("solid cube\n", "not a .ply file");
  std::string ascii = bytes;
  ascii.replace(ascii.find("binary_little_endian"), 20, "ascii");
  expect_input_error(ascii, "format 'ascii'");
  std::string no_opacity = bytes;
  no_opacity.replace(no_opacity.find("opacity"), 7, "opacit_");
  expect_input_error(no_opacity, "missing property 'opacity'");
  std::string doubles = bytes;
  doubles.replace(doubles.find("float x"), 7, "double x");
  expect_input_error(doubles, "only float properties");
  std::string nan_value = bytes;
  const float nan = std::nanf("");
  std::memcpy(nan_value.data() + splat::GaussianPlyHeader(4, 0).size(), &nan, sizeof(nan));
  expect_input_error(nan_value, "not finite");
  expect_input_error(bytes.substr(0, bytes.find("end_header")), "header ends early");
  expect_input_error(bytes.substr(0, 40), "unexpected header line");
  EXPECT_THROW(splat::ReadGaussianPly((dir / "missing.ply").string()), InputError);

  splat::GaussianCloud uneven = RandomCloud(3, 0, 6);
  uneven.rgb.pop_back();
  EXPECT_THROW(splat::WriteGaussianPly((dir / "x.ply").string(), uneven), Error);
  splat::GaussianCloud nan_cloud = RandomCloud(3, 0, 6);
  nan_cloud.means[4] = nan;
  EXPECT_THROW(splat::WriteGaussianPly((dir / "x.ply").string(), nan_cloud), Error);
  EXPECT_FALSE(std::filesystem::exists(dir / "x.ply"));
}

}  // namespace
}  // namespace gh
