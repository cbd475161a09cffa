#include "io/formats.h"

#include "base/error.h"

namespace gh::io {

Json MakeManifest(const FileFormat& format) {
  Json json = Json::object();
  json["format"] = format.name;
  json["version"] = format.version;
  return json;
}

void CheckManifest(const Json& json, const FileFormat& format, const std::string& source) {
  const std::string expected = format.name;
  if (!json.is_object()) throw InputError(source, "manifest is not a JSON object");
  if (!json.contains("format") || !json["format"].is_string()) {
    throw InputError(source, "manifest has no 'format' string (expected '" + expected + "')");
  }
  if (json["format"].get<std::string>() != expected) {
    throw InputError(source, "manifest format is '" + json["format"].get<std::string>() +
                                 "', expected '" + expected + "'");
  }
  if (!json.contains("version") || !json["version"].is_number_integer()) {
    throw InputError(source, "manifest has no integer 'version'");
  }
  const int version = json["version"].get<int>();
  if (version < format.oldest_read || version > format.version) {
    throw InputError(source, "manifest version " + std::to_string(version) +
                                 " is not supported (this build reads " +
                                 std::to_string(format.oldest_read) + " to " +
                                 std::to_string(format.version) + ")");
  }
}

Json ReadManifest(const fs::path& path, const FileFormat& format) {
  Json json = ReadJson(path);
  CheckManifest(json, format, path.string());
  return json;
}

}  // namespace gh::io
