#pragma once
#include "base/error.h"

namespace gh {

template <typename T>
T JsonGet(const Json& json, const std::string& key, const fs::path& source) {
  if (!json.is_object() || !json.contains(key)) {
    throw InputError(source.string(), "missing field '" + key + "'");
  }
  try {
    return json.at(key).get<T>();
  } catch (const std::exception& e) {
    throw InputError(source.string(), "field '" + key + "' has the wrong type (" + e.what() + ")");
  }
}

}  // namespace gh
