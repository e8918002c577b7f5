// Checks of the errors the library throws (vecset::Error: a code and a message naming the field).
#pragma once

#include <gtest/gtest.h>

#include <functional>
#include <string>

#include "core/error.h"

namespace vecset::testing {

// The code of the vecset::Error that f throws; kRuntime when it throws none (callers expect
// another code).
inline ErrorCode code_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.code();
  }
  return ErrorCode::kRuntime;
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
