#include "core/fs.h"

#include <fcntl.h>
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

namespace {

const char* file_kind(mode_t mode) {
  if (S_ISFIFO(mode)) return "a FIFO";
  if (S_ISCHR(mode)) return "a character device";
  if (S_ISBLK(mode)) return "a block device";
  if (S_ISSOCK(mode)) return "a socket";
  if (S_ISDIR(mode)) return "a folder";
  return "not a regular file";
}

void check_regular(const struct stat& st, const std::string& path, const std::string& what,
                   int64_t max_bytes) {
  if (S_ISDIR(st.st_mode))
    fail(ErrorCode::kNotFound, what, ": expected a file but found a folder: ", path);
  if (!S_ISREG(st.st_mode))
    fail(ErrorCode::kInvalidInput, what, ": ", path, " is ", file_kind(st.st_mode),
         "; only regular files are read");
  if (max_bytes >= 0 && st.st_size > max_bytes)
    fail(ErrorCode::kInvalidInput, what, ": ", path, " holds ", st.st_size,
         " bytes, more than the ", max_bytes, " a file referred to by another may hold");
}

}  // namespace

std::vector<uint8_t> read_bytes(const std::string& path, const std::string& what,
                                int64_t max_bytes) {
  // stat before open: opening a FIFO blocks until a writer comes, and opening some devices does
  // something. The opened file is checked again (it may have been replaced in between), and
  // O_NONBLOCK keeps even that open from waiting.
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) {
    if (errno == ENOENT || errno == ENOTDIR || errno == ENAMETOOLONG)
      fail(ErrorCode::kNotFound, what, ": file not found: ", path);
    fail(ErrorCode::kNotFound, what, ": cannot open ", path, ": ", std::strerror(errno));
  }
  check_regular(st, path, what, max_bytes);
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) fail(ErrorCode::kNotFound, what, ": cannot open ", path, ": ", std::strerror(errno));
  struct Closer {
    int fd;
    ~Closer() { ::close(fd); }
  } closer{fd};
  if (::fstat(fd, &st) != 0)
    fail(ErrorCode::kNotFound, what, ": cannot open ", path, ": ", std::strerror(errno));
  check_regular(st, path, what, max_bytes);
  std::vector<uint8_t> data(static_cast<size_t>(st.st_size));
  size_t got = 0;
  while (got < data.size()) {
    const ssize_t n = ::read(fd, data.data() + got, data.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(ErrorCode::kCorrupt, what, ": cannot read ", path, ": ", std::strerror(errno));
    if (n == 0) break;  // shorter than stat said: it shrank meanwhile
    got += static_cast<size_t>(n);
  }
  data.resize(got);
  return data;
}

std::string read_text(const std::string& path, const std::string& what, int64_t max_bytes) {
  auto bytes = read_bytes(path, what, max_bytes);
  return std::string(bytes.begin(), bytes.end());
}

std::string resolve_reference(const std::string& dir, const std::string& reference,
                              std::string* why) {
  std::string ref = reference;
  for (auto& c : ref)
    if (c == '\\') c = '/';  // written on Windows
  if (ref.empty() || ref.find('\0') != std::string::npos) {
    *why = "it is empty";
    return "";
  }
  const stdfs::path p(ref);
  if (p.is_absolute() || p.has_root_name() || (ref.size() > 1 && ref[1] == ':')) {
    *why = "it is an absolute path; only files in the mesh's folder are read";
    return "";
  }
  const stdfs::path norm = p.lexically_normal();
  if (norm.empty() || *norm.begin() == "..") {
    *why = "it leaves the mesh's folder ('..'); only files in the mesh's folder are read";
    return "";
  }
  return (dir.empty() ? norm : stdfs::path(dir) / norm).string();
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
    const std::string why = ec.message();  // before the removal reuses `ec`
    stdfs::remove(tmp, ec);
    fail(ErrorCode::kRuntime, "cannot write ", path, ": ", why);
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

std::string shell_quote(const std::string& word) {
  if (!word.empty() &&
      word.find_first_not_of(
          "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_./-=:+,") ==
          std::string::npos)
    return word;
  std::string out = "'";
  for (char c : word) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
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
