// make-dataset as users run it: exit codes and messages for bad options and bad paths, and a small
// end-to-end teacher run, shard, merge and import.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "test_util.h"

namespace {

namespace fs = std::filesystem;
using gh::test::RunCommand;

std::string Tool() { return std::string(GH_TOOLS_DIR) + "/make-dataset"; }

int RunTool(const std::string& args, std::string* out) {
  return RunCommand(Tool() + " " + args, out);
}

TEST(MakeDatasetTool, NoSubcommandOrUnknownFlagIsAUsageError) {
  std::string out;
  EXPECT_EQ(RunTool("", &out), 2);
  EXPECT_EQ(RunTool("teacher --no-such-flag 3", &out), 2);
  EXPECT_NE(out.find("no-such-flag"), std::string::npos) << out;
}

TEST(MakeDatasetTool, BadOptionValuesNameTheOption) {
  gh::test::TempDir tmp;
  std::string out;
  EXPECT_EQ(RunTool("teacher --out " + (tmp / "d").string() + " --res 4", &out), 2);
  EXPECT_NE(out.find("'res'"), std::string::npos) << out;
  EXPECT_EQ(RunTool("teacher --out " + (tmp / "d").string() + " --subjects 2 --shard 2/2", &out),
            2);
  EXPECT_NE(out.find("'shard'"), std::string::npos) << out;
  EXPECT_EQ(RunTool("capture --out " + (tmp / "c").string() + " --cameras 8", &out), 2);
  EXPECT_NE(out.find("'cameras'"), std::string::npos) << out;
  EXPECT_EQ(RunTool("import --images a --labels b --segs c --out " + (tmp / "i").string(), &out),
            2);
  EXPECT_NE(out.find("'seeds'"), std::string::npos) << out;
}

TEST(MakeDatasetTool, BadPathsAreBadInput) {
  gh::test::TempDir tmp;
  std::string out;
  EXPECT_EQ(RunTool("import --images /nonexistent/imgs --labels /nonexistent/dataset.json --segs "
                    "/nonexistent/segs --seeds 0-3 --out " +
                        (tmp / "i").string(),
                    &out),
            3);
  EXPECT_NE(out.find("/nonexistent/imgs"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(tmp / "i"));
  EXPECT_EQ(RunTool("merge --inputs /nonexistent/shard0 --out " + (tmp / "m").string(), &out), 3);
  EXPECT_NE(out.find("/nonexistent/shard0"), std::string::npos) << out;
}

TEST(MakeDatasetTool, TeacherShardsMergeAndImportEndToEnd) {
  gh::test::TempDir tmp;
  std::string out;
  const std::string common = " --subjects 2 --views 2 --res 20 --seed 7 --no-preview";
  for (const char* shard : {"0/2", "1/2"}) {
    ASSERT_EQ(RunTool("teacher --out " + (tmp / (std::string("s") + shard[0])).string() + common +
                          " --shard " + shard,
                      &out),
              0)
        << out;
  }
  EXPECT_NE(out.find("hair-face correlation over 10000 seeds"), std::string::npos) << out;
  ASSERT_EQ(RunTool("merge --inputs " + (tmp / "s0").string() + " " + (tmp / "s1").string() +
                        " --out " + (tmp / "merged").string(),
                    &out),
            0)
      << out;
  for (const char* f : {"dataset.json", "latents.npy", "manifest.json", "images/000003.png"}) {
    EXPECT_TRUE(fs::is_regular_file(tmp / "merged" / f)) << f;
  }
  const std::string merged = (tmp / "merged").string();
  ASSERT_EQ(RunTool("import --images " + merged + " --labels " + merged + "/dataset.json --masks " +
                        merged + "/masks --segs " + merged + "/segs --seeds 7-8 --out " +
                        (tmp / "imported").string(),
                    &out),
            0)
      << out;
  EXPECT_TRUE(fs::is_regular_file(tmp / "imported" / "manifest.json"));
  // Importing again onto an existing folder is refused.
  EXPECT_EQ(RunTool("import --images " + merged + " --labels " + merged + "/dataset.json --segs " +
                        merged + "/segs --seeds 7-8 --out " + (tmp / "imported").string(),
                    &out),
            2);
  EXPECT_NE(out.find("already exists"), std::string::npos) << out;
}

}  // namespace
