#include "base/config.h"

#include <cstring>
#include <sstream>

#include "base/error.h"

namespace gh {

namespace {
std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

Json ParseIniValue(const std::string& raw) {
  std::string v = Trim(raw);
  if (v.size() >= 2 &&
      ((v.front() == '"' && v.back() == '"') || (v.front() == '\'' && v.back() == '\''))) {
    return v.substr(1, v.size() - 2);
  }
  if (v == "true" || v == "false") return v == "true";
  try {
    size_t pos = 0;
    const long long i = std::stoll(v, &pos);
    if (pos == v.size()) return i;
  } catch (...) {
  }
  try {
    size_t pos = 0;
    const double d = std::stod(v, &pos);
    if (pos == v.size()) return d;
  } catch (...) {
  }
  return v;
}
}  // namespace

Json ReadConfigFile(const fs::path& path) {
  const std::string text = ReadText(path);
  const auto first = text.find_first_not_of(" \t\r\n");
  // A JSON array or scalar would otherwise pass as INI (a '[...]' line reads as a section).
  if (first != std::string::npos && text[first] == '[') {
    const Json parsed = Json::parse(text, nullptr, false);
    if (!parsed.is_discarded()) {
      throw InputError(path.string(), std::string("config must be a JSON object, got a JSON ") +
                                          parsed.type_name());
    }
  }
  if (first != std::string::npos && text[first] == '{') {
    Json json = ReadJson(path);
    if (!json.is_object()) throw InputError(path.string(), "config must be a JSON object");
    return json;
  }
  Json json = Json::object();
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    std::string t = Trim(line);
    if (t.empty() || t[0] == '#' || t[0] == ';') continue;
    if (t.front() == '[' && t.back() == ']') continue;  // sections are ignored
    const auto eq = t.find('=');
    if (eq == std::string::npos) {
      throw InputError(path.string(), "line " + std::to_string(line_no) +
                                          ": expected 'key = value', got '" + t + "'");
    }
    std::string key = Trim(t.substr(0, eq));
    for (char& c : key) {
      if (c == '-') c = '_';
    }
    if (key.empty())
      throw InputError(path.string(), "line " + std::to_string(line_no) + ": empty key");
    json[key] = ParseIniValue(t.substr(eq + 1));
  }
  return json;
}

std::string FindConfigArg(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--config") == 0 && i + 1 < argc) return argv[i + 1];
    if (std::strncmp(argv[i], "--config=", 9) == 0) return argv[i] + 9;
  }
  return "";
}

void MergeConfig(Json& options_json, const Json& config, const std::string& source) {
  for (auto it = config.begin(); it != config.end(); ++it) {
    std::string key = it.key();
    for (char& c : key) {
      if (c == '-') c = '_';
    }
    if (key == "config") continue;
    if (!options_json.contains(key)) {
      throw InputError(source, "unknown option '" + key + "'");
    }
    Json& slot = options_json[key];
    const Json& value = it.value();
    const bool ok =
        (slot.is_number() && value.is_number()) || (slot.is_boolean() && value.is_boolean()) ||
        (slot.is_string() && value.is_string()) || (slot.is_array() && value.is_array()) ||
        slot.is_null() || (slot.is_string() && value.is_number());
    if (!ok) {
      throw InputError(source, "option '" + key + "' has the wrong type (expected " +
                                   std::string(slot.type_name()) + ", got " + value.type_name() +
                                   ")");
    }
    if (slot.is_number_integer() && value.is_number_float()) {
      const double d = value.get<double>();
      if (d != static_cast<double>(static_cast<long long>(d))) {
        throw InputError(source, "option '" + key + "' must be an integer");
      }
      slot = static_cast<long long>(d);
    } else if (slot.is_string() && value.is_number()) {
      slot = value.dump();  // e.g. "seeds = 5" in INI
    } else {
      slot = value;
    }
  }
}

}  // namespace gh
