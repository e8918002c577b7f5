#include "assets.h"

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "http_error.h"
#include "sha256.h"

namespace vecset::serve {
namespace sfs = std::filesystem;

namespace {

bool starts_with(const std::string& s, std::string_view prefix) {
  return s.size() >= prefix.size() && std::equal(prefix.begin(), prefix.end(), s.begin());
}

// The format of an upload from its first bytes; OBJ (text) from a vertex or face line in its
// first 64 KiB. Empty when we do not read it.
std::string sniff_format(const std::string& b) {
  if (starts_with(b, "glTF")) return "glb";
  if (starts_with(b, "ply\n") || starts_with(b, "ply\r\n")) return "ply";
  if (starts_with(b, "\x89PNG\r\n\x1a\n")) return "png";
  if (starts_with(b, "\xff\xd8\xff")) return "jpg";
  const std::string head = b.substr(0, 65536);
  if (head.find('\0') != std::string::npos) return "";
  std::istringstream in(head);
  std::string line;
  while (std::getline(in, line)) {
    if (starts_with(line, "v ") || starts_with(line, "f ") || starts_with(line, "vn ") ||
        starts_with(line, "vt ") || starts_with(line, "o ") || starts_with(line, "g ") ||
        starts_with(line, "mtllib "))
      return "obj";
  }
  return "";
}

}  // namespace

AssetStore::AssetStore(std::string folder) : folder_(std::move(folder)) {
  sfs::create_directories(folder_);
}

bool AssetStore::valid_id(const std::string& id) {
  return id.size() == 64 && std::all_of(id.begin(), id.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

std::pair<nlohmann::json, bool> AssetStore::add(const std::string& bytes,
                                                const std::string& filename) {
  const std::string what = filename.empty() ? std::string("file") : "file '" + filename + "'";
  if (bytes.empty()) throw HttpError(400, ErrorCode::kUsage, "the " + what + " is empty");
  const std::string format = sniff_format(bytes);
  if (format.empty())
    throw HttpError(415, ErrorCode::kUsage,
                    "the " + what +
                        " is not a mesh or image vecset reads: expected GLB, OBJ or PLY, PNG or "
                        "JPEG");
  const std::string id = sha256_hex(bytes);
  const std::string info_path = folder_ + "/" + id + ".json";
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (sfs::exists(info_path)) return {nlohmann::json::parse(read_file(info_path)), false};
  }
  // Written under a name of its own first (one per upload: two uploads of the same bytes may run
  // at once), so that a refused file never becomes an asset.
  static std::atomic<uint64_t> uploads{0};
  const std::string staged =
      folder_ + "/incoming-" + id + "-" + std::to_string(uploads++) + "." + format;
  save_text(staged, bytes);  // bytes, not only text: written whole or not at all
  nlohmann::json info = {{"id", id},
                         {"format", format},
                         {"bytes", bytes.size()},
                         {"filename", filename.substr(0, 200)}};
  try {
    if (format == "png" || format == "jpg") {
      const ImageBuffer img = load_image(staged, what);
      info["kind"] = "image";
      info["width"] = img.width;
      info["height"] = img.height;
      info["channels"] = img.channels;
    } else {
      const MeshBuffer m = load_mesh(staged, what);
      if (m.empty()) throw Error(ErrorCode::kInvalidInput, "the " + what + " has no triangles");
      info["kind"] = "mesh";
      info["vertices"] = m.vertex_count();
      info["triangles"] = m.triangle_count();
      info["colors"] = !m.colors.empty();
      info["textured"] = !m.texture.empty();
    }
  } catch (const Error& e) {
    std::error_code ec;
    sfs::remove(staged, ec);
    throw HttpError(422, e.code() == ErrorCode::kRuntime ? ErrorCode::kCorrupt : e.code(),
                    e.what());
  }
  std::lock_guard<std::mutex> lock(mutex_);
  sfs::rename(staged, folder_ + "/" + id + "." + format);
  save_text(info_path, info.dump(2) + "\n");
  return {info, true};
}

nlohmann::json AssetStore::info(const std::string& id, const std::string& field) const {
  if (!valid_id(id))
    throw Error(ErrorCode::kUsage, field + ": '" + id.substr(0, 80) +
                                       "' is not an asset id (64 lower-case hex digits)");
  const std::string p = folder_ + "/" + id + ".json";
  std::lock_guard<std::mutex> lock(mutex_);
  if (!sfs::exists(p)) throw Error(ErrorCode::kNotFound, field + ": no asset " + id);
  try {
    return nlohmann::json::parse(read_file(p));
  } catch (const nlohmann::json::exception&) {
    throw Error(ErrorCode::kCorrupt, field + ": the record of asset " + id + " is unreadable");
  }
}

nlohmann::json AssetStore::require(const std::string& id, const std::string& kind,
                                   const std::string& field) const {
  auto i = info(id, field);
  if (i.value("kind", "") != kind)
    throw Error(ErrorCode::kUsage,
                field + ": asset " + id + " is a " + i.value("kind", "?") + ", expected a " + kind);
  return i;
}

std::string AssetStore::path(const std::string& id, const std::string& field) const {
  const auto i = info(id, field);
  return folder_ + "/" + id + "." + i.value("format", "bin");
}

std::shared_ptr<const MeshBuffer> AssetStore::mesh(const std::string& id,
                                                   const std::string& field) {
  require(id, "mesh", field);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = cache_.find(id);
    if (it != cache_.end()) return it->second;
  }
  auto m = std::make_shared<const MeshBuffer>(load_mesh(path(id, field), field));
  std::lock_guard<std::mutex> lock(mutex_);
  if (cache_.emplace(id, m).second) cache_order_.push_back(id);
  if (cache_order_.size() > 4) {
    cache_.erase(cache_order_.front());
    cache_order_.erase(cache_order_.begin());
  }
  return m;
}

}  // namespace vecset::serve
