#include "http_error.h"

#include <fstream>
#include <sstream>

namespace vecset::serve {

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

int status_of(ErrorCode code) {
  switch (code) {
    case ErrorCode::kUsage:
      return 400;
    case ErrorCode::kNotFound:
      return 404;
    case ErrorCode::kCorrupt:
    case ErrorCode::kShape:
    case ErrorCode::kInvalidInput:
      return 422;
    case ErrorCode::kUnsupported:
      return 501;
    case ErrorCode::kCancelled:
      return 409;
    default:
      return 500;
  }
}

}  // namespace vecset::serve
