// The trainer's draw of data set entries: rarity weights of the teacher's hair colours, the
// weighted draw, and each subject's hair colour as read from its views.
#include "model/sampling.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <random>
#include <set>

#include "base/error.h"
#include "fixture.h"
#include "io/dataset.h"
#include "model/data.h"
#include "test_util.h"

namespace gh::model {
namespace {

// n colours scattered by 0.01 around a centre.
std::vector<Rgb> Around(const Rgb& centre, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> jitter(0.0, 0.01);
  std::vector<Rgb> out(n);
  for (Rgb& c : out) {
    for (int k = 0; k < 3; ++k) c[k] = centre[k] + jitter(rng);
  }
  return out;
}

TEST(RarityWeights, ARareColourIsDrawnInInverseProportionToItsShare) {
  std::vector<Rgb> colours = Around({0.12, 0.075, 0.045}, 90, 1);  // dark brown: common
  for (const Rgb& c : Around({0.42, 0.41, 0.40}, 10, 2)) colours.push_back(c);  // grey: rare
  const std::vector<double> w = RarityWeights(colours, 0.05, 1.0, kBalanceMaxRatio);
  ASSERT_EQ(w.size(), 100u);
  double mean = 0, brown = 0, grey = 0;
  for (int i = 0; i < 100; ++i) (i < 90 ? brown : grey) += w[i], mean += w[i] / 100;
  EXPECT_NEAR(mean, 1.0, 1e-12);
  // With exponent 1 each class gets the same share of the draws, grey 9 x the weight of brown.
  EXPECT_NEAR(grey / brown, 1.0, 0.15);
  // Exponent 0.5: in between.
  const std::vector<double> half = RarityWeights(colours, 0.05, 0.5, kBalanceMaxRatio);
  double brown_half = 0, grey_half = 0;
  for (int i = 0; i < 100; ++i) (i < 90 ? brown_half : grey_half) += half[i];
  EXPECT_GT(grey_half / brown_half, 10.0 / 90.0 * 2.0);
  EXPECT_LT(grey_half / brown_half, 0.6);
  for (double x : RarityWeights(colours, 0.05, 0.0, kBalanceMaxRatio)) EXPECT_EQ(x, 1.0);
}

TEST(RarityWeights, ALoneColourIsCappedAndAnUnknownOneGetsTheMedian) {
  std::vector<Rgb> colours = Around({0.12, 0.075, 0.045}, 98, 3);
  colours.push_back({0.9, 0.9, 0.9});  // alone: density ~1 of ~98
  const double nan = std::numeric_limits<double>::quiet_NaN();
  colours.push_back({nan, nan, nan});  // a subject without hair pixels
  const std::vector<double> w = RarityWeights(colours, 0.05, 1.0, kBalanceMaxRatio);
  std::vector<double> common(w.begin(), w.begin() + 98);
  std::sort(common.begin(), common.end());
  const double median = common[49];
  EXPECT_NEAR(w[98] / median, kBalanceMaxRatio, 1e-6 * kBalanceMaxRatio);
  EXPECT_NEAR(w[99], median, 0.05 * median);
  EXPECT_THROW(RarityWeights(colours, 0.01, 1.0, 10.0), Error);
}

TEST(BatchEntries, WeightedDrawsFollowTheWeightsAndArePureFunctionsOfTheStep) {
  const std::vector<double> cumulative = CumulativeWeights({1.0, 0.0, 2.0, 7.0});
  std::map<int, int> counts;
  const int steps = 5000, batch = 4;
  for (int step = 0; step < steps; ++step) {
    const std::vector<int> entries = BatchEntries(11, step, batch, cumulative);
    ASSERT_EQ(entries, BatchEntries(11, step, batch, cumulative));
    for (int e : entries) ++counts[e];
  }
  const double n = steps * batch;
  EXPECT_EQ(counts.count(1), 0u);  // weight 0: never drawn
  EXPECT_NEAR(counts[0] / n, 0.1, 0.01);
  EXPECT_NEAR(counts[2] / n, 0.2, 0.01);
  EXPECT_NEAR(counts[3] / n, 0.7, 0.01);
  EXPECT_NE(BatchEntries(11, 0, 16, cumulative), BatchEntries(12, 0, 16, cumulative));
  EXPECT_THROW(CumulativeWeights({1.0, -1.0}), Error);
  EXPECT_THROW(CumulativeWeights({0.0, 0.0}), Error);
  EXPECT_THROW(CumulativeWeights({1.0, std::nan("")}), Error);
}

TEST(SubjectHairColours, EachSubjectsMeanOverTheHairPixelsOfAllItsViews) {
  test::TempDir dir;
  test::WriteTestInputs(dir.path(), 4, 2, 32);  // 4 subjects x 2 views
  io::Dataset dataset = io::ReadDataset((dir.path() / "data").string());
  const std::vector<Rgb> colours = SubjectHairColours(dataset, 32, 2, 1);
  ASSERT_EQ(colours.size(), static_cast<size_t>(dataset.num_latents));
  std::map<int, std::array<double, 4>> expected;  // RGB sums and the pixel count, per subject
  for (int i = 0; i < static_cast<int>(dataset.entries.size()); ++i) {
    torch::Tensor rgb, mask, seg;
    LoadEntry(dataset, i, 32, &rgb, &mask, &seg);
    auto& e = expected[dataset.entries[i].latent_row];
    for (int y = 0; y < 32; ++y) {
      for (int x = 0; x < 32; ++x) {
        if (seg[y][x].item<int64_t>() != 2) continue;
        for (int c = 0; c < 3; ++c) e[c] += rgb[c][y][x].item<double>();
        e[3] += 1;
      }
    }
  }
  std::set<long> distinct;
  for (const auto& [row, e] : expected) {
    ASSERT_GT(e[3], 0) << "subject " << row << " has no hair pixels";
    for (int c = 0; c < 3; ++c) EXPECT_NEAR(colours[row][c], e[c] / e[3], 1e-6);
    distinct.insert(std::lround(colours[row][0] * 1000));
  }
  EXPECT_GT(distinct.size(), 1u);  // the teacher's subjects differ in hair colour
  // The threshold: a subject needs min_pixels hair pixels, else its colour is unknown.
  for (const Rgb& c : SubjectHairColours(dataset, 32, 1, 32 * 32 * 2 + 1)) {
    EXPECT_TRUE(std::isnan(c[0]));
  }
  dataset.has_segs = false;
  EXPECT_THROW(SubjectHairColours(dataset, 32, 1, 1), InputError);
}

TEST(BatchLoader, DrawsByItsWeights) {
  test::TempDir dir;
  test::WriteTestInputs(dir.path(), 3, 2, 32);  // 6 entries
  const io::Dataset dataset = io::ReadDataset((dir.path() / "data").string());
  const std::vector<double> cumulative = CumulativeWeights({0, 0, 1, 0, 0, 3});
  BatchLoader loader(dataset, 32, 4, 5, 0, 2, 2, 0, 0, size_t{1} << 30, cumulative);
  for (int step = 0; step < 10; ++step) {
    const TrainBatch b = loader.Next();
    EXPECT_EQ(b.entries, BatchEntries(5, step, 4, cumulative));
    for (int e : b.entries) EXPECT_TRUE(e == 2 || e == 5);
  }
  EXPECT_THROW(BatchLoader(dataset, 32, 4, 5, 0, 1, 1, 0, 0, 0, CumulativeWeights({1, 2})), Error);
  // The balance's end: the weights up to that step, the uniform draw from it on (also when the
  // loader starts after it, as a resumed run's does).
  for (long first : {0L, 4L}) {
    BatchLoader ending(dataset, 32, 4, 5, first, 2, 2, 0, 0, size_t{1} << 30, cumulative, 3);
    for (long step = first; step < first + 6; ++step) {
      EXPECT_EQ(ending.Next().entries,
                step < 3 ? BatchEntries(5, step, 4, cumulative) : BatchEntries(5, step, 4, 6))
          << step;
    }
  }
  std::string summary;
  const std::vector<double> draw = HairColourBalanceDraw(dataset, 32, 0.5, 0.05, 1, &summary);
  EXPECT_EQ(draw.size(), dataset.entries.size());
  EXPECT_NE(summary.find("rarest tenth of 3 subjects"), std::string::npos) << summary;
}

}  // namespace
}  // namespace gh::model
