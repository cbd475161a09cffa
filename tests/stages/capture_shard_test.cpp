// Capture shards: disjoint units of work for a farm that add up to one run; reruns skip finished
// subjects.
#include <gtest/gtest.h>

#include <filesystem>

#include "base/error.h"
#include "base/fileio.h"
#include "stages/capture.h"
#include "test_util.h"

namespace gh {
namespace {

namespace fs = std::filesystem;

stages::CaptureOptions Small(const fs::path& out) {
  auto o = test::OptionsWith<stages::CaptureOptions>(
      R"({"subjects": 3, "cameras": 16, "res": 24, "head_mesh_res": 20, "antialias": false,)"
      R"( "preview": false})");
  o.out = out.string();
  return o;
}

TEST(CaptureShards, ShardsAddUpToOneRunAndRerunsSkip) {
  test::TempDir dir;
  stages::Capture::Run(Small(dir / "one"));
  for (const char* shard : {"0/2", "1/2"}) {
    stages::CaptureOptions o = Small(dir / "sharded");
    o.shard = shard;
    stages::Capture::Run(o);
  }
  for (const char* subject : {"subject_000", "subject_001", "subject_002"}) {
    for (const char* file : {"cameras.krt", "head.obj", "seg/cam000.png", "seg/cam015.png"}) {
      EXPECT_EQ(ReadText(dir / "one" / subject / file), ReadText(dir / "sharded" / subject / file))
          << subject << "/" << file;
    }
    EXPECT_EQ(ReadJson(dir / "one" / subject / "manifest.json"),
              ReadJson(dir / "sharded" / subject / "manifest.json"));
  }
  EXPECT_EQ(ReadJson(dir / "one" / "manifest.json"), ReadJson(dir / "sharded" / "manifest.json"));
  // A rerun leaves finished subjects alone (their files are not rewritten).
  const auto before = fs::last_write_time(dir / "one" / "subject_001" / "seg" / "cam003.png");
  stages::Capture::Run(Small(dir / "one"));
  EXPECT_EQ(fs::last_write_time(dir / "one" / "subject_001" / "seg" / "cam003.png"), before);
  stages::CaptureOptions bad = Small(dir / "bad");
  bad.shard = "3/3";
  EXPECT_THROW(bad.Check(), OptionError);
  bad.shard = "0/4";  // more shards than subjects
  EXPECT_THROW(bad.Check(), OptionError);
}

}  // namespace
}  // namespace gh
