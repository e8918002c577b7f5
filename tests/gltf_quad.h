// A textured quad (z = 0, [-1, 1]^2, facing +Z) as glTF pieces, for the tests that read meshes
// with references (tests/io/references_test.cpp) and that upload them (tests/serve).
#pragma once

#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

namespace vecset::testing {

// The quad's binary data, 92 bytes: 4 positions (48), 4 UVs (32), 6 u16 indices (12).
inline std::string quad_geometry() {
  std::string bin;
  auto f32 = [&](float v) { bin.append(reinterpret_cast<const char*>(&v), 4); };
  for (float v : {-1.f, -1.f, 0.f, 1.f, -1.f, 0.f, 1.f, 1.f, 0.f, -1.f, 1.f, 0.f}) f32(v);
  for (float v : {0.f, 1.f, 1.f, 1.f, 1.f, 0.f, 0.f, 0.f}) f32(v);
  for (uint16_t i : {0, 1, 2, 0, 2, 3}) bin.append(reinterpret_cast<const char*>(&i), 2);
  return bin;
}

// The buffer views of quad_geometry() in buffer 0 (positions, UVs, indices).
inline nlohmann::json quad_views() {
  return {{{"buffer", 0}, {"byteOffset", 0}, {"byteLength", 48}},
          {{"buffer", 0}, {"byteOffset", 48}, {"byteLength", 32}},
          {{"buffer", 0}, {"byteOffset", 80}, {"byteLength", 12}}};
}

// The glTF document of the quad: one buffer, the views (quad_views() first), the image of its
// base colour texture.
inline nlohmann::json quad_document(const nlohmann::json& buffer, const nlohmann::json& views,
                                    const nlohmann::json& image) {
  return {{"asset", {{"version", "2.0"}}},
          {"buffers", {buffer}},
          {"bufferViews", views},
          {"accessors",
           {{{"bufferView", 0},
             {"componentType", 5126},
             {"count", 4},
             {"type", "VEC3"},
             {"min", {-1, -1, 0}},
             {"max", {1, 1, 0}}},
            {{"bufferView", 1}, {"componentType", 5126}, {"count", 4}, {"type", "VEC2"}},
            {{"bufferView", 2}, {"componentType", 5123}, {"count", 6}, {"type", "SCALAR"}}}},
          {"images", {image}},
          {"textures", {{{"source", 0}}}},
          {"materials", {{{"pbrMetallicRoughness", {{"baseColorTexture", {{"index", 0}}}}}}}},
          {"meshes",
           {{{"primitives",
              {{{"attributes", {{"POSITION", 0}, {"TEXCOORD_0", 1}}},
                {"indices", 2},
                {"material", 0}}}}}}},
          {"nodes", {{{"mesh", 0}}}},
          {"scenes", {{{"nodes", {0}}}}},
          {"scene", 0}};
}

}  // namespace vecset::testing
