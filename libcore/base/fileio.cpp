#include "base/fileio.h"

#include <unistd.h>

#include <fstream>
#include <random>
#include <sstream>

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
}  // namespace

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
  WriteAtomic(path, [&](const fs::path& temp) {
    std::ofstream out(temp, std::ios::binary);
    if (!out) throw Error("cannot write " + temp.string());
    out.write(text.data(), static_cast<std::streamsize>(text.size()));
    out.close();
    if (!out) throw Error("write failed for " + temp.string());
  });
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

Json MakeManifest(const std::string& format, int version) {
  Json json = Json::object();
  json["format"] = format;
  json["version"] = version;
  return json;
}

Json ReadManifest(const fs::path& path, const std::string& format, int min_version,
                  int max_version) {
  Json json = ReadJson(path);
  if (!json.is_object()) throw InputError(path.string(), "manifest is not a JSON object");
  if (!json.contains("format") || !json["format"].is_string()) {
    throw InputError(path.string(), "manifest has no 'format' string (expected '" + format + "')");
  }
  if (json["format"].get<std::string>() != format) {
    throw InputError(path.string(), "manifest format is '" + json["format"].get<std::string>() +
                                        "', expected '" + format + "'");
  }
  if (!json.contains("version") || !json["version"].is_number_integer()) {
    throw InputError(path.string(), "manifest has no integer 'version'");
  }
  const int version = json["version"].get<int>();
  if (version < min_version || version > max_version) {
    throw InputError(path.string(), "manifest version " + std::to_string(version) +
                                        " is not supported (this build reads " +
                                        std::to_string(min_version) + " to " +
                                        std::to_string(max_version) + ")");
  }
  return json;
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
