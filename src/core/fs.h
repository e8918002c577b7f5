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
std::string read_text(const std::string& path, const std::string& what);
std::vector<uint8_t> read_bytes(const std::string& path, const std::string& what);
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

}  // namespace vecset::fs
