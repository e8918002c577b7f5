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

// The most bytes of JSON read for a mark.
constexpr uint32_t kMaxJsonBytes = 64u << 20;

// A .glb's header and first chunk, or as much of them as the file has (document_json checks
// them). fs::read_bytes would read the whole file; its regular-file rule is kept here.
std::vector<uint8_t> glb_head_and_json(const std::string& path) {
  std::error_code ec;  // a FIFO or a device would block or never end
  if (!std::filesystem::is_regular_file(path, ec)) return {};
  std::ifstream in(path, std::ios::binary);
  std::vector<uint8_t> bytes(20);  // magic, version, length; the first chunk's length and type
  in.read(reinterpret_cast<char*>(bytes.data()), 20);
  if (in.gcount() != 20) return {};
  const uint32_t length = detail::get_u32(bytes, 12);
  if (length > kMaxJsonBytes) return {};
  bytes.resize(20 + size_t(length));
  in.read(reinterpret_cast<char*>(bytes.data()) + 20, length);
  bytes.resize(20 + static_cast<size_t>(in.gcount()));
  return bytes;
}

}  // namespace

nlohmann::json toy_world_mark(const std::string& path) {
  const std::string ext = fs::extension_lower(path);
  if (ext != ".glb" && ext != ".gltf") return nullptr;
  nlohmann::json doc;
  try {
    const bool glb = ext == ".glb";
    doc = detail::document_json(
        glb ? glb_head_and_json(path) : fs::read_bytes(path, path, kMaxJsonBytes), glb, path);
  } catch (const Error&) {
    return nullptr;  // not glTF, or not a file to read: the mesh reader says why, if it reads it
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
