// An error with the HTTP status it answers with, when the status is not the one its code maps to
// (docs/api.md: usage 400, not found 404, corrupt/shape/invalid input 422, unsupported 501,
// cancelled 409, runtime 500).
#pragma once

#include <string>

#include <vecset/error.h>

namespace vecset::serve {

class HttpError : public Error {
 public:
  HttpError(int status, ErrorCode code, const std::string& message)
      : Error(code, message), status_(status) {}
  int status() const { return status_; }

 private:
  int status_;
};

// The status of an error of the library: its code's.
int status_of(ErrorCode code);

// The whole file as bytes (empty when it cannot be read).
std::string read_file(const std::string& path);

}  // namespace vecset::serve
