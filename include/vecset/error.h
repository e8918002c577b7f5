// vecset's one error type. The library throws vecset::Error; programs turn it into a message and an
// exit code (the CLI: the code's value; the HTTP server: a 4xx or 5xx status) in one place each.
// The codes are stable and listed in docs/cli.md.
#pragma once

#include <stdexcept>
#include <string>

#include <vecset/export.h>

namespace vecset {

enum class ErrorCode : int {
  kRuntime = 1,       // anything else
  kUsage = 2,         // bad command-line or API argument
  kNotFound = 3,      // missing file, folder or key
  kCorrupt = 4,       // unreadable or inconsistent file
  kShape = 5,         // wrong tensor shape / size mismatch
  kInvalidInput = 6,  // input that is well-formed but unusable (NaN, empty mask, ...)
  kUnsupported = 7,   // valid request this build cannot serve (no CUDA, ...)
  kCancelled = 8,     // the caller's cancel flag was set; nothing was written
};

// A short lower-case name ("usage error", "cancelled", ...).
inline const char* error_code_name(ErrorCode code) {
  switch (code) {
    case ErrorCode::kRuntime:
      return "runtime error";
    case ErrorCode::kUsage:
      return "usage error";
    case ErrorCode::kNotFound:
      return "not found";
    case ErrorCode::kCorrupt:
      return "corrupt input";
    case ErrorCode::kShape:
      return "shape mismatch";
    case ErrorCode::kInvalidInput:
      return "invalid input";
    case ErrorCode::kUnsupported:
      return "unsupported";
    case ErrorCode::kCancelled:
      return "cancelled";
  }
  return "error";
}

class VECSET_API Error : public std::runtime_error {
 public:
  Error(ErrorCode code, const std::string& message) : std::runtime_error(message), code_(code) {}
  ErrorCode code() const { return code_; }
  int exit_code() const { return static_cast<int>(code_); }

 private:
  ErrorCode code_;
};

}  // namespace vecset
