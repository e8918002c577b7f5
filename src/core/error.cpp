#include "core/error.h"

namespace vecset {

const char* error_code_name(ErrorCode code) {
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

}  // namespace vecset
