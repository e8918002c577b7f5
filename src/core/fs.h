// File helpers: reading with clear errors, and writing atomically (temporary name, then rename),
// so that a failed run never leaves a half-written output and never touches its inputs.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vecset::fs {

bool exists(const std::string& path);
bool is_dir(const std::string& path);
// Throws kNotFound naming `what` (e.g. "--mesh") when the file is absent or a folder.
void require_file(const std::string& path, const std::string& what);
void require_dir(const std::string& path, const std::string& what);
// The most a file that another file refers to may hold (an OBJ's material library or texture, a
// glTF's buffer or image): checked with stat before it is read.
constexpr int64_t kMaxReferencedFileBytes = 256ll << 20;

// A regular file, whole: a FIFO, a device, a socket or a folder is refused before it is opened
// (kInvalidInput; a folder kNotFound), and so is a file over `max_bytes` when it is >= 0. Reads
// the size stat gives, not to the end of whatever it is.
std::string read_text(const std::string& path, const std::string& what, int64_t max_bytes = -1);
std::vector<uint8_t> read_bytes(const std::string& path, const std::string& what,
                                int64_t max_bytes = -1);
// A file that the file in folder `dir` names as `reference` (an OBJ's mtllib, a glTF URI): the
// path to read, from `dir` only. Empty, with the reason in `why`, when the reference is absolute,
// empty, or has '..' that leaves `dir`.
std::string resolve_reference(const std::string& dir, const std::string& reference,
                              std::string* why);
nlohmann::json read_json(const std::string& path, const std::string& what);
std::string join(const std::string& a, const std::string& b);
std::string extension_lower(const std::string& path);  // ".glb"
void make_dirs(const std::string& path);

// Writes via `writer(tmp_path)` to a temporary file beside `path`, then renames it over `path`.
// The temporary file is removed when the writer throws.
void write_atomic(const std::string& path, const std::function<void(const std::string&)>& writer);
void write_text_atomic(const std::string& path, const std::string& text);
void write_bytes_atomic(const std::string& path, const void* data, size_t size);
void write_json_atomic(const std::string& path, const nlohmann::json& j);

// Refuses an output path that names one of the inputs (inputs are never overwritten).
void check_not_input(const std::string& output, const std::vector<std::string>& inputs);

// A word for a POSIX shell: as it is when it is plain (letters, digits, _./-=:+,), else in single
// quotes with each ' written '\''. The one quoting of every command vecset prints or runs.
std::string shell_quote(const std::string& word);

}  // namespace vecset::fs
