// One field of a JSON config read into a typed member, for the config readers of model folders.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "core/error.h"

namespace vecset {

// Reads j[key] into `out` when the key is present and not null (else `out` keeps its default);
// kCorrupt naming `what` and the key when the value has another type.
template <typename T>
void read_field(const nlohmann::json& j, const char* key, T& out, const std::string& what) {
  if (!j.contains(key) || j[key].is_null()) return;
  try {
    j.at(key).get_to(out);
  } catch (const nlohmann::json::exception&) {
    fail(ErrorCode::kCorrupt, what, ": field '", key, "' has the wrong type (", j[key].dump(), ")");
  }
}

}  // namespace vecset
