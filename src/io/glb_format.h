// Internal to the glTF writers and readers: the numbers of the GLB container and the glTF enums
// they use, and the little-endian helpers of its chunks.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::io::detail {

// The JSON document of a .glb (its first chunk; `bytes` may end after it) or of a .gltf (the whole
// file, after a UTF-8 BOM). Throws kCorrupt naming `what` when it is not one (gltf_scene.cpp).
nlohmann::json document_json(const std::vector<uint8_t>& bytes, bool glb, const std::string& what);

constexpr uint32_t kGlbMagic = 0x46546C67;                        // "glTF"
constexpr uint32_t kChunkJson = 0x4E4F534A;                       // "JSON"
constexpr uint32_t kChunkBin = 0x004E4942;                        // "BIN\0"
constexpr int kFloat = 5126, kUint = 5125;                        // accessor component types
constexpr int kArrayBuffer = 34962, kElementArrayBuffer = 34963;  // bufferView targets

// Pads `v` to a multiple of 4 bytes (chunks and buffer views are 4-byte aligned).
inline void pad4(std::vector<uint8_t>& v, uint8_t fill) {
  while (v.size() % 4) v.push_back(fill);
}

inline void put_u32(std::vector<uint8_t>& v, uint32_t x) {
  for (int i = 0; i < 4; ++i) v.push_back(static_cast<uint8_t>((x >> (8 * i)) & 0xff));
}

inline uint32_t get_u32(const std::vector<uint8_t>& b, size_t at) {
  return uint32_t(b[at]) | uint32_t(b[at + 1]) << 8 | uint32_t(b[at + 2]) << 16 |
         uint32_t(b[at + 3]) << 24;
}

// A mesh's vertex positions as the float triples of a POSITION accessor, with the bounds that the
// specification requires beside them (`mesh` has at least one vertex).
struct FlatPositions {
  std::vector<float> xyz;
  Eigen::Vector3f lo, hi;
};
inline FlatPositions flat_positions(const geometry::Mesh& mesh) {
  FlatPositions p;
  const size_t nv = mesh.vertices.size();
  p.xyz.resize(nv * 3);
  p.lo = p.hi = mesh.vertices[0];
  for (size_t i = 0; i < nv; ++i) {
    for (int k = 0; k < 3; ++k) p.xyz[i * 3 + k] = mesh.vertices[i][k];
    p.lo = p.lo.cwiseMin(mesh.vertices[i]);
    p.hi = p.hi.cwiseMax(mesh.vertices[i]);
  }
  return p;
}

}  // namespace vecset::io::detail
