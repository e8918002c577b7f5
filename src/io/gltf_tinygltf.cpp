// glTF through tinygltf (JSON, buffers, data URIs and external files), converted to GltfDoc.
// Images are kept encoded (decoded with stb only when used as baseColor).
#include <Eigen/Geometry>

#include <filesystem>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/gltf_doc.h"
#include "io/mesh_io_parts.h"

#ifdef VECSET_TINYGLTF_IMPLEMENTATION
// No shared libtinygltf: compile its implementation here, without its own stb copy.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#endif
#include <tiny_gltf.h>

namespace vecset::io::detail {

namespace {

// Local transform of a node from its matrix (column-major) or T * R * S (quaternion x, y, z, w).
Eigen::Matrix4d node_transform(const std::vector<double>& matrix,
                               const std::vector<double>& translation,
                               const std::vector<double>& rotation,
                               const std::vector<double>& scale) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = matrix[c * 4 + r];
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

// tinygltf hands an image held in a bufferView to the loader without checking the view against
// its buffer: those bytes are taken in convert() instead, checked; URI images are copied here.
bool keep_encoded(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                  const unsigned char* bytes, int size, void*) {
  if (image->bufferView < 0 && size > 0) image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

int components_of(int type) {
  switch (type) {
    case TINYGLTF_TYPE_SCALAR:
      return 1;
    case TINYGLTF_TYPE_VEC2:
      return 2;
    case TINYGLTF_TYPE_VEC3:
      return 3;
    case TINYGLTF_TYPE_VEC4:
      return 4;
    default:
      return 0;
  }
}

double number(const tinygltf::Value& v, const char* key, double fallback) {
  if (!v.Has(key) || !v.Get(key).IsNumber()) return fallback;
  return v.Get(key).GetNumberAsDouble();
}

void pair(const tinygltf::Value& v, const char* key, double out[2]) {
  if (!v.Has(key) || v.Get(key).ArrayLen() != 2) return;
  for (int k = 0; k < 2; ++k)
    if (v.Get(key).Get(k).IsNumber()) out[k] = v.Get(key).Get(k).GetNumberAsDouble();
}

GltfDoc convert(tinygltf::Model& m, const std::string& what) {
  GltfDoc d;
  for (auto& b : m.buffers) d.buffers.push_back(std::move(b.data));
  for (const auto& v : m.bufferViews)
    d.views.push_back({v.buffer, v.byteOffset, v.byteLength, v.byteStride});
  for (const auto& a : m.accessors) {
    GltfAccessor g;
    g.buffer_view = a.bufferView;
    g.byte_offset = a.byteOffset;
    g.component_type = a.componentType;
    g.normalized = a.normalized;
    g.count = a.count;
    g.components = components_of(a.type);
    if (a.sparse.isSparse) {
      g.sparse_count = a.sparse.count;
      g.sparse_indices_view = a.sparse.indices.bufferView;
      g.sparse_indices_offset = size_t(a.sparse.indices.byteOffset);
      g.sparse_indices_type = a.sparse.indices.componentType;
      g.sparse_values_view = a.sparse.values.bufferView;
      g.sparse_values_offset = size_t(a.sparse.values.byteOffset);
    }
    d.accessors.push_back(g);
  }
  for (const auto& mesh : m.meshes) {
    std::vector<GltfPrimitive> prims;
    for (const auto& p : mesh.primitives) {
      GltfPrimitive g;
      g.attributes = p.attributes;
      g.indices = p.indices;
      g.material = p.material;
      g.mode = p.mode < 0 ? 4 : p.mode;
      g.draco = p.extensions.count("KHR_draco_mesh_compression") > 0;
      prims.push_back(g);
    }
    d.meshes.push_back(prims);
  }
  for (const auto& mat : m.materials) {
    GltfMaterial g;
    const auto& pbr = mat.pbrMetallicRoughness;
    if (pbr.baseColorFactor.size() == 4)
      for (int k = 0; k < 4; ++k) g.base_color[k] = float(pbr.baseColorFactor[k]);
    g.base_color_texture = pbr.baseColorTexture.index;
    g.tex_coord = pbr.baseColorTexture.texCoord;
    auto ext = pbr.baseColorTexture.extensions.find("KHR_texture_transform");
    if (ext != pbr.baseColorTexture.extensions.end() && ext->second.IsObject()) {
      const tinygltf::Value& t = ext->second;
      g.has_transform = true;
      pair(t, "offset", g.offset);
      pair(t, "scale", g.scale);
      g.rotation = number(t, "rotation", 0.0);
      if (t.Has("texCoord")) g.tex_coord = int(number(t, "texCoord", g.tex_coord));
    }
    d.materials.push_back(g);
  }
  for (const auto& t : m.textures) d.texture_sources.push_back(t.source);
  for (size_t i = 0; i < m.images.size(); ++i) {
    tinygltf::Image& im = m.images[i];
    GltfImage g;
    g.uri = im.uri;
    if (im.as_is && im.bufferView >= 0) {
      // tinygltf has checked that the view and its buffer exist, not their extents.
      const GltfBufferView& v = d.views[size_t(im.bufferView)];
      const std::vector<uint8_t>& buf = d.buffers[size_t(v.buffer)];
      VECSET_CHECK(v.byte_offset <= buf.size() && v.byte_length <= buf.size() - v.byte_offset,
                   ErrorCode::kCorrupt, what, ": image ", i, " is in bufferView ", im.bufferView,
                   " (offset ", v.byte_offset, ", length ", v.byte_length,
                   ") which runs past its buffer of ", buf.size(), " bytes");
      g.bytes.assign(buf.begin() + std::ptrdiff_t(v.byte_offset),
                     buf.begin() + std::ptrdiff_t(v.byte_offset + v.byte_length));
    } else if (im.as_is) {
      g.bytes = std::move(im.image);
    } else if (!im.image.empty()) {
      log::warn(what, ": image ", im.uri, " was decoded by tinygltf; ignoring it");
    }
    d.images.push_back(std::move(g));
  }
  for (const auto& n : m.nodes) {
    GltfNode g;
    g.local = node_transform(n.matrix, n.translation, n.rotation, n.scale);
    g.mesh = n.mesh;
    g.children = n.children;
    d.nodes.push_back(g);
  }
  for (const auto& s : m.scenes) d.scenes.push_back(s.nodes);
  d.scene = m.defaultScene;
  d.extensions_required = m.extensionsRequired;
  return d;
}

// tinygltf's file system, for the files a glTF names (buffers and images that are not data
// URIs): only those References allows, never the working folder (where tinygltf looks too),
// regular files of at most fs::kMaxReferencedFileBytes; no path is expanded; nothing is written.
struct FileAccess {
  std::string base;                  // the mesh's folder, absolute, as tinygltf is given it
  const References* refs = nullptr;  // null: nothing outside the bytes is read
  std::string what;
  std::string refused;  // why the first reference that was not read was not
};

// The reference as the file writes it, from the path tinygltf joined it into; false for the
// other places tinygltf looks.
bool reference_of(const FileAccess& a, const std::string& joined, std::string* name) {
  const std::string prefix = !a.base.empty() && a.base.back() == '/' ? a.base : a.base + "/";
  if (a.base.empty() || joined.compare(0, prefix.size(), prefix) != 0) return false;
  *name = joined.substr(prefix.size());
  return true;
}

bool file_exists(const std::string& joined, void* user) {
  auto& a = *static_cast<FileAccess*>(user);
  std::string name;
  if (!a.refs) {
    if (a.refused.empty())
      a.refused = str("'", joined, "' is a file of its own; nothing outside the .glb is read");
    return false;
  }
  if (!reference_of(a, joined, &name)) return false;
  if (!a.refs->follow) {
    a.refs->ignore(name);
    if (a.refused.empty())
      a.refused = str("'", name,
                      "' is a file of its own, and the files a mesh refers to are not read here "
                      "(a .glb that holds its buffers and images is)");
    return false;
  }
  std::string why;
  if (fs::resolve_reference(a.refs->dir, name, &why).empty()) {
    if (a.refused.empty()) a.refused = str("'", name, "' is not read: ", why);
    log::warn(a.what, ": '", name, "' is not read: ", why);
    return false;
  }
  return fs::exists(a.refs->resolve(name, a.what, "file"));
}

bool read_whole_file(std::vector<unsigned char>* out, std::string* err, const std::string& joined,
                     void* user) {
  auto& a = *static_cast<FileAccess*>(user);
  std::string name, why;
  if (!a.refs || !a.refs->follow || !reference_of(a, joined, &name) ||
      fs::resolve_reference(a.refs->dir, name, &why).empty()) {
    *err = "not read";
    return false;
  }
  try {
    *out = fs::read_bytes(a.refs->resolve(name, a.what, "file"), str(a.what, ": '", name, "'"),
                          fs::kMaxReferencedFileBytes);
    return true;
  } catch (const Error& e) {
    if (a.refused.empty()) a.refused = e.what();
    *err = e.what();
    return false;
  }
}

bool write_nothing(std::string*, const std::string&, const std::vector<unsigned char>&, void*) {
  return false;
}

std::string same_path(const std::string& path, void*) {
  return path;
}

void use(tinygltf::TinyGLTF& loader, FileAccess& access) {
  loader.SetImageLoader(&keep_encoded, nullptr);
  tinygltf::FsCallbacks callbacks;
  callbacks.FileExists = &file_exists;
  callbacks.ExpandFilePath = &same_path;
  callbacks.ReadWholeFile = &read_whole_file;
  callbacks.WriteWholeFile = &write_nothing;
  callbacks.user_data = &access;
  loader.SetFsCallbacks(callbacks);
}

void check(bool ok, const std::string& err, const std::string& warn, const FileAccess& access) {
  if (!ok && !access.refused.empty())
    fail(ErrorCode::kInvalidInput, access.what, ": ", access.refused,
         " (tinygltf: ", err.empty() ? std::string("unknown error") : err.substr(0, 200), ")");
  if (!ok)
    fail(ErrorCode::kCorrupt, access.what, ": not a readable glTF 2.0 file (",
         err.empty() ? std::string("unknown error") : err, ")");
  if (!warn.empty()) log::debug(access.what, ": tinygltf: ", warn);
}

}  // namespace

GltfDoc load_with_tinygltf(const std::string& path, const std::string& what,
                           const References& beside) {
  const std::vector<uint8_t> bytes = fs::read_bytes(path, what);
  References refs = beside;
  refs.dir = std::filesystem::path(path).parent_path().string();
  VECSET_CHECK(bytes.size() < (1ull << 32), ErrorCode::kUnsupported, what, ": ", bytes.size(),
               " bytes; glTF files of 4 GiB or more are not read");
  FileAccess access;
  std::error_code ec;
  const auto dir = std::filesystem::absolute(refs.dir.empty() ? "." : refs.dir, ec);
  access.base = (ec ? std::filesystem::path(refs.dir) : dir).lexically_normal().string();
  if (access.base.size() > 1 && access.base.back() == '/') access.base.pop_back();
  access.refs = &refs;
  access.what = what;
  tinygltf::TinyGLTF loader;
  use(loader, access);
  tinygltf::Model model;
  std::string err, warn;
  const bool ok =
      fs::extension_lower(path) == ".glb"
          ? loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                        static_cast<unsigned int>(bytes.size()), access.base)
          : loader.LoadASCIIFromString(&model, &err, &warn,
                                       reinterpret_cast<const char*>(bytes.data()),
                                       static_cast<unsigned int>(bytes.size()), access.base);
  check(ok, err, warn, access);
  return convert(model, what);
}

GltfDoc load_with_tinygltf(const std::vector<uint8_t>& bytes, const std::string& what) {
  FileAccess access;
  access.what = what;
  tinygltf::TinyGLTF loader;
  use(loader, access);
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                              static_cast<unsigned int>(bytes.size()));
  check(ok, err, warn, access);
  return convert(model, what);
}

}  // namespace vecset::io::detail
