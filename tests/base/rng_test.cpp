#include "base/rng.h"

#include <gtest/gtest.h>

#include <numeric>

#include "base/error.h"

namespace gh {
namespace {

// Reference values computed with NumPy 1.24: numpy.random.RandomState(seed).randn(512).
struct Reference {
  uint32_t seed;
  double z0, z1, z2, z511, sum;
};
constexpr Reference kReferences[] = {
    {0, 1.764052345967664, 0.4001572083672233, 0.9787379841057392, 1.3749640663929898,
     -13.203225372007179},
    {1, 1.6243453636632417, -0.6117564136500754, -0.5281717522634557, 0.19686977925029145,
     25.26683518228805},
    {42, 0.4967141530112327, -0.13826430117118466, 0.6476885381006925, -0.05023810944913695,
     2.262630726256273},
    {4294967295u, 0.6484086742306527, 0.6693235306338161, -1.0805437227474493, -0.16334506047141822,
     12.683985847647667},
};

TEST(NumpyRandomState, LatentsMatchNumpyBitForBit) {
  for (const auto& ref : kReferences) {
    const auto z = LatentFromSeed(ref.seed);
    ASSERT_EQ(z.size(), 512u);
    EXPECT_EQ(z[0], ref.z0) << "seed " << ref.seed;
    EXPECT_EQ(z[1], ref.z1) << "seed " << ref.seed;
    EXPECT_EQ(z[2], ref.z2) << "seed " << ref.seed;
    EXPECT_EQ(z[511], ref.z511) << "seed " << ref.seed;
    // Summation order as numpy's pairwise sum differs; the sum agrees to rounding.
    EXPECT_NEAR(std::accumulate(z.begin(), z.end(), 0.0), ref.sum, 1e-10) << "seed " << ref.seed;
  }
}

TEST(NumpyRandomState, RandomSampleMatchesNumpy) {
  NumpyRandomState rs(7);
  EXPECT_EQ(rs.RandomSample(), 0.07630828937395717);
  EXPECT_EQ(rs.RandomSample(), 0.7799187922401146);
}

TEST(SeedList, ParsesRangesAndItems) {
  const auto seeds = ParseSeedList("0-3,10, 7-7");
  const std::vector<uint32_t> expected{0, 1, 2, 3, 10, 7};
  EXPECT_EQ(seeds, expected);
  EXPECT_EQ(ParseSeedList("4294967295"), std::vector<uint32_t>{4294967295u});
}

TEST(SeedList, RejectsBadInputNamingTheField) {
  for (const char* bad : {"", "a", "5-2", "1,,2", "-3", "4294967296", "1.5", "3-"}) {
    try {
      ParseSeedList(bad, "seeds");
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const OptionError& e) {
      EXPECT_EQ(e.field(), "seeds");
      EXPECT_NE(std::string(e.what()).find("seeds"), std::string::npos);
    }
  }
}

}  // namespace
}  // namespace gh
