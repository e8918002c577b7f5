// One field of a JSON config read into a typed member, for the config readers of model folders.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <string>
#include <type_traits>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.h"

namespace vecset {

namespace detail {

// A JSON number as T, refused (kCorrupt naming `what` and `key`) when it is not a number or does
// not fit T: nlohmann's own conversion of 1e30 to an integer, or of 1e300 to a float, is a plain
// cast, which is undefined behaviour.
template <typename T>
T json_number(const nlohmann::json& v, const std::string& key, const std::string& what) {
  static_assert(std::is_arithmetic_v<T> && !std::is_same_v<T, bool>);
  if (!v.is_number())
    fail(ErrorCode::kCorrupt, what, ": field '", key, "' has the wrong type (", v.dump(),
         "; expected a number)");
  if constexpr (std::is_integral_v<T>) {
    using L = std::numeric_limits<T>;
    if (v.is_number_unsigned()) {
      const uint64_t u = v.get<uint64_t>();
      if (u <= static_cast<uint64_t>(L::max())) return static_cast<T>(u);
    } else if (v.is_number_integer()) {
      const int64_t i = v.get<int64_t>();
      if (i >= static_cast<int64_t>(L::min()) &&
          (i < 0 || static_cast<uint64_t>(i) <= static_cast<uint64_t>(L::max())))
        return static_cast<T>(i);
    } else {
      // 224.0 is read as 224; 2.5, 1e30 and the like are refused.
      const double d = v.get<double>();
      const double top = std::ldexp(1.0, L::digits);  // 2^31 for int: the first that does not fit
      if (std::floor(d) == d && d < top && d >= (L::is_signed ? -top : 0.0))
        return static_cast<T>(d);
    }
    fail(ErrorCode::kCorrupt, what, ": field '", key, "' is ", v.dump(),
         "; expected an integer from ", +L::min(), " to ", +L::max());
  } else {
    const double d = v.get<double>();
    if (!std::isfinite(d) || std::fabs(d) > static_cast<double>(std::numeric_limits<T>::max()))
      fail(ErrorCode::kCorrupt, what, ": field '", key, "' is ", v.dump(),
           "; expected a finite number");
    return static_cast<T>(d);
  }
}

}  // namespace detail

// Reads j[key] into `out` when the key is present and not null (else `out` keeps its default);
// kCorrupt naming `what` and the key when the value has another type or a number does not fit.
template <typename T>
void read_field(const nlohmann::json& j, const char* key, T& out, const std::string& what) {
  if (!j.contains(key) || j[key].is_null()) return;
  const nlohmann::json& v = j.at(key);
  if constexpr (std::is_arithmetic_v<T> && !std::is_same_v<T, bool>) {
    out = detail::json_number<T>(v, key, what);
  } else if constexpr (std::is_same_v<T, std::vector<float>> ||
                       std::is_same_v<T, std::vector<double>>) {
    if (!v.is_array())
      fail(ErrorCode::kCorrupt, what, ": field '", key, "' has the wrong type (", v.dump(),
           "; expected an array of numbers)");
    T values;
    for (const auto& e : v)
      values.push_back(detail::json_number<typename T::value_type>(e, key, what));
    out = std::move(values);
  } else {
    try {
      v.get_to(out);
    } catch (const nlohmann::json::exception&) {
      fail(ErrorCode::kCorrupt, what, ": field '", key, "' has the wrong type (", v.dump(), ")");
    }
  }
}

}  // namespace vecset
