// Training batches: the memory budget of the decoded-image cache changes nothing but the memory.
#include "model/data.h"

#include <gtest/gtest.h>

#include "fixture.h"
#include "io/dataset.h"
#include "test_util.h"

namespace gh::model {
namespace {

void ExpectSameBatch(const TrainBatch& a, const TrainBatch& b) {
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.entries, b.entries);
  EXPECT_TRUE(torch::equal(a.rgb, b.rgb));
  EXPECT_TRUE(torch::equal(a.mask, b.mask));
  EXPECT_TRUE(torch::equal(a.seg, b.seg));
  EXPECT_EQ(a.seg.scalar_type(), torch::kLong);
  EXPECT_TRUE(torch::equal(a.z, b.z));
  EXPECT_TRUE(torch::equal(a.labels, b.labels));
}

TEST(BatchLoader, CacheBudgetBoundsMemoryAndKeepsTheBatches) {
  test::TempDir dir;
  test::WriteTestInputs(dir.path(), 6, 2, 32);  // 12 entries
  const io::Dataset dataset = io::ReadDataset((dir.path() / "data").string());
  ASSERT_EQ(dataset.entries.size(), 12u);
  const size_t entry_bytes = 32 * 32 * (3 * 4 + 4 + 1);  // RGB and mask floats, label bytes
  const size_t budget = 5 * entry_bytes;
  BatchLoader unlimited(dataset, 32, 4, 7, 0, 2, 2, 0, 0, size_t{1} << 30);
  BatchLoader bounded(dataset, 32, 4, 7, 0, 2, 2, 0, 0, budget);
  BatchLoader uncached(dataset, 32, 4, 7, 0, 1, 2, 0, 0, 0);
  for (int step = 0; step < 20; ++step) {
    const TrainBatch a = unlimited.Next(), b = bounded.Next(), c = uncached.Next();
    ExpectSameBatch(a, b);
    ExpectSameBatch(a, c);
  }
  // 80 draws from 12 entries: every entry has been seen and cached when the budget allows.
  EXPECT_EQ(unlimited.CachedEntries(), 12);
  EXPECT_EQ(unlimited.CachedBytes(), 12 * entry_bytes);
  EXPECT_EQ(bounded.CachedEntries(), 5);
  EXPECT_LE(bounded.CachedBytes(), budget);
  EXPECT_EQ(uncached.CachedEntries(), 0);
  EXPECT_EQ(uncached.CachedBytes(), 0u);
}

}  // namespace
}  // namespace gh::model
