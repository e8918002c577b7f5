#include "core/fs.h"

#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "core/error.h"

namespace vecset::fs {
namespace stdfs = std::filesystem;

// The error_code forms: a path the system cannot even look up (too long, a component that is a
// file, no permission) counts as absent instead of throwing std::filesystem::filesystem_error.
bool exists(const std::string& path) {
  std::error_code ec;
  return stdfs::exists(path, ec);
}
bool is_dir(const std::string& path) {
  std::error_code ec;
  return stdfs::is_directory(path, ec);
}

void require_file(const std::string& path, const std::string& what) {
  if (!exists(path)) fail(ErrorCode::kNotFound, what, ": file not found: ", path);
  if (is_dir(path))
    fail(ErrorCode::kNotFound, what, ": expected a file but found a folder: ", path);
}

void require_dir(const std::string& path, const std::string& what) {
  if (!exists(path)) fail(ErrorCode::kNotFound, what, ": folder not found: ", path);
  if (!is_dir(path))
    fail(ErrorCode::kNotFound, what, ": expected a folder but found a file: ", path);
}

std::vector<uint8_t> read_bytes(const std::string& path, const std::string& what) {
  require_file(path, what);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(ErrorCode::kNotFound, what, ": cannot open ", path, ": ", std::strerror(errno));
  std::vector<uint8_t> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return data;
}

std::string read_text(const std::string& path, const std::string& what) {
  auto bytes = read_bytes(path, what);
  return std::string(bytes.begin(), bytes.end());
}

nlohmann::json read_json(const std::string& path, const std::string& what) {
  const std::string text = read_text(path, what);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, what, ": not valid JSON: ", path, " (", e.what(), ")");
  }
}

std::string join(const std::string& a, const std::string& b) {
  return (stdfs::path(a) / b).string();
}

std::string extension_lower(const std::string& path) {
  std::string ext = stdfs::path(path).extension().string();
  for (auto& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

void make_dirs(const std::string& path) {
  std::error_code ec;
  stdfs::create_directories(path, ec);
  if (ec) fail(ErrorCode::kRuntime, "cannot create folder ", path, ": ", ec.message());
}

void write_atomic(const std::string& path, const std::function<void(const std::string&)>& writer) {
  static std::atomic<int> counter{0};
  const stdfs::path target(path);
  std::error_code exists_ec;
  if (target.has_parent_path() && !stdfs::exists(target.parent_path(), exists_ec))
    make_dirs(target.parent_path().string());
  const std::string tmp =
      path + ".tmp-" + std::to_string(::getpid()) + "-" + std::to_string(counter++);
  try {
    writer(tmp);
  } catch (...) {
    std::error_code ec;
    stdfs::remove(tmp, ec);
    throw;
  }
  std::error_code ec;
  stdfs::rename(tmp, path, ec);
  if (ec) {
    stdfs::remove(tmp, ec);
    fail(ErrorCode::kRuntime, "cannot write ", path, ": ", ec.message());
  }
}

void write_bytes_atomic(const std::string& path, const void* data, size_t size) {
  write_atomic(path, [&](const std::string& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f)
      fail(ErrorCode::kRuntime, "cannot write ", path, ": ", std::strerror(errno),
           " (creating its temporary ", tmp, ")");
    // A full disk or a file-size limit shows at fwrite, fflush or fclose: each is checked, and
    // the error is the first one's.
    int err = 0;
    errno = 0;
    if (size && std::fwrite(data, 1, size, f) != size) err = errno ? errno : EIO;
    if (std::fflush(f) != 0 && !err) err = errno ? errno : EIO;
    if (std::fclose(f) != 0 && !err) err = errno ? errno : EIO;
    if (err)
      fail(ErrorCode::kRuntime, "cannot write ", path, " (", size, " bytes): ", std::strerror(err));
  });
}

void write_text_atomic(const std::string& path, const std::string& text) {
  write_bytes_atomic(path, text.data(), text.size());
}

void write_json_atomic(const std::string& path, const nlohmann::json& j) {
  write_text_atomic(path, j.dump(2) + "\n");
}

void check_not_input(const std::string& output, const std::vector<std::string>& inputs) {
  std::error_code ec;
  for (const auto& in : inputs) {
    if (in.empty() || !stdfs::exists(in) || !stdfs::exists(output)) continue;
    if (stdfs::equivalent(output, in, ec))
      fail(ErrorCode::kUsage, "output ", output, " is one of the inputs; refusing to overwrite it");
  }
}

}  // namespace vecset::fs
