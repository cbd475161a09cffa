// The train executable: options, profiles and input errors map to clear messages and exit codes.
#include <gtest/gtest.h>

#include <string>

#include "test_util.h"

namespace {

std::string Train() { return std::string(GH_TOOLS_DIR) + "/train"; }

int RunTrainTool(const std::string& args, std::string* output) {
  return gh::test::RunCommand(Train() + " " + args + " 2>&1", output);
}

TEST(TrainTool, HelpListsTheOptions) {
  std::string out;
  EXPECT_EQ(RunTrainTool("--help", &out), 0);
  for (const char* flag :
       {"--data", "--templates", "--pca", "--out", "--profile", "--resume", "--device"}) {
    EXPECT_NE(out.find(flag), std::string::npos) << flag;
  }
}

TEST(TrainTool, MissingOptionsAndBadValuesExitWithUsage) {
  std::string out;
  EXPECT_EQ(RunTrainTool("--out /tmp/x", &out), 2);
  EXPECT_NE(out.find("data"), std::string::npos) << out;
  EXPECT_EQ(RunTrainTool("--data d --templates t --pca p --out o --batch 0", &out), 2);
  EXPECT_NE(out.find("batch"), std::string::npos) << out;
  EXPECT_EQ(RunTrainTool("--data d --templates t --pca p --out o --r1-gamma -1", &out), 2);
  EXPECT_NE(out.find("r1_gamma"), std::string::npos) << out;
  EXPECT_EQ(RunTrainTool("--data d --templates t --pca p --out o --profile no-such-profile", &out),
            2);
  EXPECT_NE(out.find("no-such-profile"), std::string::npos) << out;
  EXPECT_EQ(RunTrainTool("--data d --templates t --pca p --out o --device cuda:x", &out), 2);
  EXPECT_NE(out.find("device"), std::string::npos) << out;
#if !defined(GH_WITH_CUDA)
  // A build without the CUDA kernels refuses cuda by name (a CUDA build goes on to the inputs).
  EXPECT_EQ(RunTrainTool("--data d --templates t --pca p --out o --device cuda", &out), 2);
  EXPECT_NE(out.find("no CUDA kernels"), std::string::npos) << out;
#endif
}

TEST(TrainTool, ProfilesAreFoundByNameAndFlagsWin) {
  gh::test::TempDir dir;
  std::string out;
  // The quick profile is found; the missing data folder is then a bad input (exit 3).
  EXPECT_EQ(RunTrainTool("--profile quick --data " + (dir / "none").string() +
                             " --templates t --pca p "
                             "--out " +
                             (dir / "run").string(),
                         &out),
            3);
  EXPECT_NE(out.find("none"), std::string::npos) << out;
  // A flag overrides the profile's value and is checked.
  EXPECT_EQ(
      RunTrainTool("--profile quick --texture-res 48 --data d --templates t --pca p --out o", &out),
      2);
  EXPECT_NE(out.find("texture_res"), std::string::npos) << out;
}

}  // namespace
