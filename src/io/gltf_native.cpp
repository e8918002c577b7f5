// A glTF 2.0 reader of our own on nlohmann::json, for builds without tinygltf: the .glb container
// (12-byte header, JSON chunk, optional BIN chunk), .gltf JSON, buffers and images from the BIN
// chunk, base64 data URIs or files beside the document. Only the fields mesh reading needs.
#include <Eigen/Geometry>

#include <cctype>
#include <cstring>
#include <limits>
#include <type_traits>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/gltf_doc.h"

namespace vecset::io::detail {

using nlohmann::json;

Eigen::Matrix4d node_transform(const std::vector<double>& matrix,
                               const std::vector<double>& translation,
                               const std::vector<double>& rotation,
                               const std::vector<double>& scale) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = matrix[c * 4 + r];  // column-major
    return M;
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (translation.size() == 3)
    T.translate(Eigen::Vector3d(translation[0], translation[1], translation[2]));
  if (rotation.size() == 4)
    T.rotate(Eigen::Quaterniond(rotation[3], rotation[0], rotation[1], rotation[2]).normalized());
  if (scale.size() == 3) T.scale(Eigen::Vector3d(scale[0], scale[1], scale[2]));
  return T.matrix();
}

namespace {

uint32_t u32(const uint8_t* p) {
  return uint32_t(p[0]) | uint32_t(p[1]) << 8 | uint32_t(p[2]) << 16 | uint32_t(p[3]) << 24;
}

bool decode_base64(const std::string& s, size_t start, std::vector<uint8_t>* out) {
  auto value = [](char c) -> int {
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+' || c == '-') return 62;
    if (c == '/' || c == '_') return 63;
    return -1;
  };
  uint32_t acc = 0;
  int bits = 0;
  for (size_t i = start; i < s.size(); ++i) {
    const char c = s[i];
    if (c == '=') break;
    if (c == '\n' || c == '\r' || c == ' ') continue;
    const int v = value(c);
    if (v < 0) return false;
    acc = (acc << 6) | uint32_t(v);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      out->push_back(uint8_t((acc >> bits) & 0xff));
    }
  }
  return true;
}

std::string url_decode(const std::string& s) {
  std::string out;
  for (size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '%' && i + 2 < s.size() && std::isxdigit(uint8_t(s[i + 1])) &&
        std::isxdigit(uint8_t(s[i + 2]))) {
      out.push_back(char(std::stoi(s.substr(i + 1, 2), nullptr, 16)));
      i += 2;
    } else {
      out.push_back(s[i]);
    }
  }
  return out;
}

// Data URI or external file; false when an external file is absent.
bool load_uri(const std::string& uri, const std::string& base_dir, const std::string& what,
              std::vector<uint8_t>* out) {
  if (uri.rfind("data:", 0) == 0) {
    const size_t comma = uri.find(',');
    VECSET_CHECK(comma != std::string::npos && uri.rfind(";base64", comma) != std::string::npos,
                 ErrorCode::kCorrupt, what, ": unsupported data URI (base64 expected)");
    VECSET_CHECK(decode_base64(uri, comma + 1, out), ErrorCode::kCorrupt, what,
                 ": invalid base64 in a data URI");
    return true;
  }
  if (base_dir.empty()) return false;
  const std::string path = fs::join(base_dir, url_decode(uri));
  if (!fs::exists(path)) return false;
  *out = fs::read_bytes(path, what);
  return true;
}

// An integer field. nlohmann's get<int> / get<size_t> of a floating-point value is a plain cast,
// undefined when the value does not fit: such values are refused here.
template <typename T>
T integer(const json& j) {
  if (j.is_number_float()) {
    const double d = j.get<double>();
    if (!(d > double(std::numeric_limits<T>::min()) - 1 &&
          d < double(std::numeric_limits<T>::max()) + 1))
      throw json::out_of_range::create(
          406, "number " + std::to_string(d) + " does not fit an integer field", &j);
  }
  return j.get<T>();
}

template <typename T>
T get(const json& o, const char* key, T fallback) {
  auto it = o.find(key);
  if (it == o.end() || it->is_null()) return fallback;
  if constexpr (std::is_integral_v<T> && !std::is_same_v<T, bool>)
    return integer<T>(*it);
  else
    return it->get<T>();
}

std::vector<double> numbers(const json& o, const char* key) {
  auto it = o.find(key);
  if (it == o.end()) return {};
  return it->get<std::vector<double>>();
}

const json& array_or_empty(const json& o, const char* key) {
  static const json empty = json::array();
  auto it = o.find(key);
  if (it == o.end()) return empty;
  if (!it->is_array()) fail(ErrorCode::kCorrupt, "glTF: '", key, "' is not an array");
  return *it;
}

int components_of(const std::string& type) {
  if (type == "SCALAR") return 1;
  if (type == "VEC2") return 2;
  if (type == "VEC3") return 3;
  if (type == "VEC4") return 4;
  return 0;
}

GltfDoc parse_json(const json& j, std::vector<uint8_t>* bin, const std::string& base_dir,
                   const std::string& what) {
  GltfDoc d;
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": the glTF JSON is not an object");
  const json& asset = j.at("asset");
  const std::string version = get<std::string>(asset, "version", "");
  VECSET_CHECK(version.rfind("2.", 0) == 0, ErrorCode::kCorrupt, what,
               ": glTF version 2.x expected, found '", version, "'");
  for (const auto& e : array_or_empty(j, "extensionsRequired"))
    d.extensions_required.push_back(e.get<std::string>());

  const json& buffers = array_or_empty(j, "buffers");
  for (size_t i = 0; i < buffers.size(); ++i) {
    const json& b = buffers[i];
    const size_t length = get<size_t>(b, "byteLength", 0);
    std::vector<uint8_t> data;
    if (!b.contains("uri")) {
      VECSET_CHECK(i == 0 && bin, ErrorCode::kCorrupt, what, ": buffer ", i,
                   " has no uri and there is no GLB binary chunk");
      data = std::move(*bin);
    } else {
      const std::string uri = b.at("uri").get<std::string>();
      VECSET_CHECK(load_uri(uri, base_dir, str(what, ": buffer ", i), &data), ErrorCode::kNotFound,
                   what, ": buffer ", i, " refers to '", uri, "', which cannot be found");
    }
    VECSET_CHECK(data.size() >= length, ErrorCode::kCorrupt, what, ": buffer ", i, " holds ",
                 data.size(), " bytes but declares ", length);
    d.buffers.push_back(std::move(data));
  }
  for (const auto& v : array_or_empty(j, "bufferViews"))
    d.views.push_back({integer<int>(v.at("buffer")), get<size_t>(v, "byteOffset", 0),
                       integer<size_t>(v.at("byteLength")), get<size_t>(v, "byteStride", 0)});
  for (const auto& a : array_or_empty(j, "accessors")) {
    GltfAccessor g;
    g.buffer_view = get<int>(a, "bufferView", -1);
    g.byte_offset = get<size_t>(a, "byteOffset", 0);
    g.component_type = integer<int>(a.at("componentType"));
    g.normalized = get<bool>(a, "normalized", false);
    g.count = integer<size_t>(a.at("count"));
    g.components = components_of(a.at("type").get<std::string>());
    if (a.contains("sparse")) {
      const json& s = a.at("sparse");
      g.sparse_count = integer<int>(s.at("count"));
      const json& idx = s.at("indices");
      g.sparse_indices_view = integer<int>(idx.at("bufferView"));
      g.sparse_indices_offset = get<size_t>(idx, "byteOffset", 0);
      g.sparse_indices_type = integer<int>(idx.at("componentType"));
      const json& val = s.at("values");
      g.sparse_values_view = integer<int>(val.at("bufferView"));
      g.sparse_values_offset = get<size_t>(val, "byteOffset", 0);
    }
    d.accessors.push_back(g);
  }
  for (const auto& mesh : array_or_empty(j, "meshes")) {
    std::vector<GltfPrimitive> prims;
    for (const auto& p : array_or_empty(mesh, "primitives")) {
      GltfPrimitive g;
      for (const auto& [name, index] : p.at("attributes").items())
        g.attributes[name] = integer<int>(index);
      g.indices = get<int>(p, "indices", -1);
      g.material = get<int>(p, "material", -1);
      g.mode = get<int>(p, "mode", 4);
      g.draco =
          p.contains("extensions") && p.at("extensions").contains("KHR_draco_mesh_compression");
      prims.push_back(g);
    }
    d.meshes.push_back(prims);
  }
  for (const auto& m : array_or_empty(j, "materials")) {
    GltfMaterial g;
    if (m.contains("pbrMetallicRoughness")) {
      const json& pbr = m.at("pbrMetallicRoughness");
      const std::vector<double> f = numbers(pbr, "baseColorFactor");
      if (f.size() == 4)
        for (int k = 0; k < 4; ++k) g.base_color[k] = float(f[k]);
      if (pbr.contains("baseColorTexture")) {
        const json& t = pbr.at("baseColorTexture");
        g.base_color_texture = integer<int>(t.at("index"));
        g.tex_coord = get<int>(t, "texCoord", 0);
        if (t.contains("extensions") && t.at("extensions").contains("KHR_texture_transform")) {
          const json& x = t.at("extensions").at("KHR_texture_transform");
          g.has_transform = true;
          const std::vector<double> off = numbers(x, "offset"), sc = numbers(x, "scale");
          if (off.size() == 2) g.offset[0] = off[0], g.offset[1] = off[1];
          if (sc.size() == 2) g.scale[0] = sc[0], g.scale[1] = sc[1];
          g.rotation = get<double>(x, "rotation", 0.0);
          g.tex_coord = get<int>(x, "texCoord", g.tex_coord);
        }
      }
    }
    d.materials.push_back(g);
  }
  for (const auto& t : array_or_empty(j, "textures"))
    d.texture_sources.push_back(get<int>(t, "source", -1));
  const json& images = array_or_empty(j, "images");
  for (size_t i = 0; i < images.size(); ++i) {
    const json& im = images[i];
    GltfImage g;
    if (im.contains("bufferView")) {
      const int v = integer<int>(im.at("bufferView"));
      VECSET_CHECK(v >= 0 && size_t(v) < d.views.size(), ErrorCode::kCorrupt, what, ": image ", i,
                   " refers to bufferView ", v, " which does not exist");
      const GltfBufferView& view = d.views[v];
      VECSET_CHECK(view.buffer >= 0 && size_t(view.buffer) < d.buffers.size() &&
                       view.byte_offset <= d.buffers[view.buffer].size() &&
                       view.byte_length <= d.buffers[view.buffer].size() - view.byte_offset,
                   ErrorCode::kCorrupt, what, ": image ", i, " lies outside its buffer");
      const uint8_t* p = d.buffers[view.buffer].data() + view.byte_offset;
      g.bytes.assign(p, p + view.byte_length);
    } else if (im.contains("uri")) {
      g.uri = im.at("uri").get<std::string>();
      if (!load_uri(g.uri, base_dir, str(what, ": image ", i), &g.bytes)) g.bytes.clear();
    }
    d.images.push_back(std::move(g));
  }
  for (const auto& n : array_or_empty(j, "nodes")) {
    GltfNode g;
    g.local = node_transform(numbers(n, "matrix"), numbers(n, "translation"),
                             numbers(n, "rotation"), numbers(n, "scale"));
    g.mesh = get<int>(n, "mesh", -1);
    for (const auto& c : array_or_empty(n, "children")) g.children.push_back(integer<int>(c));
    d.nodes.push_back(g);
  }
  for (const auto& s : array_or_empty(j, "scenes")) {
    std::vector<int> roots;
    for (const auto& n : array_or_empty(s, "nodes")) roots.push_back(integer<int>(n));
    d.scenes.push_back(roots);
  }
  d.scene = get<int>(j, "scene", -1);
  return d;
}

}  // namespace

GltfDoc parse_gltf(const std::vector<uint8_t>& bytes, const std::string& base_dir,
                   const std::string& what) {
  try {
    if (bytes.size() >= 4 && u32(bytes.data()) == 0x46546C67) {  // "glTF"
      VECSET_CHECK(bytes.size() >= 20, ErrorCode::kCorrupt, what, ": truncated GLB header");
      VECSET_CHECK(u32(&bytes[4]) == 2, ErrorCode::kCorrupt, what, ": GLB version ", u32(&bytes[4]),
                   ", expected 2");
      const size_t total = u32(&bytes[8]);
      VECSET_CHECK(total <= bytes.size(), ErrorCode::kCorrupt, what, ": the GLB declares ", total,
                   " bytes but the file has ", bytes.size(), " (truncated?)");
      const size_t json_len = u32(&bytes[12]);
      VECSET_CHECK(u32(&bytes[16]) == 0x4E4F534A && 20 + json_len <= total, ErrorCode::kCorrupt,
                   what, ": the first GLB chunk is not a complete JSON chunk");
      const json j = json::parse(bytes.begin() + 20, bytes.begin() + 20 + json_len);
      std::vector<uint8_t> bin;
      size_t off = 20 + ((json_len + 3) & ~size_t(3));
      bool have_bin = false;
      if (off + 8 <= total) {
        const size_t bin_len = u32(&bytes[off]);
        if (u32(&bytes[off + 4]) == 0x004E4942) {
          VECSET_CHECK(off + 8 + bin_len <= total, ErrorCode::kCorrupt, what,
                       ": the GLB binary chunk runs past the end of the file");
          bin.assign(bytes.begin() + off + 8, bytes.begin() + off + 8 + bin_len);
          have_bin = true;
        }
      }
      return parse_json(j, have_bin ? &bin : nullptr, base_dir, what);
    }
    const json j = json::parse(bytes.begin(), bytes.end());
    return parse_json(j, nullptr, base_dir, what);
  } catch (const json::exception& e) {
    fail(ErrorCode::kCorrupt, what, ": not a readable glTF 2.0 file (", e.what(), ")");
  }
}

}  // namespace vecset::io::detail
