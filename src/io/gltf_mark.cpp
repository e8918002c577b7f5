// The toy-world mark of a glTF file (io/mesh_io.h): asset.extras.vecset_toy_world.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/fs.h"
#include "io/glb_format.h"
#include "io/mesh_io.h"

namespace vecset::io {
namespace {

// The JSON of a glTF document: a .gltf whole, a .glb's first chunk; at most this many bytes.
constexpr uint32_t kMaxJsonBytes = 64u << 20;

std::string gltf_json(const std::string& path) {
  const std::string ext = fs::extension_lower(path);
  std::error_code ec;  // a FIFO or a device would block or never end: regular files only
  if ((ext != ".gltf" && ext != ".glb") || !std::filesystem::is_regular_file(path, ec)) return {};
  std::ifstream in(path, std::ios::binary);
  if (!in) return {};
  if (ext == ".gltf") {
    in.seekg(0, std::ios::end);
    const std::streamoff size = in.tellg();
    if (size < 0 || size > static_cast<std::streamoff>(kMaxJsonBytes)) return {};
    in.seekg(0);
    std::string text(static_cast<size_t>(size), '\0');
    in.read(text.data(), size);
    if (in.gcount() != size) return {};
    return text;
  }
  // Header (magic, version, length) and the first chunk's (length, type).
  std::vector<uint8_t> head(20);
  in.read(reinterpret_cast<char*>(head.data()), 20);
  if (in.gcount() != 20 || detail::get_u32(head, 0) != detail::kGlbMagic ||
      detail::get_u32(head, 16) != detail::kChunkJson)
    return {};
  const uint32_t length = detail::get_u32(head, 12);
  if (length > kMaxJsonBytes) return {};
  std::string text(length, '\0');
  in.read(text.data(), length);
  if (in.gcount() != static_cast<std::streamsize>(length)) return {};
  return text;
}

}  // namespace

nlohmann::json toy_world_mark(const std::string& path) {
  const auto doc = nlohmann::json::parse(gltf_json(path), nullptr, /*allow_exceptions=*/false);
  if (!doc.is_object()) return nullptr;
  const auto asset = doc.find("asset");
  if (asset == doc.end() || !asset->is_object()) return nullptr;
  const auto extras = asset->find("extras");
  if (extras == asset->end() || !extras->is_object()) return nullptr;
  const auto mark = extras->find("vecset_toy_world");
  if (mark == extras->end() || !mark->is_object()) return nullptr;
  return *mark;
}

}  // namespace vecset::io
