// Errors: the library throws vecset::Error; the CLI and HTTP edges turn it into a message and an
// exit code (one place each). Codes are stable and documented in docs/cli.md.
#pragma once

#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>

namespace vecset {

enum class ErrorCode : int {
  kRuntime = 1,      // anything else
  kUsage = 2,        // bad command-line or API argument
  kNotFound = 3,     // missing file, folder or key
  kCorrupt = 4,      // unreadable or inconsistent file
  kShape = 5,        // wrong tensor shape / size mismatch
  kInvalidInput = 6, // input that is well-formed but unusable (NaN, empty mask, ...)
  kUnsupported = 7,  // valid request this build cannot serve (no CUDA, ...)
};

const char* error_code_name(ErrorCode code);

class Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }
  int exit_code() const { return static_cast<int>(code_); }

 private:
  ErrorCode code_;
};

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
#define VECSET_CHECK(cond, code, ...)            \
  do {                                           \
    if (!(cond)) ::vecset::fail(code, __VA_ARGS__); \
  } while (0)
