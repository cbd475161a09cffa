#include "test_util.h"

#include <sys/mount.h>
#include <sys/wait.h>

#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <random>

namespace gh::test {

TempDir::TempDir() {
  const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
  std::string name = info ? std::string(info->test_suite_name()) + "." + info->name() : "gh";
  for (char& c : name) {
    if (c == '/') c = '_';
  }
  std::random_device rd;
  path_ = std::filesystem::temp_directory_path() /
          ("gh_" + name + "_" + std::to_string(rd() % 1000000));
  std::filesystem::remove_all(path_);
  std::filesystem::create_directories(path_);
}

TempDir::~TempDir() {
  if (!std::getenv("GH_KEEP_TEST_DIRS")) {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
}

SmallTmpfs::SmallTmpfs(int size_kb, bool read_only) {
  const std::string options = "size=" + std::to_string(size_kb) + "k";
  if (::mount("tmpfs", dir_.path().c_str(), "tmpfs", read_only ? MS_RDONLY : 0, options.c_str()) ==
      0) {
    mounted_ = true;
  } else {
    why_ = std::string("cannot mount a tmpfs to fill (needs root): ") + std::strerror(errno);
  }
}

SmallTmpfs::~SmallTmpfs() {
  if (mounted_) ::umount2(dir_.path().c_str(), MNT_DETACH);
}

int CountTempFiles(const std::filesystem::path& dir) {
  int count = 0;
  std::error_code ec;
  for (auto it = std::filesystem::recursive_directory_iterator(dir, ec);
       it != std::filesystem::recursive_directory_iterator(); it.increment(ec)) {
    if (it->path().filename().string().find(".tmp") != std::string::npos) ++count;
  }
  return count;
}

int RunCommand(const std::string& command, std::string* output) {
  std::string full = command + " 2>&1";
  FILE* pipe = popen(full.c_str(), "r");
  if (!pipe) return -1;
  std::array<char, 4096> buffer;
  std::string text;
  size_t n;
  while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) text.append(buffer.data(), n);
  int status = pclose(pipe);
  if (output) *output = text;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string KilledAtRename(int n) {
  static const bool have_strace = RunCommand("strace -V") == 0;
  if (!have_strace) return "";
  // No --seccomp-bpf: with it, strace 6.1 does not inject the signal.
  return "strace -f -o /dev/null -e trace=rename,renameat,renameat2 -e "
         "inject=rename,renameat,renameat2:signal=KILL:when=" +
         std::to_string(n) + " ";
}

std::map<std::string, std::string> FolderFiles(const std::filesystem::path& dir) {
  std::map<std::string, std::string> files;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(dir)) {
    if (!entry.is_regular_file()) continue;
    std::ifstream in(entry.path(), std::ios::binary);
    files[std::filesystem::relative(entry.path(), dir).string()] =
        std::string(std::istreambuf_iterator<char>(in), {});
  }
  return files;
}

namespace {
// The files of `dir` but temporaries; those whose names contain one of `varying` with no bytes.
std::map<std::string, std::string> Compared(const std::filesystem::path& dir,
                                            const std::vector<std::string>& varying) {
  std::map<std::string, std::string> files = FolderFiles(dir);
  for (auto it = files.begin(); it != files.end();) {
    if (it->first.find(".tmp") != std::string::npos) {
      it = files.erase(it);
      continue;
    }
    for (const std::string& part : varying) {
      if (it->first.find(part) != std::string::npos) it->second.clear();
    }
    ++it;
  }
  return files;
}
}  // namespace

int ExpectRerunAfterEveryKillIsWhole(const std::string& command, const std::filesystem::path& out,
                                     const std::vector<std::string>& varying,
                                     bool temporaries_removed) {
  if (KilledAtRename(1).empty()) return 0;
  std::string log;
  std::filesystem::remove_all(out);
  EXPECT_EQ(RunCommand(command, &log), 0) << log;
  const std::map<std::string, std::string> whole = Compared(out, varying);
  EXPECT_FALSE(whole.empty()) << command;
  int killed = 0;
  for (int n = 1; n < 200; ++n) {
    std::filesystem::remove_all(out);
    if (RunCommand(KilledAtRename(n) + command, &log) == 0) break;
    ++killed;
    const std::string after = " after a kill at rename " + std::to_string(n);
    EXPECT_EQ(RunCommand(command, &log), 0) << "rerun" << after << ": " << log;
    if (temporaries_removed) {
      EXPECT_EQ(CountTempFiles(out), 0) << after;
    }
    const std::map<std::string, std::string> rerun = Compared(out, varying);
    for (const auto& [name, bytes] : whole) {
      const auto it = rerun.find(name);
      EXPECT_TRUE(it != rerun.end() && it->second == bytes)
          << name << (it == rerun.end() ? " missing" : " differs") << after;
    }
    EXPECT_EQ(rerun.size(), whole.size()) << after;
  }
  return killed;
}

std::string PatchPngSize(std::string png, uint32_t width, uint32_t height) {
  auto put = [&](size_t at, uint32_t x) {
    for (int i = 0; i < 4; ++i) png[at + i] = static_cast<char>(x >> (24 - 8 * i));
  };
  put(16, width);
  put(20, height);
  uint32_t crc = 0xffffffffu;
  for (size_t i = 12; i < 29; ++i) {  // chunk type and data
    crc ^= static_cast<uint8_t>(png[i]);
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  put(29, crc ^ 0xffffffffu);
  return png;
}

}  // namespace gh::test
