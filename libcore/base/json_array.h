#pragma once
// JSON lists of records (the manifests' entry lists).
#include <nlohmann/json.hpp>

namespace gh {

// The JSON array of to_json(item) for every item of `items`, in order.
template <typename Items, typename ToJson>
nlohmann::json JsonArrayOf(const Items& items, ToJson&& to_json) {
  nlohmann::json list = nlohmann::json::array();
  for (const auto& item : items) list.push_back(to_json(item));
  return list;
}

}  // namespace gh
