// glTF 2.0 binary writer (no dependency beyond nlohmann::json and the PNG encoder of core/image.h).
// Layout: 12-byte header "glTF", version 2, total length; a JSON chunk padded with spaces to 4
// bytes; a BIN chunk padded with zeros. Buffer views: per part positions, [uvs | colours],
// indices; then one PNG per distinct texture.
#include <cstring>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "io/glb_format.h"
#include "io/mesh_io.h"

namespace vecset::io {

using geometry::Mesh;

namespace {

using namespace detail;  // the GLB numbers and chunk helpers (glb_format.h)

}  // namespace

std::vector<uint8_t> encode_glb(const Mesh& mesh, const GlbWriteOptions& options) {
  return encode_glb_parts({&mesh}, options);
}

std::vector<uint8_t> encode_glb_parts(const std::vector<const Mesh*>& parts,
                                      const GlbWriteOptions& options) {
  VECSET_CHECK(!parts.empty(), ErrorCode::kUsage, "encode_glb_parts: no part to write");
  GlbNode node;
  node.parts = parts;
  return encode_glb_scene({node}, options);
}

std::vector<uint8_t> encode_glb_scene(const std::vector<GlbNode>& nodes,
                                      const GlbWriteOptions& options) {
  VECSET_CHECK(!nodes.empty(), ErrorCode::kUsage, "encode_glb_scene: no node to write");
  std::vector<const Mesh*> parts;
  std::vector<size_t> node_of;  // per part
  for (size_t n = 0; n < nodes.size(); ++n) {
    VECSET_CHECK(!nodes[n].parts.empty(), ErrorCode::kUsage, "encode_glb_scene: node ", n, " (",
                 nodes[n].name, ") has no part");
    for (const Mesh* m : nodes[n].parts) {
      VECSET_CHECK(m != nullptr, ErrorCode::kUsage, "encode_glb_scene: node ", n,
                   " has a null part");
      parts.push_back(m);
      node_of.push_back(n);
    }
  }
  std::vector<uint8_t> bin;
  nlohmann::json views = nlohmann::json::array(), accessors = nlohmann::json::array();
  std::vector<nlohmann::json> primitives(nodes.size(), nlohmann::json::array());
  nlohmann::json materials = nlohmann::json::array();
  nlohmann::json images = nlohmann::json::array(), textures = nlohmann::json::array();
  auto add_view = [&](const void* data, size_t bytes, int target) {
    pad4(bin, 0);
    const size_t offset = bin.size();
    bin.insert(bin.end(), static_cast<const uint8_t*>(data),
               static_cast<const uint8_t*>(data) + bytes);
    nlohmann::json v = {{"buffer", 0}, {"byteOffset", offset}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    views.push_back(v);
    return static_cast<int>(views.size()) - 1;
  };
  // Textured parts sharing one image share its texture.
  std::vector<std::pair<const Image*, int>> texture_of;
  std::vector<const Mesh*> textured_parts;

  for (size_t part = 0; part < parts.size(); ++part) {
    const Mesh& mesh = *parts[part];
    geometry::validate(mesh, parts.size() == 1
                                 ? std::string("mesh to write as .glb")
                                 : "part " + std::to_string(part) + " to write as .glb");
    const bool texture = options.texture && mesh.has_texture();
    const bool colors = !texture && options.colors && mesh.has_colors();
    const size_t nv = mesh.vertices.size();

    // POSITION with min/max (required by the specification).
    const FlatPositions fp = flat_positions(mesh);
    const auto& pos = fp.xyz;
    const Eigen::Vector3f &lo = fp.lo, &hi = fp.hi;
    accessors.push_back({{"bufferView", add_view(pos.data(), pos.size() * 4, kArrayBuffer)},
                         {"componentType", kFloat},
                         {"count", nv},
                         {"type", "VEC3"},
                         {"min", {lo.x(), lo.y(), lo.z()}},
                         {"max", {hi.x(), hi.y(), hi.z()}}});
    nlohmann::json attributes = {{"POSITION", accessors.size() - 1}};
    if (texture) {
      std::vector<float> uv(nv * 2);
      for (size_t i = 0; i < nv; ++i) {
        uv[i * 2] = mesh.uvs[i].x();
        uv[i * 2 + 1] = mesh.uvs[i].y();
      }
      accessors.push_back({{"bufferView", add_view(uv.data(), uv.size() * 4, kArrayBuffer)},
                           {"componentType", kFloat},
                           {"count", nv},
                           {"type", "VEC2"}});
      attributes["TEXCOORD_0"] = accessors.size() - 1;
    } else if (colors) {
      std::vector<float> col(nv * 3);
      for (size_t i = 0; i < nv; ++i)
        for (int k = 0; k < 3; ++k) col[i * 3 + k] = mesh.colors[i][k];
      accessors.push_back({{"bufferView", add_view(col.data(), col.size() * 4, kArrayBuffer)},
                           {"componentType", kFloat},
                           {"count", nv},
                           {"type", "VEC3"}});
      attributes["COLOR_0"] = accessors.size() - 1;
    }
    std::vector<uint32_t> idx(mesh.faces.size() * 3);
    for (size_t f = 0; f < mesh.faces.size(); ++f)
      for (int k = 0; k < 3; ++k) idx[f * 3 + k] = static_cast<uint32_t>(mesh.faces[f][k]);
    accessors.push_back({{"bufferView", add_view(idx.data(), idx.size() * 4, kElementArrayBuffer)},
                         {"componentType", kUint},
                         {"count", idx.size()},
                         {"type", "SCALAR"}});
    const int indices = static_cast<int>(accessors.size()) - 1;

    const Eigen::Vector4f factor = colors ? Eigen::Vector4f(1, 1, 1, 1) : mesh.base_color;
    nlohmann::json pbr = {{"baseColorFactor", {factor[0], factor[1], factor[2], factor[3]}},
                          {"metallicFactor", 0.0},
                          {"roughnessFactor", 1.0}};
    if (texture) {
      int tex = -1;
      for (const auto& [image, id] : texture_of)
        if (image == mesh.texture.get()) tex = id;
      if (tex < 0) {
        tex = static_cast<int>(texture_of.size());
        texture_of.emplace_back(mesh.texture.get(), tex);
        textured_parts.push_back(&mesh);
      }
      pbr["baseColorTexture"] = {{"index", tex}, {"texCoord", 0}};
    }
    nlohmann::json material = {{"pbrMetallicRoughness", pbr}};
    if (mesh.base_color[3] < 1.f && !colors) material["alphaMode"] = "BLEND";
    materials.push_back(material);
    primitives[node_of[part]].push_back(
        {{"attributes", attributes}, {"indices", indices}, {"material", part}, {"mode", 4}});
  }
  // The images after every part's geometry.
  for (size_t t = 0; t < textured_parts.size(); ++t) {
    const std::vector<uint8_t> png = encode_png(*textured_parts[t]->texture);
    const int view = add_view(png.data(), png.size(), 0);
    images.push_back({{"bufferView", view}, {"mimeType", "image/png"}});
    textures.push_back({{"source", t}, {"sampler", 0}});
  }

  // One node and one mesh per GlbNode, every node a root of the one scene.
  nlohmann::json gltf_nodes = nlohmann::json::array(), meshes = nlohmann::json::array();
  nlohmann::json roots = nlohmann::json::array();
  for (size_t n = 0; n < nodes.size(); ++n) {
    nlohmann::json node = {{"mesh", n}};
    if (!nodes[n].name.empty()) node["name"] = nodes[n].name;
    if (!nodes[n].matrix.isIdentity(0.0)) {
      nlohmann::json m = nlohmann::json::array();
      for (int c = 0; c < 4; ++c)
        for (int r = 0; r < 4; ++r) m.push_back(nodes[n].matrix(r, c));  // column-major
      node["matrix"] = m;
    }
    gltf_nodes.push_back(node);
    nlohmann::json mesh = {{"primitives", primitives[n]}};
    if (!nodes[n].name.empty()) mesh["name"] = nodes[n].name;
    meshes.push_back(mesh);
    roots.push_back(n);
  }
  nlohmann::json gltf = {{"asset", {{"version", "2.0"}, {"generator", options.generator}}},
                         {"scene", 0},
                         {"scenes", {{{"nodes", roots}}}},
                         {"nodes", gltf_nodes}};
  if (!options.toy_world.is_null())
    gltf["asset"]["extras"] = {{"vecset_toy_world", options.toy_world}};
  if (!images.empty()) {
    gltf["images"] = images;
    // Repeat wrap and linear filtering, as geometry::surface_color samples.
    gltf["samplers"] = {
        {{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 10497}, {"wrapT", 10497}}};
    gltf["textures"] = textures;
  }
  gltf["materials"] = materials;
  gltf["meshes"] = meshes;
  pad4(bin, 0);
  gltf["buffers"] = {{{"byteLength", bin.size()}}};
  gltf["bufferViews"] = views;
  gltf["accessors"] = accessors;

  std::string js = gltf.dump();
  while (js.size() % 4) js.push_back(' ');
  std::vector<uint8_t> out;
  out.reserve(12 + 8 + js.size() + 8 + bin.size());
  put_u32(out, kGlbMagic);
  put_u32(out, 2);
  put_u32(out, static_cast<uint32_t>(12 + 8 + js.size() + 8 + bin.size()));
  put_u32(out, static_cast<uint32_t>(js.size()));
  put_u32(out, kChunkJson);
  out.insert(out.end(), js.begin(), js.end());
  put_u32(out, static_cast<uint32_t>(bin.size()));
  put_u32(out, kChunkBin);
  out.insert(out.end(), bin.begin(), bin.end());
  return out;
}

void write_glb(const std::string& path, const Mesh& mesh, const GlbWriteOptions& options) {
  const std::vector<uint8_t> bytes = encode_glb(mesh, options);
  fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

void write_glb_parts(const std::string& path, const std::vector<const Mesh*>& parts,
                     const GlbWriteOptions& options) {
  const std::vector<uint8_t> bytes = encode_glb_parts(parts, options);
  fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

void write_glb_scene(const std::string& path, const std::vector<GlbNode>& nodes,
                     const GlbWriteOptions& options) {
  const std::vector<uint8_t> bytes = encode_glb_scene(nodes, options);
  fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

}  // namespace vecset::io
