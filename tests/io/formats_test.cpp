// The formats registry (io/formats.h): manifests round trip, wrong formats and versions fail
// naming the file, and every registered format is named once.
#include "io/formats.h"

#include <gtest/gtest.h>

#include <fstream>
#include <set>

#include "base/error.h"
#include "base/fileio.h"
#include "test_util.h"

namespace gh {
namespace {

constexpr io::FileFormat kTest{"3dgh.test", 2, 1, "a test file"};
constexpr io::FileFormat kOther{"3dgh.other", 1, 1, "another test file"};
constexpr io::FileFormat kFuture{"3dgh.test", 9, 1, "the test file of a newer build"};

void WriteRaw(const fs::path& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary);
  out << bytes;
}

TEST(Manifest, RoundTripKeepsDoublesExactly) {
  test::TempDir dir;
  Json m = io::MakeManifest(kTest);
  m["value"] = 0.1 + 0.2;
  m["tiny"] = 1.0e-300;
  WriteJsonAtomic(dir / "m.json", m);
  const Json back = io::ReadManifest(dir / "m.json", kTest);
  EXPECT_EQ(back["value"].get<double>(), 0.1 + 0.2);
  EXPECT_EQ(back["tiny"].get<double>(), 1.0e-300);
  // No temporary files are left behind.
  int files = 0;
  for (auto& e : fs::directory_iterator(dir.path())) files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Manifest, RejectsCorruptWrongFormatAndWrongVersion) {
  test::TempDir dir;
  WriteRaw(dir / "corrupt.json", "{\"format\": \"3dgh.test\", \"version\": ");
  WriteJsonAtomic(dir / "other.json", io::MakeManifest(kOther));
  WriteJsonAtomic(dir / "future.json", io::MakeManifest(kFuture));
  WriteRaw(dir / "noversion.json", "{\"format\": \"3dgh.test\"}");
  WriteRaw(dir / "overflow.json", "{\"format\": \"3dgh.test\", \"version\": 1e999}");
  for (const char* name : {"corrupt.json", "other.json", "future.json", "noversion.json",
                           "overflow.json", "missing.json"}) {
    try {
      io::ReadManifest(dir / name, kTest);
      ADD_FAILURE() << name << " accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

TEST(Formats, EveryRegisteredFormatIsNamedOnceWithASaneVersionRange) {
  std::set<std::string> names;
  for (const io::FileFormat& f : io::kAllFormats) {
    EXPECT_TRUE(names.insert(f.name).second) << f.name << " registered twice";
    EXPECT_EQ(std::string(f.name).rfind("3dgh.", 0), 0u) << f.name;
    EXPECT_GE(f.oldest_read, 1) << f.name;
    EXPECT_LE(f.oldest_read, f.version) << f.name;
    EXPECT_GT(std::string(f.what).size(), 5u) << f.name;
  }
  EXPECT_GE(names.size(), 9u);
}

}  // namespace
}  // namespace gh
