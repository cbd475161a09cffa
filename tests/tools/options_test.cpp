// Every option is declared once (base/options.h): each tool's --help lists a flag for every field
// of its stage's options, with its unit; config-file keys are the same fields; flags win.
#include "base/options.h"

#include <gtest/gtest.h>

#include <fstream>
#include <string>
#include <type_traits>

#include "stages/build_pca.h"
#include "stages/capture.h"
#include "stages/fit_hair.h"
#include "stages/import.h"
#include "stages/merge.h"
#include "stages/render.h"
#include "stages/swap.h"
#include "stages/teacher.h"
#include "stages/templates.h"
#include "stages/train.h"
#include "test_util.h"

namespace {

using gh::test::RunCommand;

std::string Tool(const std::string& name) { return std::string(GH_TOOLS_DIR) + "/" + name; }

template <typename Stage>
void ExpectHelpListsEveryOption(const std::string& command) {
  std::string help;
  ASSERT_EQ(RunCommand(command + " --help", &help), 0) << help;
  EXPECT_EQ(help.find("{false}"), std::string::npos) << command << ": CLI11's raw flag names\n"
                                                     << help;
  typename Stage::Options options;
  int count = 0;
  options.VisitOptions([&](auto& field, const gh::OptionInfo& info) {
    ++count;
    if constexpr (std::is_same_v<std::decay_t<decltype(field)>, bool>) {
      // The flag column itself, "--x,--no-x": help texts of bools that default to on name --no-x.
      const std::string flag = gh::FlagFor(info.name);
      const std::string flags = flag + ",--no-" + flag.substr(2);
      const size_t at = help.find(flags);
      const char after = at == std::string::npos ? 'x' : help[at + flags.size()];
      EXPECT_TRUE(after == ' ' || after == '\n') << command << " --help lacks " << flags;
    }
    EXPECT_NE(help.find(gh::FlagFor(info.name)), std::string::npos)
        << command << " --help lacks " << gh::FlagFor(info.name) << "\n"
        << help;
    if (*info.meta.unit) {
      EXPECT_NE(help.find(std::string("[") + info.meta.unit + "]"), std::string::npos)
          << command << ": unit of " << info.name;
    }
  });
  EXPECT_GT(count, 1) << command;
}

TEST(ToolOptions, HelpListsAFlagForEveryDeclaredOption) {
  using namespace gh::stages;
  ExpectHelpListsEveryOption<Templates>(Tool("make-dataset") + " templates");
  ExpectHelpListsEveryOption<Capture>(Tool("make-dataset") + " capture");
  ExpectHelpListsEveryOption<Teacher>(Tool("make-dataset") + " teacher");
  ExpectHelpListsEveryOption<Merge>(Tool("make-dataset") + " merge");
  ExpectHelpListsEveryOption<Import>(Tool("make-dataset") + " import");
  ExpectHelpListsEveryOption<FitHair>(Tool("fit-hair"));
  ExpectHelpListsEveryOption<BuildPca>(Tool("build-pca"));
  ExpectHelpListsEveryOption<Train>(Tool("train"));
  ExpectHelpListsEveryOption<Render>(Tool("render"));
  ExpectHelpListsEveryOption<Swap>(Tool("swap"));
}

TEST(ToolOptions, ConfigKeysAreTheFieldsAndTheCommandLineWins) {
  gh::test::TempDir tmp;
  const std::string config = (tmp / "pca.json").string();
  std::ofstream(config) << R"({"components": 5000, "preview_size": 64})";
  std::string out;
  const std::string base = Tool("build-pca") + " --fits " + (tmp / "none").string() + " --out " +
                           (tmp / "pca").string() + " --config " + config;
  // The file's value is read (and refused, naming the field) ...
  EXPECT_EQ(RunCommand(base, &out), 2) << out;
  EXPECT_NE(out.find("'components'"), std::string::npos) << out;
  // ... unless the flag gives it: then the run gets as far as the missing input folder.
  EXPECT_EQ(RunCommand(base + " --components 3", &out), 3) << out;
  EXPECT_NE(out.find((tmp / "none").string()), std::string::npos) << out;
  // An unknown key makes the config file bad input, naming the file and the key.
  std::ofstream(config) << R"({"componets": 3})";
  EXPECT_EQ(RunCommand(base, &out), 3) << out;
  EXPECT_NE(out.find(config), std::string::npos) << out;
  EXPECT_NE(out.find("componets"), std::string::npos) << out;
}

TEST(ToolOptions, BoolOptionsTakeNoFormsAndOldFlagSpellingsStillWork) {
  gh::test::TempDir tmp;
  std::string out;
  EXPECT_EQ(RunCommand(Tool("make-dataset") + " templates --out " + (tmp / "t").string() +
                           " --no-preview --texture-res 4",
                       &out),
            2);
  EXPECT_NE(out.find("'texture_res'"), std::string::npos) << out;
  // --template is the kept spelling of --template-mesh.
  EXPECT_EQ(RunCommand(Tool("fit-hair") + " --capture " + (tmp / "c").string() + " --template " +
                           (tmp / "h.obj").string() + " --out " + (tmp / "f.ply").string(),
                       &out),
            3);
  EXPECT_NE(out.find((tmp / "c").string()), std::string::npos) << out;
}

}  // namespace
