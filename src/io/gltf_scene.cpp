// glTF scenes edited object by object (io/gltf_scene.h). The document is read twice over the same
// bytes: by tinygltf into a GltfDoc (io/gltf_tinygltf.cpp: buffers, images, node transforms, the
// primitives the mesh reader interprets) and as plain JSON, which is what is written back, with
// the replaced nodes' new objects appended, so that everything else keeps its values.
#include "io/gltf_scene.h"

#include <algorithm>
#include <cstring>
#include <mutex>
#include <utility>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "io/glb_format.h"
#include "io/gltf_doc.h"
#include "io/mesh_io_parts.h"

namespace vecset::io {

using geometry::Mesh;
using nlohmann::json;

json detail::document_json(const std::vector<uint8_t>& bytes, bool glb, const std::string& what) {
  const char* begin = reinterpret_cast<const char*>(bytes.data());
  const char* end = begin + bytes.size();
  if (glb) {
    VECSET_CHECK(
        bytes.size() >= 20 && get_u32(bytes, 0) == kGlbMagic && get_u32(bytes, 16) == kChunkJson,
        ErrorCode::kCorrupt, what, ": not a glTF binary file with a JSON chunk");
    const size_t length = get_u32(bytes, 12);
    VECSET_CHECK(length <= bytes.size() - 20, ErrorCode::kCorrupt, what, ": the JSON chunk of ",
                 length, " bytes runs past the end of the file");
    begin += 20;
    end = begin + length;
    while (end > begin && end[-1] == '\0') --end;  // padded with zeros instead of spaces
  } else if (bytes.size() >= 3 && std::memcmp(begin, "\xEF\xBB\xBF", 3) == 0) {
    begin += 3;
  }
  json j;
  try {
    j = json::parse(begin, end);
  } catch (const json::exception& e) {
    fail(ErrorCode::kCorrupt, what, ": the glTF JSON does not parse (", e.what(), ")");
  }
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": the glTF JSON is not an object");
  return j;
}

namespace {

using namespace detail;  // the GLB numbers and chunk helpers (glb_format.h)
constexpr int kTriangles = 4, kStrip = 5, kFan = 6;
constexpr int kMaxDepth = 256;  // as the mesh reader

size_t array_size(const json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_array() ? it->size() : 0;
}

// j[key] as an array, created when absent.
json& array_of(json& j, const char* key) {
  json& a = j[key];
  if (!a.is_array()) a = json::array();
  return a;
}

bool is_data_uri(const json& entry) {
  auto it = entry.find("uri");
  return it != entry.end() && it->is_string() && it->get<std::string>().rfind("data:", 0) == 0;
}

bool has_file_uri(const json& entry) {
  auto it = entry.find("uri");
  return it != entry.end() && it->is_string() && !is_data_uri(entry);
}

std::string base64(const std::vector<uint8_t>& b) {
  static const char kDigits[] = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((b.size() + 2) / 3 * 4);
  const size_t n = b.size();
  for (size_t i = 0; i < n; i += 3) {
    uint32_t v = uint32_t(b[i]) << 16;
    if (i + 1 < n) v |= uint32_t(b[i + 1]) << 8;
    if (i + 2 < n) v |= uint32_t(b[i + 2]);
    out += kDigits[(v >> 18) & 63];
    out += kDigits[(v >> 12) & 63];
    out += i + 1 < n ? kDigits[(v >> 6) & 63] : '=';
    out += i + 2 < n ? kDigits[v & 63] : '=';
  }
  return out;
}

// The data URI media type of encoded image bytes that tinygltf decodes, or empty.
std::string image_media_type(const std::vector<uint8_t>& b) {
  if (b.size() >= 8 && std::memcmp(b.data(), "\x89PNG\r\n\x1a\n", 8) == 0) return "image/png";
  if (b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF) return "image/jpeg";
  return "";
}

// Whether a material refers to any texture (baseColor, normal, occlusion, emissive, metallic-
// roughness, or one of an extension: their keys all end in "Texture").
bool mentions_texture(const json& j) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      const std::string& key = it.key();
      if (key.size() >= 7 && key.compare(key.size() - 7, 7, "Texture") == 0) return true;
      if (mentions_texture(it.value())) return true;
    }
  } else if (j.is_array()) {
    for (const auto& v : j)
      if (mentions_texture(v)) return true;
  }
  return false;
}

}  // namespace

struct GltfScene::Impl {
  std::string path;
  std::string what;
  json gltf;                     // the document as written in the file
  detail::GltfDoc doc;           // the same document as tinygltf read it (buffer and image bytes)
  std::vector<SceneNode> nodes;  // mesh_nodes()
  std::mutex mutex;              // node_mesh lends `doc` a scene of one node

  const json& node_json(int node) const { return gltf.at("nodes").at(size_t(node)); }

  const SceneNode& listed(int node, const char* caller) const {
    for (const auto& n : nodes)
      if (n.node == node) return n;
    fail(ErrorCode::kUsage, caller, ": node ", node, " of ", path,
         " is not a node with a mesh in the default scene");
  }

  void visit(int index, const Eigen::Matrix4d& parent, int depth, std::vector<bool>& seen) {
    VECSET_CHECK(index >= 0 && size_t(index) < doc.nodes.size(), ErrorCode::kCorrupt, what,
                 ": node ", index, " does not exist");
    VECSET_CHECK(depth < kMaxDepth, ErrorCode::kCorrupt, what,
                 ": the node hierarchy is deeper than ", kMaxDepth, " levels");
    VECSET_CHECK(!seen[size_t(index)], ErrorCode::kCorrupt, what, ": node ", index,
                 " is reached twice (the node hierarchy must be a set of trees)");
    seen[size_t(index)] = true;
    const detail::GltfNode& n = doc.nodes[size_t(index)];
    const Eigen::Matrix4d world = parent * n.local;
    if (n.mesh >= 0) {
      VECSET_CHECK(size_t(n.mesh) < doc.meshes.size(), ErrorCode::kCorrupt, what, ": node ", index,
                   " refers to mesh ", n.mesh, " which does not exist");
      SceneNode s;
      s.node = index;
      const json& j = node_json(index);
      if (j.is_object() && j.contains("name") && j.at("name").is_string())
        s.name = j.at("name").get<std::string>();
      s.world = world;
      s.mesh = n.mesh;
      nodes.push_back(std::move(s));
    }
    for (int c : n.children) visit(c, world, depth + 1, seen);
  }

  void list_nodes() {
    std::vector<bool> seen(doc.nodes.size(), false);
    const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
    if (!doc.scenes.empty()) {
      const size_t s =
          doc.scene >= 0 && size_t(doc.scene) < doc.scenes.size() ? size_t(doc.scene) : 0;
      for (int n : doc.scenes[s]) visit(n, I, 0, seen);
      return;
    }
    std::vector<bool> is_child(doc.nodes.size(), false);
    for (const auto& n : doc.nodes)
      for (int c : n.children)
        if (c >= 0 && size_t(c) < doc.nodes.size()) is_child[size_t(c)] = true;
    for (size_t n = 0; n < doc.nodes.size(); ++n)
      if (!is_child[n]) visit(int(n), I, 0, seen);
  }

  // What a replacement of this node cannot keep.
  void check_replaceable(const SceneNode& n) const {
    const std::string ctx =
        str(what, ": node ", n.node, n.name.empty() ? "" : " '", n.name, n.name.empty() ? "" : "'");
    const json& node = node_json(n.node);
    VECSET_CHECK(!node.contains("skin"), ErrorCode::kUnsupported, ctx,
                 " has a skin, which replacing its mesh would not keep");
    const json& mesh = gltf.at("meshes").at(size_t(n.mesh));
    bool morph = node.contains("weights") || mesh.contains("weights");
    if (mesh.contains("primitives") && mesh.at("primitives").is_array())
      for (const auto& p : mesh.at("primitives"))
        if (p.is_object() && p.contains("targets")) morph = true;
    VECSET_CHECK(!morph, ErrorCode::kUnsupported, ctx,
                 " has morph targets, which replacing its mesh would not keep");
    for (const auto& p : doc.meshes[size_t(n.mesh)])
      VECSET_CHECK(!p.draco, ErrorCode::kUnsupported, ctx,
                   " has a mesh compressed with "
                   "KHR_draco_mesh_compression, which is not read (re-export it uncompressed)");
  }

  // The material of the node's first triangle primitive, when a replacement that has neither
  // colours nor a texture can keep it: untextured, with the replacement's base colour.
  int reusable_material(const SceneNode& n, const Mesh& m) const {
    for (const auto& p : doc.meshes[size_t(n.mesh)]) {
      if (p.mode != kTriangles && p.mode != kStrip && p.mode != kFan) continue;
      if (p.material < 0 || size_t(p.material) >= doc.materials.size()) return -1;
      const json& mat = gltf.at("materials").at(size_t(p.material));
      if (mentions_texture(mat)) return -1;
      return doc.materials[size_t(p.material)].base_color == m.base_color ? p.material : -1;
    }
    return -1;
  }
};

GltfScene::GltfScene(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
GltfScene::GltfScene(GltfScene&&) noexcept = default;
GltfScene& GltfScene::operator=(GltfScene&&) noexcept = default;
GltfScene::~GltfScene() = default;

GltfScene GltfScene::read(const std::string& path) {
  const std::string ext = fs::extension_lower(path);
  VECSET_CHECK(ext == ".glb" || ext == ".gltf", ErrorCode::kUnsupported, "glTF scene: ", path,
               ": expected a .glb or .gltf file, not '", ext, "'");
  fs::require_file(path, "glTF scene");
  auto impl = std::make_unique<Impl>();
  impl->path = path;
  impl->what = str("glTF scene (", path, ")");
  impl->doc = detail::load_with_tinygltf(path, impl->what, detail::References{});
  impl->gltf = document_json(fs::read_bytes(path, impl->what), ext == ".glb", impl->what);
  const detail::GltfDoc& d = impl->doc;
  const json& g = impl->gltf;
  const bool same =
      array_size(g, "nodes") == d.nodes.size() && array_size(g, "meshes") == d.meshes.size() &&
      array_size(g, "accessors") == d.accessors.size() &&
      array_size(g, "bufferViews") == d.views.size() &&
      array_size(g, "buffers") == d.buffers.size() && array_size(g, "images") == d.images.size() &&
      array_size(g, "materials") == d.materials.size();
  VECSET_CHECK(same, ErrorCode::kCorrupt, impl->what,
               ": the file changed while it was read, or its JSON lists objects that tinygltf "
               "did not read");
  impl->list_nodes();
  return GltfScene(std::move(impl));
}

const std::string& GltfScene::path() const {
  return impl_->path;
}

std::vector<SceneNode> GltfScene::mesh_nodes() const {
  return impl_->nodes;
}

Mesh GltfScene::node_mesh(int node, bool world) const {
  Impl& s = *impl_;
  const SceneNode& n = s.listed(node, "node_mesh");
  std::lock_guard<std::mutex> lock(s.mutex);
  // The mesh reader over a scene of one node without children: this node, placed at its world
  // matrix or at the origin. The document is restored however the reader returns.
  struct Lend {
    detail::GltfDoc& d;
    std::vector<std::vector<int>> scenes;
    int scene;
    ~Lend() {
      std::swap(d.scenes, scenes);
      d.scene = scene;
      d.nodes.pop_back();
    }
  };
  detail::GltfNode only;
  only.local = world ? n.world : Eigen::Matrix4d::Identity();
  only.mesh = n.mesh;
  std::vector<std::vector<int>> one{{int(s.doc.nodes.size())}};
  s.doc.nodes.push_back(only);
  Lend lend{s.doc, std::move(one), s.doc.scene};
  std::swap(s.doc.scenes, lend.scenes);
  s.doc.scene = 0;
  const std::string what = str(s.what, ": node ", node);
  Mesh mesh = detail::gltf_to_mesh(s.doc, what);
  geometry::validate(mesh, what);
  return mesh;
}

std::vector<uint8_t> GltfScene::write_glb_with(
    const std::map<int, geometry::Mesh>& replacements) const {
  const Impl& s = *impl_;
  for (const auto& [node, mesh] : replacements) {
    s.check_replaceable(s.listed(node, "write_glb_with"));
    geometry::validate(mesh, str("replacement for node ", node, " of ", s.path));
  }
  json g = s.gltf;
  std::vector<uint8_t> bin;

  // Buffer 0 is the BIN chunk; other buffers and images that are files become data URIs.
  if (array_size(g, "buffers") > 0) {
    json& buffers = g["buffers"];
    if (buffers[0].is_object()) buffers[0].erase("uri");
    bin = s.doc.buffers[0];
    for (size_t i = 1; i < buffers.size(); ++i)
      if (has_file_uri(buffers[i]))
        buffers[i]["uri"] = "data:application/octet-stream;base64," + base64(s.doc.buffers[i]);
  }
  for (size_t i = 0; i < array_size(g, "images"); ++i) {
    json& image = g["images"][i];
    if (!has_file_uri(image)) continue;
    const std::vector<uint8_t>& bytes = s.doc.images[i].bytes;
    const std::string type = image_media_type(bytes);
    if (type.empty()) {
      log::warn(s.what, ": image ", i, " (", image["uri"].get<std::string>(),
                ") is not a PNG or JPEG that was read; the .glb still refers to it by name");
      continue;
    }
    image["uri"] = str("data:", type, ";base64,", base64(bytes));
  }

  // The new objects of every replaced node.
  const size_t bin_before = bin.size();
  int sampler = -1;
  std::map<const Image*, int> texture_of;
  auto add_view = [&](const void* data, size_t bytes, int target) {
    pad4(bin, 0);
    json v = {{"buffer", 0}, {"byteOffset", bin.size()}, {"byteLength", bytes}};
    if (target) v["target"] = target;
    bin.insert(bin.end(), static_cast<const uint8_t*>(data),
               static_cast<const uint8_t*>(data) + bytes);
    json& views = array_of(g, "bufferViews");
    views.push_back(v);
    return views.size() - 1;
  };
  auto add_accessor = [&](json accessor) {
    json& accessors = array_of(g, "accessors");
    accessors.push_back(std::move(accessor));
    return accessors.size() - 1;
  };
  for (const auto& [node, mesh] : replacements) {
    const SceneNode& n = s.listed(node, "write_glb_with");
    const bool texture = mesh.has_texture();
    const bool colors = !texture && mesh.has_colors();
    const size_t nv = mesh.vertices.size();

    const FlatPositions fp = flat_positions(mesh);
    const auto& pos = fp.xyz;
    const Eigen::Vector3f &lo = fp.lo, &hi = fp.hi;
    json attributes = json::object();
    attributes["POSITION"] =
        add_accessor({{"bufferView", add_view(pos.data(), pos.size() * 4, kArrayBuffer)},
                      {"componentType", kFloat},
                      {"count", nv},
                      {"type", "VEC3"},
                      {"min", {lo.x(), lo.y(), lo.z()}},
                      {"max", {hi.x(), hi.y(), hi.z()}}});
    if (texture) {
      std::vector<float> uv(nv * 2);
      for (size_t i = 0; i < nv; ++i) {
        uv[i * 2] = mesh.uvs[i].x();
        uv[i * 2 + 1] = mesh.uvs[i].y();
      }
      attributes["TEXCOORD_0"] =
          add_accessor({{"bufferView", add_view(uv.data(), uv.size() * 4, kArrayBuffer)},
                        {"componentType", kFloat},
                        {"count", nv},
                        {"type", "VEC2"}});
    } else if (colors) {
      std::vector<float> col(nv * 3);
      for (size_t i = 0; i < nv; ++i)
        for (int k = 0; k < 3; ++k) col[i * 3 + k] = mesh.colors[i][k];
      attributes["COLOR_0"] =
          add_accessor({{"bufferView", add_view(col.data(), col.size() * 4, kArrayBuffer)},
                        {"componentType", kFloat},
                        {"count", nv},
                        {"type", "VEC3"}});
    }
    std::vector<uint32_t> idx(mesh.faces.size() * 3);
    for (size_t f = 0; f < mesh.faces.size(); ++f)
      for (int k = 0; k < 3; ++k) idx[f * 3 + k] = static_cast<uint32_t>(mesh.faces[f][k]);
    const size_t indices =
        add_accessor({{"bufferView", add_view(idx.data(), idx.size() * 4, kElementArrayBuffer)},
                      {"componentType", kUint},
                      {"count", idx.size()},
                      {"type", "SCALAR"}});

    int material = texture || colors ? -1 : s.reusable_material(n, mesh);
    if (material < 0) {
      const Eigen::Vector4f factor = colors ? Eigen::Vector4f(1, 1, 1, 1) : mesh.base_color;
      json pbr = {{"baseColorFactor", {factor[0], factor[1], factor[2], factor[3]}},
                  {"metallicFactor", 0.0},
                  {"roughnessFactor", 1.0}};
      if (texture) {
        auto it = texture_of.find(mesh.texture.get());
        if (it == texture_of.end()) {
          if (sampler < 0) {
            // Repeat wrap and linear filtering, as geometry::surface_color samples.
            json& samplers = array_of(g, "samplers");
            samplers.push_back(
                {{"magFilter", 9729}, {"minFilter", 9987}, {"wrapS", 10497}, {"wrapT", 10497}});
            sampler = int(samplers.size()) - 1;
          }
          const std::vector<uint8_t> png = encode_png(*mesh.texture);
          json& images = array_of(g, "images");
          images.push_back(
              {{"bufferView", add_view(png.data(), png.size(), 0)}, {"mimeType", "image/png"}});
          json& textures = array_of(g, "textures");
          textures.push_back({{"source", images.size() - 1}, {"sampler", sampler}});
          it = texture_of.emplace(mesh.texture.get(), int(textures.size()) - 1).first;
        }
        pbr["baseColorTexture"] = {{"index", it->second}, {"texCoord", 0}};
      }
      json m = {{"pbrMetallicRoughness", pbr}};
      if (mesh.base_color[3] < 1.f && !colors) m["alphaMode"] = "BLEND";
      json& materials = array_of(g, "materials");
      materials.push_back(m);
      material = int(materials.size()) - 1;
    }

    json new_mesh = {{"primitives",
                      {{{"attributes", attributes},
                        {"indices", indices},
                        {"material", material},
                        {"mode", kTriangles}}}}};
    const json& old_mesh = s.gltf.at("meshes").at(size_t(n.mesh));
    if (old_mesh.contains("name")) new_mesh["name"] = old_mesh.at("name");
    json& meshes = array_of(g, "meshes");
    meshes.push_back(std::move(new_mesh));
    g["nodes"][size_t(node)]["mesh"] = meshes.size() - 1;
  }
  if (bin.size() != bin_before) {
    json& buffers = array_of(g, "buffers");
    if (buffers.empty()) buffers.push_back(json::object());
    buffers[0]["byteLength"] = bin.size();
  }

  std::string js = g.dump();
  while (js.size() % 4) js.push_back(' ');
  const bool with_bin = array_size(g, "buffers") > 0 && !bin.empty();
  pad4(bin, 0);
  const size_t total = 12 + 8 + js.size() + (with_bin ? 8 + bin.size() : 0);
  VECSET_CHECK(total < (size_t(1) << 32), ErrorCode::kUnsupported, s.what, ": the edited scene ",
               "would be ", total, " bytes; a .glb holds less than 4 GiB");
  std::vector<uint8_t> out;
  out.reserve(total);
  put_u32(out, kGlbMagic);
  put_u32(out, 2);
  put_u32(out, static_cast<uint32_t>(total));
  put_u32(out, static_cast<uint32_t>(js.size()));
  put_u32(out, kChunkJson);
  out.insert(out.end(), js.begin(), js.end());
  if (with_bin) {
    put_u32(out, static_cast<uint32_t>(bin.size()));
    put_u32(out, kChunkBin);
    out.insert(out.end(), bin.begin(), bin.end());
  }
  return out;
}

void GltfScene::write_with(const std::string& path,
                           const std::map<int, geometry::Mesh>& replacements) const {
  VECSET_CHECK(fs::extension_lower(path) == ".glb", ErrorCode::kUnsupported, "cannot write scene ",
               path, ": a scene is written as glTF binary (.glb)");
  fs::check_not_input(path, {impl_->path});
  const std::vector<uint8_t> bytes = write_glb_with(replacements);
  fs::write_bytes_atomic(path, bytes.data(), bytes.size());
}

}  // namespace vecset::io
