// The toy-world mark of a glTF file (io/mesh_io.h): asset.extras.vecset_toy_world.
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "io/glb_format.h"
#include "io/mesh_io.h"

namespace vecset::io {
namespace {

// The bytes of a glTF document that hold its JSON: a .gltf whole, a .glb's header and first chunk;
// at most this many bytes.
constexpr uint32_t kMaxJsonBytes = 64u << 20;

std::vector<uint8_t> json_bytes(const std::string& path, bool glb) {
  std::error_code ec;  // a FIFO or a device would block or never end: regular files only
  if (!std::filesystem::is_regular_file(path, ec)) return {};
  std::ifstream in(path, std::ios::binary);
  uint64_t size = 0;
  if (glb) {  // header (magic, version, length) and the first chunk's (length, type)
    std::vector<uint8_t> head(20);
    in.read(reinterpret_cast<char*>(head.data()), 20);
    if (in.gcount() != 20) return {};
    size = 20 + uint64_t(detail::get_u32(head, 12));
  } else {
    size = std::filesystem::file_size(path, ec);
    if (ec) return {};
  }
  if (size > kMaxJsonBytes) return {};
  std::vector<uint8_t> bytes(size);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
  if (in.gcount() != static_cast<std::streamsize>(size)) return {};
  return bytes;
}

}  // namespace

nlohmann::json toy_world_mark(const std::string& path) {
  const std::string ext = fs::extension_lower(path);
  if (ext != ".glb" && ext != ".gltf") return nullptr;
  const auto bytes = json_bytes(path, ext == ".glb");
  if (bytes.empty()) return nullptr;
  nlohmann::json doc;
  try {
    doc = detail::document_json(bytes, ext == ".glb", path);
  } catch (const Error&) {
    return nullptr;  // not glTF: the mesh reader says why, when the file is read
  }
  const auto asset = doc.find("asset");
  if (asset == doc.end() || !asset->is_object()) return nullptr;
  const auto extras = asset->find("extras");
  if (extras == asset->end() || !extras->is_object()) return nullptr;
  const auto mark = extras->find("vecset_toy_world");
  if (mark == extras->end() || !mark->is_object()) return nullptr;
  return *mark;
}

}  // namespace vecset::io
