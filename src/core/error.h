// Errors inside the library: vecset::Error and its codes (public: <vecset/error.h>) and the helpers
// that build and throw them.
#pragma once

#include <sstream>
#include <string>
#include <utility>

#include <vecset/error.h>

namespace vecset {

// Concatenates its arguments with operator<< into a string.
template <typename... Args>
std::string str(Args&&... args) {
  std::ostringstream os;
  (os << ... << std::forward<Args>(args));
  return os.str();
}

template <typename... Args>
[[noreturn]] void fail(ErrorCode code, Args&&... args) {
  throw Error(code, str(std::forward<Args>(args)...));
}

}  // namespace vecset

// Throws vecset::Error(code, message...) when cond is false.
#define VECSET_CHECK(cond, code, ...)               \
  do {                                              \
    if (!(cond)) ::vecset::fail(code, __VA_ARGS__); \
  } while (0)
