// One declaration per option (base/options.h): fields and defaults, visiting order, JSON both ways.
#include "base/options.h"

#include <gtest/gtest.h>

#include <vector>

namespace gh {
namespace {

struct TestOptions {
#define GH_OPTIONS_DEF "base/options_test.def"
#include "base/option_fields.h"
};
GH_OPTION_JSON(TestOptions)

TEST(Options, FieldsHaveTheDeclaredDefaults) {
  const TestOptions o;
  EXPECT_EQ(o.out, "out/x");
  EXPECT_EQ(o.iterations, 500);
  EXPECT_DOUBLE_EQ(o.radius_mm, 2.5);
  EXPECT_TRUE(o.preview);
  EXPECT_TRUE(o.inputs.empty());
}

TEST(Options, VisitSeesEveryOptionOnceInDeclarationOrderWithItsUnitAndHelp) {
  TestOptions o;
  std::vector<std::string> names, units;
  o.VisitOptions([&](auto&, const OptionInfo& info) {
    names.push_back(info.name);
    units.push_back(info.meta.unit);
  });
  EXPECT_EQ(names, (std::vector<std::string>{"out", "iterations", "radius_mm", "preview", "inputs",
                                             "template_mesh"}));
  EXPECT_EQ(units, (std::vector<std::string>{"", "steps", "mm", "", "", ""}));
  std::string alias;
  o.VisitOptions([&](auto&, const OptionInfo& info) {
    if (info.meta.alias) alias = info.meta.alias;
  });
  EXPECT_EQ(alias, "--template");
}

TEST(Options, JsonRoundTripKeepsEveryValue) {
  TestOptions o;
  o.out = "elsewhere";
  o.iterations = 7;
  o.radius_mm = -1.25;
  o.preview = false;
  o.inputs = {"a", "b"};
  const nlohmann::json j = o;
  EXPECT_EQ(j.size(), 6u);
  EXPECT_EQ(j.at("iterations"), 7);
  const TestOptions back = j.get<TestOptions>();
  EXPECT_EQ(back.out, "elsewhere");
  EXPECT_EQ(back.iterations, 7);
  EXPECT_DOUBLE_EQ(back.radius_mm, -1.25);
  EXPECT_FALSE(back.preview);
  EXPECT_EQ(back.inputs, (std::vector<std::string>{"a", "b"}));
}

TEST(Options, MissingJsonFieldsTakeTheDefaultsAndWrongTypesThrow) {
  const TestOptions partial = nlohmann::json{{"iterations", 3}}.get<TestOptions>();
  EXPECT_EQ(partial.iterations, 3);
  EXPECT_EQ(partial.out, "out/x");
  EXPECT_TRUE(partial.preview);
  EXPECT_THROW((nlohmann::json{{"iterations", "many"}}.get<TestOptions>()),
               nlohmann::json::exception);
}

TEST(Options, FlagForTurnsUnderscoresIntoDashes) {
  EXPECT_EQ(FlagFor("num_views"), "--num-views");
  EXPECT_EQ(FlagFor("out"), "--out");
}

}  // namespace
}  // namespace gh
