// glTF 2.0 reader on top of tinygltf (JSON, buffers and data URIs). Accessors, the scene graph and
// materials are interpreted here; images are kept encoded by tinygltf and decoded with stb only
// when a primitive uses them as baseColor.
#include <Eigen/Geometry>

#include <cmath>
#include <cstring>
#include <functional>
#include <map>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "io/mesh_io_parts.h"

#ifdef VECSET_HAVE_TINYGLTF
#ifdef VECSET_TINYGLTF_IMPLEMENTATION
// No shared libtinygltf: compile its implementation here, without its own stb copy.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#endif
#include <tiny_gltf.h>
#endif

namespace vecset::io {

bool gltf_supported() {
#ifdef VECSET_HAVE_TINYGLTF
  return true;
#else
  return false;
#endif
}

namespace detail {

using geometry::Mesh;
using geometry::Tri;
using geometry::Vec2;
using geometry::Vec3;

#ifndef VECSET_HAVE_TINYGLTF

Mesh read_gltf_file(const std::string& path, const std::string& what) {
  fail(ErrorCode::kUnsupported, what, ": cannot read ", path,
       ": this build has no glTF reader (tinygltf was not found at configure time)");
}
Mesh read_gltf_memory(const std::vector<uint8_t>&, const std::string& what) {
  fail(ErrorCode::kUnsupported, what,
       ": this build has no glTF reader (tinygltf was not found at configure time)");
}

#else

namespace {

// Keeps images encoded; they are decoded on use (normal or occlusion maps never are).
bool keep_encoded(tinygltf::Image* image, const int, std::string*, std::string*, int, int,
                  const unsigned char* bytes, int size, void*) {
  image->image.assign(bytes, bytes + size);
  image->as_is = true;
  return true;
}

int component_size(int type) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_BYTE:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return 1;
    case TINYGLTF_COMPONENT_TYPE_SHORT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT:
      return 2;
    case TINYGLTF_COMPONENT_TYPE_INT:
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT:
    case TINYGLTF_COMPONENT_TYPE_FLOAT:
      return 4;
    default:
      return 0;
  }
}

int type_components(int type) {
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

double read_component(const unsigned char* p, int type, bool normalized) {
  switch (type) {
    case TINYGLTF_COMPONENT_TYPE_FLOAT: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
      return normalized ? p[0] / 255.0 : p[0];
    case TINYGLTF_COMPONENT_TYPE_BYTE: {
      const int8_t v = static_cast<int8_t>(p[0]);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case TINYGLTF_COMPONENT_TYPE_SHORT: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case TINYGLTF_COMPONENT_TYPE_INT: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
  }
  return 0;
}

// A checked view of `count` elements of `elem_size` bytes at `stride` in a buffer view.
const unsigned char* view_data(const tinygltf::Model& m, int view_index, size_t byte_offset,
                               size_t count, size_t elem_size, size_t stride,
                               const std::string& ctx) {
  VECSET_CHECK(view_index >= 0 && size_t(view_index) < m.bufferViews.size(), ErrorCode::kCorrupt,
               ctx, ": bufferView ", view_index, " does not exist");
  const tinygltf::BufferView& view = m.bufferViews[view_index];
  VECSET_CHECK(view.buffer >= 0 && size_t(view.buffer) < m.buffers.size(), ErrorCode::kCorrupt, ctx,
               ": buffer ", view.buffer, " does not exist");
  const tinygltf::Buffer& buffer = m.buffers[view.buffer];
  VECSET_CHECK(view.byteOffset + view.byteLength <= buffer.data.size(), ErrorCode::kCorrupt, ctx,
               ": bufferView ", view_index, " (offset ", view.byteOffset, ", length ",
               view.byteLength, ") runs past its buffer of ", buffer.data.size(), " bytes");
  if (count > 0) {
    const size_t need = byte_offset + (count - 1) * stride + elem_size;
    VECSET_CHECK(need <= view.byteLength, ErrorCode::kCorrupt, ctx, ": ", count, " elements need ",
                 need, " bytes but bufferView ", view_index, " holds ", view.byteLength);
  }
  return buffer.data.data() + view.byteOffset;
}

// Reads accessor `index` as `count x components` doubles (normalized integers mapped to [0, 1] or
// [-1, 1]); sparse substitutions applied.
std::vector<double> read_accessor(const tinygltf::Model& m, int index, int* components,
                                  const std::string& ctx) {
  VECSET_CHECK(index >= 0 && size_t(index) < m.accessors.size(), ErrorCode::kCorrupt, ctx,
               ": accessor ", index, " does not exist");
  const tinygltf::Accessor& a = m.accessors[index];
  const std::string where = str(ctx, " (accessor ", index, ")");
  const int cs = component_size(a.componentType);
  const int nc = type_components(a.type);
  VECSET_CHECK(cs > 0 && nc > 0, ErrorCode::kCorrupt, where, ": unsupported component type ",
               a.componentType, " or type ", a.type);
  *components = nc;
  VECSET_CHECK(a.count <= (size_t(1) << 28), ErrorCode::kCorrupt, where, ": implausible count ",
               a.count);
  std::vector<double> out(a.count * nc, 0.0);
  if (a.bufferView >= 0) {
    const size_t elem = size_t(cs) * nc;
    VECSET_CHECK(size_t(a.bufferView) < m.bufferViews.size(), ErrorCode::kCorrupt, where,
                 ": bufferView ", a.bufferView, " does not exist");
    const size_t declared = m.bufferViews[a.bufferView].byteStride;
    VECSET_CHECK(declared == 0 || declared >= elem, ErrorCode::kCorrupt, where, ": byteStride ",
                 declared, " is smaller than an element (", elem, " bytes)");
    const size_t stride = declared ? declared : elem;
    const unsigned char* base =
        view_data(m, a.bufferView, a.byteOffset, a.count, elem, stride, where) + a.byteOffset;
    for (size_t i = 0; i < a.count; ++i)
      for (int c = 0; c < nc; ++c)
        out[i * nc + c] = read_component(base + i * stride + c * cs, a.componentType, a.normalized);
  }
  if (a.sparse.isSparse && a.sparse.count > 0) {
    const int ics = component_size(a.sparse.indices.componentType);
    VECSET_CHECK(ics > 0, ErrorCode::kCorrupt, where, ": bad sparse index type");
    const unsigned char* idx =
        view_data(m, a.sparse.indices.bufferView, a.sparse.indices.byteOffset, a.sparse.count, ics,
                  ics, where) +
        a.sparse.indices.byteOffset;
    const size_t elem = size_t(cs) * nc;
    const unsigned char* val = view_data(m, a.sparse.values.bufferView, a.sparse.values.byteOffset,
                                         a.sparse.count, elem, elem, where) +
                               a.sparse.values.byteOffset;
    for (int s = 0; s < a.sparse.count; ++s) {
      const double t = read_component(idx + size_t(s) * ics, a.sparse.indices.componentType, false);
      VECSET_CHECK(t >= 0 && t < double(a.count), ErrorCode::kCorrupt, where, ": sparse index ", t,
                   " out of range");
      for (int c = 0; c < nc; ++c)
        out[size_t(t) * nc + c] =
            read_component(val + s * elem + c * cs, a.componentType, a.normalized);
    }
  }
  return out;
}

Eigen::Matrix4d node_matrix(const tinygltf::Node& n) {
  Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
  if (n.matrix.size() == 16) {
    for (int c = 0; c < 4; ++c)
      for (int r = 0; r < 4; ++r) M(r, c) = n.matrix[c * 4 + r];  // column-major
    return M;
  }
  Eigen::Affine3d T = Eigen::Affine3d::Identity();
  if (n.translation.size() == 3)
    T.translate(Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]));
  if (n.rotation.size() == 4)  // glTF quaternion order x, y, z, w
    T.rotate(Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2])
                 .normalized());
  if (n.scale.size() == 3) T.scale(Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]));
  return T.matrix();
}

double number(const tinygltf::Value& v, const char* key, double fallback) {
  if (!v.Has(key) || !v.Get(key).IsNumber()) return fallback;
  return v.Get(key).GetNumberAsDouble();
}

struct Reader {
  const tinygltf::Model& m;
  std::string what;
  std::map<int, std::shared_ptr<Image> > images;  // decoded baseColor images by image index
  std::vector<MeshPart> parts;
  int skipped_modes = 0;

  std::shared_ptr<Image> image(int texture_index) {
    if (texture_index < 0 || size_t(texture_index) >= m.textures.size()) {
      log::warn(what, ": texture ", texture_index, " does not exist; ignoring it");
      return nullptr;
    }
    const int source = m.textures[texture_index].source;
    if (source < 0 || size_t(source) >= m.images.size()) {
      log::warn(what, ": texture ", texture_index,
                " has no usable image source (extension "
                "image formats such as KTX2/WebP are not supported); ignoring it");
      return nullptr;
    }
    auto it = images.find(source);
    if (it != images.end()) return it->second;
    const tinygltf::Image& im = m.images[source];
    std::shared_ptr<Image> decoded;
    if (im.image.empty()) {
      log::warn(what, ": image ", source, " (", im.uri, ") could not be loaded; ignoring it");
    } else if (im.as_is) {
      decoded = decode_image(im.image.data(), im.image.size(), str(what, ": image ", source));
    } else {  // decoded by tinygltf's own loader (not used by this reader, kept for safety)
      VECSET_CHECK(im.bits == 8 && im.component >= 1 && im.component <= 4, ErrorCode::kCorrupt,
                   what, ": image ", source, " has ", im.bits, " bits x ", im.component,
                   " channels");
      decoded = std::make_shared<Image>(im.width, im.height, im.component);
      for (size_t i = 0; i < decoded->data.size(); ++i) decoded->data[i] = im.image[i] / 255.f;
    }
    images[source] = decoded;
    return decoded;
  }

  void primitive(const tinygltf::Primitive& prim, const Eigen::Matrix4d& M, int mesh_index,
                 int prim_index) {
    const std::string ctx = str(what, ": mesh ", mesh_index, " primitive ", prim_index);
    const int mode = prim.mode < 0 ? TINYGLTF_MODE_TRIANGLES : prim.mode;
    if (mode != TINYGLTF_MODE_TRIANGLES && mode != TINYGLTF_MODE_TRIANGLE_STRIP &&
        mode != TINYGLTF_MODE_TRIANGLE_FAN) {
      ++skipped_modes;
      return;
    }
    auto pos_it = prim.attributes.find("POSITION");
    VECSET_CHECK(pos_it != prim.attributes.end(), ErrorCode::kCorrupt, ctx,
                 ": no POSITION attribute");
    int nc = 0;
    const std::vector<double> pos = read_accessor(m, pos_it->second, &nc, ctx + " POSITION");
    VECSET_CHECK(nc == 3, ErrorCode::kCorrupt, ctx, ": POSITION must be VEC3, got ", nc,
                 " components");
    const size_t nv = pos.size() / 3;
    MeshPart part;
    part.vertices.resize(nv);
    const Eigen::Matrix3d L = M.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = M.topRightCorner<3, 1>();
    for (size_t i = 0; i < nv; ++i)
      part.vertices[i] =
          (L * Eigen::Vector3d(pos[i * 3], pos[i * 3 + 1], pos[i * 3 + 2]) + t).cast<float>();

    // Corner list: indices or 0..nv-1.
    std::vector<uint32_t> corners;
    if (prim.indices >= 0) {
      const std::vector<double> idx = read_accessor(m, prim.indices, &nc, ctx + " indices");
      VECSET_CHECK(nc == 1, ErrorCode::kCorrupt, ctx, ": indices must be SCALAR");
      corners.reserve(idx.size());
      for (double v : idx) {
        VECSET_CHECK(v >= 0 && v < double(nv), ErrorCode::kCorrupt, ctx, ": index ", v,
                     " out of range for ", nv, " vertices");
        corners.push_back(static_cast<uint32_t>(v));
      }
    } else {
      corners.resize(nv);
      for (size_t i = 0; i < nv; ++i) corners[i] = static_cast<uint32_t>(i);
    }
    const bool flip = L.determinant() < 0;
    auto add = [&](uint32_t a, uint32_t b, uint32_t c) {
      if (a == b || b == c || a == c) return;  // degenerate strip/fan joints
      if (flip) std::swap(b, c);
      part.faces.emplace_back(int(a), int(b), int(c));
    };
    if (mode == TINYGLTF_MODE_TRIANGLES) {
      VECSET_CHECK(corners.size() % 3 == 0, ErrorCode::kCorrupt, ctx, ": ", corners.size(),
                   " triangle corners is not a multiple of 3");
      for (size_t i = 0; i + 2 < corners.size(); i += 3) {
        uint32_t a = corners[i], b = corners[i + 1], c = corners[i + 2];
        if (flip) std::swap(b, c);
        part.faces.emplace_back(int(a), int(b), int(c));
      }
    } else if (mode == TINYGLTF_MODE_TRIANGLE_STRIP) {
      for (size_t i = 0; i + 2 < corners.size(); ++i) {
        if (i % 2 == 0)
          add(corners[i], corners[i + 1], corners[i + 2]);
        else
          add(corners[i + 1], corners[i], corners[i + 2]);
      }
    } else {
      for (size_t i = 1; i + 1 < corners.size(); ++i) add(corners[0], corners[i], corners[i + 1]);
    }

    // Material.
    int tex_coord = 0;
    tinygltf::Value tex_transform;
    if (prim.material >= 0 && size_t(prim.material) < m.materials.size()) {
      const auto& pbr = m.materials[prim.material].pbrMetallicRoughness;
      if (pbr.baseColorFactor.size() == 4)
        for (int k = 0; k < 4; ++k) part.factor[k] = float(pbr.baseColorFactor[k]);
      if (pbr.baseColorTexture.index >= 0) {
        part.texture = image(pbr.baseColorTexture.index);
        tex_coord = pbr.baseColorTexture.texCoord;
        auto ext = pbr.baseColorTexture.extensions.find("KHR_texture_transform");
        if (ext != pbr.baseColorTexture.extensions.end()) {
          tex_transform = ext->second;
          if (tex_transform.Has("texCoord")) tex_coord = int(number(tex_transform, "texCoord", 0));
        }
      }
    }
    if (part.texture) {
      auto uv_it = prim.attributes.find("TEXCOORD_" + std::to_string(tex_coord));
      if (uv_it != prim.attributes.end()) {
        const std::vector<double> uv = read_accessor(m, uv_it->second, &nc, ctx + " TEXCOORD");
        VECSET_CHECK(nc == 2 && uv.size() / 2 == nv, ErrorCode::kCorrupt, ctx,
                     ": TEXCOORD must be VEC2 with one entry per vertex");
        // KHR_texture_transform: uv' = T * R * S * uv.
        Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
        if (tex_transform.IsObject()) {
          double off[2] = {0, 0}, sc[2] = {1, 1};
          const double rot = number(tex_transform, "rotation", 0.0);
          if (tex_transform.Has("offset") && tex_transform.Get("offset").ArrayLen() == 2)
            for (int k = 0; k < 2; ++k)
              off[k] = tex_transform.Get("offset").Get(k).GetNumberAsDouble();
          if (tex_transform.Has("scale") && tex_transform.Get("scale").ArrayLen() == 2)
            for (int k = 0; k < 2; ++k)
              sc[k] = tex_transform.Get("scale").Get(k).GetNumberAsDouble();
          Eigen::Matrix3d T, R, S;
          T << 1, 0, off[0], 0, 1, off[1], 0, 0, 1;
          R << std::cos(rot), std::sin(rot), 0, -std::sin(rot), std::cos(rot), 0, 0, 0, 1;
          S << sc[0], 0, 0, 0, sc[1], 0, 0, 0, 1;
          K = T * R * S;
        }
        part.uvs.resize(nv);
        for (size_t i = 0; i < nv; ++i) {
          const Eigen::Vector3d q = K * Eigen::Vector3d(uv[i * 2], uv[i * 2 + 1], 1.0);
          part.uvs[i] = Vec2(float(q.x()), float(q.y()));
        }
      }
    }
    auto col_it = prim.attributes.find("COLOR_0");
    if (col_it != prim.attributes.end()) {
      const std::vector<double> col = read_accessor(m, col_it->second, &nc, ctx + " COLOR_0");
      VECSET_CHECK((nc == 3 || nc == 4) && col.size() / nc == nv, ErrorCode::kCorrupt, ctx,
                   ": COLOR_0 must be VEC3 or VEC4 with one entry per vertex");
      part.colors.resize(nv);
      for (size_t i = 0; i < nv; ++i)
        part.colors[i] = Vec3(float(col[i * nc]), float(col[i * nc + 1]), float(col[i * nc + 2]));
    }
    parts.push_back(std::move(part));
  }

  void node(int index, const Eigen::Matrix4d& parent, int depth) {
    VECSET_CHECK(index >= 0 && size_t(index) < m.nodes.size(), ErrorCode::kCorrupt, what, ": node ",
                 index, " does not exist");
    VECSET_CHECK(depth < 256, ErrorCode::kCorrupt, what,
                 ": the node hierarchy is cyclic or deeper "
                 "than 256 levels");
    const tinygltf::Node& n = m.nodes[index];
    const Eigen::Matrix4d M = parent * node_matrix(n);
    if (n.mesh >= 0) {
      VECSET_CHECK(size_t(n.mesh) < m.meshes.size(), ErrorCode::kCorrupt, what, ": node ", index,
                   " refers to mesh ", n.mesh, " which does not exist");
      const auto& prims = m.meshes[n.mesh].primitives;
      for (size_t p = 0; p < prims.size(); ++p) primitive(prims[p], M, n.mesh, int(p));
    }
    for (int c : n.children) node(c, M, depth + 1);
  }

  Mesh run() {
    const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
    if (!m.scenes.empty()) {
      const int s =
          (m.defaultScene >= 0 && size_t(m.defaultScene) < m.scenes.size()) ? m.defaultScene : 0;
      for (int n : m.scenes[s].nodes) node(n, I, 0);
    } else if (!m.nodes.empty()) {
      std::vector<bool> is_child(m.nodes.size(), false);
      for (const auto& n : m.nodes)
        for (int c : n.children)
          if (c >= 0 && size_t(c) < m.nodes.size()) is_child[c] = true;
      for (size_t n = 0; n < m.nodes.size(); ++n)
        if (!is_child[n]) node(int(n), I, 0);
    } else {  // meshes without a node graph
      for (size_t k = 0; k < m.meshes.size(); ++k)
        for (size_t p = 0; p < m.meshes[k].primitives.size(); ++p)
          primitive(m.meshes[k].primitives[p], I, int(k), int(p));
    }
    if (skipped_modes)
      log::warn(what, ": skipped ", skipped_modes, " point or line primitives (not triangles)");
    return merge_parts(std::move(parts), what);
  }
};

Mesh interpret(const tinygltf::Model& model, bool ok, const std::string& err,
               const std::string& warn, const std::string& what) {
  if (!ok)
    fail(ErrorCode::kCorrupt, what, ": not a readable glTF 2.0 file (",
         err.empty() ? std::string("unknown error") : err, ")");
  if (!warn.empty()) log::debug(what, ": tinygltf: ", warn);
  Reader r{model, what, {}, {}, 0};
  return r.run();
}

}  // namespace

Mesh read_gltf_file(const std::string& path, const std::string& what) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keep_encoded, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const bool binary = fs::extension_lower(path) == ".glb";
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path)
                         : loader.LoadASCIIFromFile(&model, &err, &warn, path);
  return interpret(model, ok, err, warn, str(what, " (", path, ")"));
}

Mesh read_gltf_memory(const std::vector<uint8_t>& bytes, const std::string& what) {
  tinygltf::TinyGLTF loader;
  loader.SetImageLoader(&keep_encoded, nullptr);
  tinygltf::Model model;
  std::string err, warn;
  const bool ok = loader.LoadBinaryFromMemory(&model, &err, &warn, bytes.data(),
                                              static_cast<unsigned int>(bytes.size()));
  return interpret(model, ok, err, warn, what);
}

#endif  // VECSET_HAVE_TINYGLTF

}  // namespace detail
}  // namespace vecset::io
