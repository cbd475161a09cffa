#include "eval/metrics.h"

#include <gtest/gtest.h>
#include <torch/script.h>
#include <torch/torch.h>

#include <cmath>

#include "base/error.h"
#include "eval/features.h"
#include "test_util.h"

namespace gh {
namespace {

// The deterministic features the reference values were computed on (NumPy 1.24 / SciPy 1.10,
// pytorch-fid's calculate_frechet_distance with scipy.linalg.sqrtm of the covariance product).
eval::FeatureStats MakeFeatures(int n, int d, double a, double scale, double shift) {
  eval::FeatureStats stats(d);
  std::vector<float> row(d);
  std::vector<double> rowd(d);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < d; ++j) {
      rowd[j] = scale * (std::sin(i * 0.37 + j * 1.3 + a) + 0.1 * std::cos(i * j * 0.11 + a) +
                         0.05 * j * std::sin(i * 0.05 * (a + 1))) +
                shift;
      row[j] = static_cast<float>(rowd[j]);
    }
    stats.Add(row.data());
  }
  return stats;
}

TEST(FrechetDistance, MatchesTheStandardFormula) {
  // Features pass through float32 here; the reference used float64: agreement to 1e-6 relative
  // needs the same inputs, so compare the float64 statistics path too.
  struct Case {
    int n1, n2, d;
    double a1, a2, scale2, shift2, reference;
  };
  const Case cases[] = {{300, 250, 8, 0.0, 0.7, 1.5, 0.3, 1.7702675226408822},
                        {400, 400, 16, 0.2, 1.9, 0.6, -0.2, 2.3052017422892668}};
  for (const auto& c : cases) {
    // Exact double statistics, computed directly.
    auto stats_d = [](int n, int d, double a, double scale, double shift, Eigen::VectorXd* mu,
                      Eigen::MatrixXd* cov) {
      Eigen::MatrixXd x(n, d);
      for (int i = 0; i < n; ++i)
        for (int j = 0; j < d; ++j)
          x(i, j) = scale * (std::sin(i * 0.37 + j * 1.3 + a) + 0.1 * std::cos(i * j * 0.11 + a) +
                             0.05 * j * std::sin(i * 0.05 * (a + 1))) +
                    shift;
      *mu = x.colwise().mean().transpose();
      const Eigen::MatrixXd centred = x.rowwise() - mu->transpose();
      *cov = centred.transpose() * centred / (n - 1);
    };
    Eigen::VectorXd mu1, mu2;
    Eigen::MatrixXd s1, s2;
    stats_d(c.n1, c.d, c.a1, 1.0, 0.0, &mu1, &s1);
    stats_d(c.n2, c.d, c.a2, c.scale2, c.shift2, &mu2, &s2);
    const double fd = eval::FrechetDistance(mu1, s1, mu2, s2);
    EXPECT_NEAR(fd, c.reference, 1e-6 * c.reference);
    // Through FeatureStats (float32 features): the same to float precision.
    const double fd_stats = eval::FrechetDistance(
        MakeFeatures(c.n1, c.d, c.a1, 1.0, 0.0), MakeFeatures(c.n2, c.d, c.a2, c.scale2, c.shift2));
    EXPECT_NEAR(fd_stats, c.reference, 1e-4 * c.reference);
  }
}

TEST(FrechetDistance, ZeroForIdenticalAndGrowsWithShift) {
  const eval::FeatureStats a = MakeFeatures(200, 6, 0.3, 1.0, 0.0);
  EXPECT_NEAR(eval::FrechetDistance(a, a), 0.0, 1e-9);
  const eval::FeatureStats b = MakeFeatures(200, 6, 0.3, 1.0, 0.5);
  // A pure mean shift by 0.5 in 6 dimensions adds 6 * 0.25.
  EXPECT_NEAR(eval::FrechetDistance(a, b), 1.5, 1e-5);
  EXPECT_THROW(eval::FrechetDistance(a, MakeFeatures(10, 5, 0, 1, 0)), Error);
}

TEST(ImageMetrics, PsnrSsimAndIou) {
  Image a(32, 32, 3, 0.5f), b = a;
  EXPECT_TRUE(std::isinf(eval::Psnr(a, b)));
  EXPECT_NEAR(eval::Ssim(a, b), 1.0, 1e-12);
  for (float& v : b.data) v += 0.1f;
  EXPECT_NEAR(eval::Psnr(a, b), 20.0, 1e-4);  // MSE 0.01
  // Structure destroyed: a checkerboard against its inverse has strongly negative SSIM.
  Image c(32, 32, 1), d(32, 32, 1);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      c.at(y, x, 0) = ((x + y) % 2) ? 1.0f : 0.0f;
      d.at(y, x, 0) = 1.0f - c.at(y, x, 0);
    }
  EXPECT_LT(eval::Ssim(c, d), -0.9);
  EXPECT_THROW(eval::Psnr(a, c), Error);

  LabelImage m1(10, 10), m2(10, 10);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) {
      m1.at(y, x) = x < 5 ? 255 : 0;  // 50 pixels
      m2.at(y, x) = x < 4 ? 255 : 0;  // 40 pixels, all inside m1
    }
  EXPECT_NEAR(MaskIou(m1, m2), 0.8, 1e-12);
  LabelImage s1(4, 1), s2(4, 1);
  s1.data = {0, 1, 2, 2};
  s2.data = {0, 2, 2, 1};
  EXPECT_NEAR(eval::LabelIou(s1, s2, 2), 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(eval::LabelIou(s1, s2, 0), 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(eval::LabelIou(s1, s2, 5)));
}

TEST(ImageMetrics, SquaredErrorByLabelSplitsTheTotal) {
  Image a(4, 2, 3, 0.0f), b(4, 2, 3, 0.0f);
  LabelImage labels(4, 2);
  labels.data = {0, 0, 1, 1, 2, 2, 2, 3};  // label 3 is not counted with num_labels 3
  for (int x = 0; x < 4; ++x) {
    b.at(0, x, 0) = 0.1f * (x + 1);  // row 0: labels 0, 0, 1, 1
    b.at(1, x, 2) = 0.5f;            // row 1: labels 2, 2, 2, 3
  }
  const eval::RegionError r = eval::SquaredErrorByLabel(a, b, labels, 3);
  ASSERT_EQ(r.squared_error.size(), 3u);
  EXPECT_NEAR(r.squared_error[0], 0.01 + 0.04, 1e-6);
  EXPECT_NEAR(r.squared_error[1], 0.09 + 0.16, 1e-6);
  EXPECT_NEAR(r.squared_error[2], 3 * 0.25, 1e-6);
  EXPECT_EQ(r.pixels[0], 2);
  EXPECT_EQ(r.pixels[1], 2);
  EXPECT_EQ(r.pixels[2], 3);
  // With every label counted the regions add up to the whole image's squared error.
  const eval::RegionError all = eval::SquaredErrorByLabel(a, b, labels, 4);
  const double total =
      all.squared_error[0] + all.squared_error[1] + all.squared_error[2] + all.squared_error[3];
  EXPECT_NEAR(10.0 * std::log10(1.0 / (total / a.data.size())), eval::Psnr(a, b), 1e-4);
  EXPECT_THROW(eval::SquaredErrorByLabel(a, b, LabelImage(3, 2), 3), Error);
}

TEST(ImageMetrics, MeanColourOfLabelAveragesOnlyThatLabel) {
  Image image(3, 1, 3, 0.0f);
  LabelImage labels(3, 1);
  labels.data = {2, 1, 2};
  image.at(0, 0, 0) = 0.2f, image.at(0, 2, 0) = 0.6f, image.at(0, 1, 1) = 1.0f;
  const eval::RegionColour hair = eval::MeanColourOfLabel(image, labels, 2);
  ASSERT_EQ(hair.pixels, 2);
  ASSERT_EQ(hair.mean.size(), 3u);
  EXPECT_NEAR(hair.mean[0], 0.4, 1e-6);
  EXPECT_NEAR(hair.mean[1], 0.0, 1e-12);  // the face pixel's green is not counted
  const eval::RegionColour none = eval::MeanColourOfLabel(image, labels, 0);
  EXPECT_EQ(none.pixels, 0);
  EXPECT_TRUE(none.mean.empty());
  EXPECT_THROW(eval::MeanColourOfLabel(image, LabelImage(2, 1), 2), Error);
}

TEST(ImageMetrics, CompareSilhouettesCountsSpillMissAndShift) {
  // Teacher covers columns 0-1 of a 4x1 image, the student columns 1-3 (column 3 as hair).
  LabelImage student(4, 1), teacher(4, 1);
  student.data = {0, 1, 1, 2};
  teacher.data = {255, 200, 100, 0};  // 100 is below the mask threshold
  const eval::SilhouetteError e = eval::CompareSilhouettes(student, teacher);
  EXPECT_NEAR(e.spill, 2.0 / 4, 1e-12);
  EXPECT_NEAR(e.spill_hair, 1.0 / 4, 1e-12);
  EXPECT_NEAR(e.miss, 1.0 / 4, 1e-12);
  EXPECT_NEAR(e.shift_x_px, 2.5 - 1.0, 1e-12);  // centroids 2.5 and 1.0
  EXPECT_NEAR(e.shift_y_px, 0.0, 1e-12);
  const eval::SilhouetteError same = eval::CompareSilhouettes(LabelImage(4, 1), LabelImage(4, 1));
  EXPECT_EQ(same.spill + same.miss + same.shift_x_px, 0.0);
  EXPECT_THROW(eval::CompareSilhouettes(student, LabelImage(3, 1)), Error);
}

TEST(ImageMetrics, CorrelationOfSeries) {
  EXPECT_NEAR(eval::Correlation({1, 2, 3}, {2, 4, 6}), 1.0, 1e-12);
  EXPECT_NEAR(eval::Correlation({1, 2, 3}, {3, 2, 1}), -1.0, 1e-12);
  EXPECT_NEAR(eval::Correlation({1, 2, 3, 4}, {1, -1, -1, 1}), 0.0, 1e-12);
  EXPECT_TRUE(std::isnan(eval::Correlation({1, 1, 1}, {1, 2, 3})));
  EXPECT_TRUE(std::isnan(eval::Correlation({1}, {1})));
  EXPECT_THROW(eval::Correlation({1, 2}, {1}), Error);
}

TEST(Features, BuiltinIsNamedApartFromFidAndSeesDifferences) {
  auto ex = eval::MakeBuiltinExtractor();
  EXPECT_EQ(ex->MetricName(), "fd_builtin");
  Image white(64, 64, 3, 1.0f), red(64, 64, 3, 0.0f);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) red.at(y, x, 0) = 1.0f;
  const auto f = ex->Extract({white, red, white});
  ASSERT_EQ(f.size(), 3u * ex->Dim());
  double diff_same = 0, diff_other = 0;
  for (int i = 0; i < ex->Dim(); ++i) {
    diff_same += std::abs(f[i] - f[2 * ex->Dim() + i]);
    diff_other += std::abs(f[i] - f[ex->Dim() + i]);
  }
  EXPECT_EQ(diff_same, 0.0);
  EXPECT_GT(diff_other, 1.0);
}

TEST(Features, TorchScriptNetworkIsLoadedAndCalled) {
  test::TempDir dir;
  // A TorchScript "network" compiled here: per-channel means and the max, with StyleGAN's
  // return_features argument.
  torch::jit::Module m("Probe");
  m.define(R"(
    def forward(self, x, return_features: bool = False):
        means = x.mean(dim=[2, 3])
        top = x.amax(dim=[1, 2, 3]).unsqueeze(1)
        if return_features:
            return torch.cat([means, top], dim=1)
        return means
  )");
  const std::string path = (dir / "probe.pt").string();
  m.save(path);
  auto ex = eval::MakeTorchScriptExtractor(path, "cpu", 32);
  EXPECT_EQ(ex->MetricName(), "fid");
  ASSERT_EQ(ex->Dim(), 4);  // called with return_features=True
  Image img(16, 16, 3, 0.5f);
  const auto f = ex->Extract({img});
  EXPECT_NEAR(f[0], 127.5f, 1e-3);  // images are given in [0, 255]
  EXPECT_NEAR(f[3], 127.5f, 1e-3);
  EXPECT_THROW(eval::MakeTorchScriptExtractor((dir / "missing.pt").string()), InputError);
  std::FILE* bad = std::fopen((dir / "bad.pt").c_str(), "w");
  std::fputs("not a zip", bad);
  std::fclose(bad);
  EXPECT_THROW(eval::MakeTorchScriptExtractor((dir / "bad.pt").string()), InputError);
  EXPECT_THROW(eval::MakeTorchScriptExtractor(path, "tpu"), OptionError);
}

TEST(Features, IdentityEmbeddingsAreUnitVectors) {
  test::TempDir dir;
  torch::jit::Module m("Id");
  m.define(R"(
    def forward(self, x):
        return torch.cat([x.mean(dim=[2, 3]), x.std(dim=[2, 3])], dim=1) + 0.1
  )");
  const std::string path = (dir / "id.pt").string();
  m.save(path);
  eval::IdentityNetwork net(path, "cpu", 16);
  EXPECT_EQ(net.Dim(), 6);
  const auto e = net.Embed({Image(20, 20, 3, 0.3f)});
  double norm = 0;
  for (float v : e) norm += v * v;
  EXPECT_NEAR(norm, 1.0, 1e-5);
}

}  // namespace
}  // namespace gh
