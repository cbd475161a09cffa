#include "base/fileio.h"

#include <fcntl.h>
#include <signal.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <random>
#include <regex>
#include <sstream>
#include <vector>

#include "base/error.h"

namespace gh {

namespace {
// A temporary name in the same folder (rename is atomic only within one file system).
fs::path TempPathFor(const fs::path& path) {
  static thread_local std::mt19937_64 rng(std::random_device{}() ^ static_cast<uint64_t>(getpid()));
  fs::path temp = path;
  temp += ".tmp" + std::to_string(getpid()) + "_" + std::to_string(rng() % 1000000000ULL);
  return temp;
}

const std::regex& TempPattern() {
  static const std::regex pattern(R"(.*\.tmp(\d+)_\d+.*)");
  return pattern;
}

// strerror in lower case: "cannot write x: no space left on device".
std::string ErrnoText(int err) {
  std::string text = std::strerror(err);
  if (!text.empty()) text[0] = static_cast<char>(std::tolower(static_cast<unsigned char>(text[0])));
  return text;
}

// Writes all of `bytes` to a new file `temp`; throws an Error naming `final_path` on any failure.
void WriteFileChecked(const fs::path& temp, const fs::path& final_path, const std::string& bytes) {
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw Error("cannot write " + final_path.string() + ": " + ErrnoText(errno));
  size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      const int err = n < 0 ? errno : ENOSPC;  // a zero-byte write means no room
      ::close(fd);
      throw Error("cannot write " + final_path.string() + ": " + ErrnoText(err));
    }
    done += static_cast<size_t>(n);
  }
  // Network and quota file systems may report a failed write only at close.
  if (::close(fd) != 0)
    throw Error("cannot write " + final_path.string() + ": " + ErrnoText(errno));
}
}  // namespace

void WriteBytesAtomic(const fs::path& path, const std::string& bytes) {
  WriteAtomic(path, [&](const fs::path& temp) { WriteFileChecked(temp, path, bytes); });
}

bool IsTempName(const fs::path& path) {
  return std::regex_match(path.filename().string(), TempPattern());
}

int RemoveStaleTemps(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) return 0;
  int removed = 0;
  for (const auto& entry : fs::directory_iterator(dir, ec)) {
    std::smatch match;
    const std::string name = entry.path().filename().string();
    if (!std::regex_match(name, match, TempPattern()) || !entry.is_regular_file(ec)) continue;
    long long pid = 0;
    try {
      pid = std::stoll(match[1].str());
    } catch (const std::exception&) {
      continue;
    }
    // Ours, or a process that still runs (a parallel job writing into the same folder): keep.
    if (pid == getpid() ||
        (pid > 0 && pid < (1LL << 31) && ::kill(static_cast<pid_t>(pid), 0) == 0))
      continue;
    if (fs::remove(entry.path(), ec)) ++removed;
  }
  return removed;
}

std::string FileDigest(const fs::path& path) {
  const std::string bytes = ReadText(path);
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016llx", static_cast<unsigned long long>(h));
  return std::to_string(bytes.size()) + ":" + hex;
}

void RequireWritableDir(const fs::path& folder, const std::string& option) {
  const fs::path dir = folder.empty() ? fs::path(".") : folder;  // the parent of a bare name
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec)) {
    throw OptionError(option, dir.string() + " exists and is not a folder");
  }
  // The folders made for the probe go again: a stage that then refuses its inputs leaves nothing.
  std::vector<fs::path> made;
  for (fs::path p = dir; !p.empty() && !fs::exists(p, ec); p = p.parent_path()) {
    made.push_back(p);
    if (p == p.parent_path()) break;
  }
  auto remove_made = [&] {
    for (const fs::path& p : made) fs::remove(p, ec);  // deepest first; only if still empty
  };
  fs::create_directories(dir, ec);
  if (ec) {
    const std::string why = ec.message();
    remove_made();
    throw OptionError(option, "cannot create folder " + dir.string() + ": " + why);
  }
  const fs::path probe = dir / (".write-probe.tmp" + std::to_string(getpid()) + "_0");
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) {
    const std::string why = ErrnoText(errno);
    remove_made();
    throw OptionError(option, "folder " + dir.string() + " is not writable: " + why);
  }
  ::close(fd);
  fs::remove(probe, ec);
  remove_made();
}

void WriteAtomic(const fs::path& path,
                 const std::function<void(const fs::path& temp_path)>& write_to) {
  if (path.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    if (ec)
      throw Error("cannot create folder " + path.parent_path().string() + ": " + ec.message());
  }
  // Keep the final extension on the temporary name: OpenImageIO picks the format from it.
  fs::path temp = TempPathFor(path);
  temp += path.extension();
  try {
    write_to(temp);
    std::error_code ec;
    fs::rename(temp, path, ec);
    if (ec)
      throw Error("cannot rename " + temp.string() + " to " + path.string() + ": " + ec.message());
  } catch (...) {
    std::error_code ec;
    fs::remove(temp, ec);
    throw;
  }
}

void WriteTextAtomic(const fs::path& path, const std::string& text) {
  WriteBytesAtomic(path, text);
}

std::string ReadText(const fs::path& path) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), "file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path.string(), "is a folder, expected a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(path.string(), "cannot open for reading");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteJsonAtomic(const fs::path& path, const Json& json) {
  // nlohmann prints doubles with the shortest representation that round-trips exactly.
  WriteTextAtomic(path, json.dump(2) + "\n");
}

Json ReadJson(const fs::path& path) {
  const std::string text = ReadText(path);
  try {
    return Json::parse(text);
  } catch (const Json::exception& e) {  // parse errors and out-of-range numbers such as 1e999
    throw InputError(path.string(), std::string("not valid JSON (") + e.what() + ")");
  }
}

void RequireFile(const fs::path& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), what + " does not exist");
  if (!fs::is_regular_file(path, ec)) throw InputError(path.string(), what + " is not a file");
}

void RequireDir(const fs::path& path, const std::string& what) {
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path.string(), what + " does not exist");
  if (!fs::is_directory(path, ec)) throw InputError(path.string(), what + " is not a folder");
}

}  // namespace gh
