#pragma once
// Helpers shared by the tests: fresh temporary folders, running tools.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

namespace gh::test {

// A fresh, empty folder under the system temp dir named after the running test; removed at exit
// of the fixture unless GH_KEEP_TEST_DIRS is set.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& name) const { return path_ / name; }

 private:
  std::filesystem::path path_;
};

// Runs a shell command, returns its exit status; stdout+stderr go to *output when given.
int RunCommand(const std::string& command, std::string* output = nullptr);

}  // namespace gh::test
