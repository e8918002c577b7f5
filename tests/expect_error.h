// Checks of the errors the library throws (vecset::Error: a code and a message naming the field).
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <optional>
#include <ostream>
#include <string>

#include "core/error.h"

namespace vecset {
// gtest prints codes by name ("corrupt file (4)") instead of their bytes.
inline void PrintTo(ErrorCode code, std::ostream* os) {
  *os << error_code_name(code) << " (" << static_cast<int>(code) << ")";
}
}  // namespace vecset

namespace vecset::testing {

// The code of the vecset::Error that f throws, or no value when it throws none: an expectation of
// any code fails on a call that succeeds (another exception type escapes and fails the test).
inline std::optional<ErrorCode> code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.code();
  }
  return std::nullopt;
}

// f must throw a vecset::Error with `code` whose message contains `needle`.
inline void expect_error(const std::function<void()>& f, ErrorCode code,
                         const std::string& needle) {
  try {
    f();
    ADD_FAILURE() << "no error (expected one naming '" << needle << "')";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), code) << e.what();
    EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
  }
}

}  // namespace vecset::testing
