#pragma once
// Helpers shared by the tests: fresh temporary folders, running tools.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "base/config.h"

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

// A small tmpfs mounted on a fresh folder, to run writers against a full (or read-only) disk.
// Mounting needs root (CAP_SYS_ADMIN); when it fails, mounted() is false and why() says so, for
// GTEST_SKIP().
class SmallTmpfs {
 public:
  explicit SmallTmpfs(int size_kb, bool read_only = false);
  ~SmallTmpfs();
  bool mounted() const { return mounted_; }
  const std::string& why() const { return why_; }
  const std::filesystem::path& path() const { return dir_.path(); }
  std::filesystem::path operator/(const std::string& name) const { return dir_.path() / name; }

 private:
  TempDir dir_;
  bool mounted_ = false;
  std::string why_;
};

// Files in `dir` (recursively) whose names mark them as temporaries (".tmp").
int CountTempFiles(const std::filesystem::path& dir);

// Runs a shell command, returns its exit status; stdout+stderr go to *output when given.
int RunCommand(const std::string& command, std::string* output = nullptr);

// The prefix of a command line that runs it under strace, killed (SIGKILL) at its n-th rename
// (rename, renameat, renameat2; any thread or child). Empty when strace is not installed.
std::string KilledAtRename(int n);

// Every regular file under `dir`, by relative path, with its bytes.
std::map<std::string, std::string> FolderFiles(const std::filesystem::path& dir);

// The kill test of a stage (issue 22): runs `command` (which writes into the folder `out`) once
// unbroken, then, for n = 1, 2, ... until a run is not killed: from an empty `out`, killed at its
// n-th rename, then rerun. Each rerun must exit 0 and give the unbroken run's files (temporaries
// aside), byte for byte but for those whose names contain one of `varying` (run records hold
// times), which need only exist; with `temporaries_removed` no temporary may be left. Returns the
// number of kills (0 when strace is missing: callers skip).
int ExpectRerunAfterEveryKillIsWhole(const std::string& command, const std::filesystem::path& out,
                                     const std::vector<std::string>& varying = {".run.json"},
                                     bool temporaries_removed = true);

// A PNG file's bytes with the width and height of its IHDR chunk replaced (and its CRC fixed).
std::string PatchPngSize(std::string png, uint32_t width, uint32_t height);

// An options struct (base/options.h) with its defaults but for the fields that `json`, a JSON
// object as in a config file, names: merged as the tools merge a config file (MergeConfig: an
// unknown name or a wrong type is an InputError).
template <typename Options>
Options OptionsWith(const std::string& json) {
  nlohmann::json merged = Options{};
  MergeConfig(merged, nlohmann::json::parse(json), "OptionsWith");
  return merged.get<Options>();
}

}  // namespace gh::test
