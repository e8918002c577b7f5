// glTF 2.0 interpretation: accessors (checked against their buffers), the scene graph, triangle
// primitives and baseColor materials, from a GltfDoc read by tinygltf (io/gltf_tinygltf.cpp).
#include <Eigen/Geometry>

#include <cmath>
#include <cstring>
#include <map>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/gltf_doc.h"
#include "io/mesh_io.h"
#include "io/mesh_io_parts.h"

namespace vecset::io {

bool gltf_supported() {
  return true;
}  // tinygltf is in every build

namespace detail {

using geometry::Mesh;
using geometry::Tri;
using geometry::Vec2;
using geometry::Vec3;

namespace {

constexpr int kByte = 5120, kUByte = 5121, kShort = 5122, kUShort = 5123, kInt = 5124, kUInt = 5125,
              kFloat = 5126;
constexpr int kTriangles = 4, kStrip = 5, kFan = 6;

int component_size(int type) {
  switch (type) {
    case kByte:
    case kUByte:
      return 1;
    case kShort:
    case kUShort:
      return 2;
    case kInt:
    case kUInt:
    case kFloat:
      return 4;
    default:
      return 0;
  }
}

double read_component(const uint8_t* p, int type, bool normalized) {
  switch (type) {
    case kFloat: {
      float f;
      std::memcpy(&f, p, 4);
      return f;
    }
    case kUByte:
      return normalized ? p[0] / 255.0 : p[0];
    case kByte: {
      const int8_t v = static_cast<int8_t>(p[0]);
      return normalized ? std::max(v / 127.0, -1.0) : v;
    }
    case kUShort: {
      uint16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? v / 65535.0 : v;
    }
    case kShort: {
      int16_t v;
      std::memcpy(&v, p, 2);
      return normalized ? std::max(v / 32767.0, -1.0) : v;
    }
    case kUInt: {
      uint32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
    case kInt: {
      int32_t v;
      std::memcpy(&v, p, 4);
      return v;
    }
  }
  return 0;
}

// A checked pointer to `count` elements of `elem_size` bytes at `stride`, `byte_offset` into a
// view.
const uint8_t* view_data(const GltfDoc& d, int view_index, size_t byte_offset, size_t count,
                         size_t elem_size, size_t stride, const std::string& ctx) {
  VECSET_CHECK(view_index >= 0 && size_t(view_index) < d.views.size(), ErrorCode::kCorrupt, ctx,
               ": bufferView ", view_index, " does not exist");
  const GltfBufferView& view = d.views[view_index];
  VECSET_CHECK(view.buffer >= 0 && size_t(view.buffer) < d.buffers.size(), ErrorCode::kCorrupt, ctx,
               ": buffer ", view.buffer, " does not exist");
  const std::vector<uint8_t>& buffer = d.buffers[view.buffer];
  // Checked without overflow: offsets, lengths and strides come from the file as 64-bit values.
  VECSET_CHECK(
      view.byte_offset <= buffer.size() && view.byte_length <= buffer.size() - view.byte_offset,
      ErrorCode::kCorrupt, ctx, ": bufferView ", view_index, " (offset ", view.byte_offset,
      ", length ", view.byte_length, ") runs past its buffer of ", buffer.size(), " bytes");
  if (count == 0) return buffer.data() + view.byte_offset;
  const size_t len = view.byte_length;
  const bool fits = byte_offset <= len && elem_size <= len - byte_offset &&
                    (count == 1 || stride <= (len - byte_offset - elem_size) / (count - 1));
  VECSET_CHECK(fits, ErrorCode::kCorrupt, ctx, ": ", count, " elements of ", elem_size,
               " bytes at stride ", stride, " from offset ", byte_offset,
               " do not fit in bufferView ", view_index, " of ", len, " bytes");
  return buffer.data() + view.byte_offset + byte_offset;
}

// Accessor `index` as count x components doubles (normalized integers mapped to [0, 1] or
// [-1, 1]), sparse substitutions applied.
std::vector<double> read_accessor(const GltfDoc& d, int index, int* components,
                                  const std::string& ctx) {
  VECSET_CHECK(index >= 0 && size_t(index) < d.accessors.size(), ErrorCode::kCorrupt, ctx,
               ": accessor ", index, " does not exist");
  const GltfAccessor& a = d.accessors[index];
  const std::string where = str(ctx, " (accessor ", index, ")");
  const int cs = component_size(a.component_type);
  const int nc = a.components;
  VECSET_CHECK(cs > 0 && nc > 0, ErrorCode::kCorrupt, where, ": unsupported component type ",
               a.component_type, " or element type");
  VECSET_CHECK(a.count <= (size_t(1) << 28), ErrorCode::kCorrupt, where, ": implausible count ",
               a.count);
  *components = nc;
  std::vector<double> out(a.count * nc, 0.0);
  const size_t elem = size_t(cs) * nc;
  if (a.buffer_view >= 0) {
    VECSET_CHECK(size_t(a.buffer_view) < d.views.size(), ErrorCode::kCorrupt, where,
                 ": bufferView ", a.buffer_view, " does not exist");
    const size_t declared = d.views[a.buffer_view].byte_stride;
    VECSET_CHECK(declared == 0 || declared >= elem, ErrorCode::kCorrupt, where, ": byteStride ",
                 declared, " is smaller than an element (", elem, " bytes)");
    const size_t stride = declared ? declared : elem;
    const uint8_t* base = view_data(d, a.buffer_view, a.byte_offset, a.count, elem, stride, where);
    for (size_t i = 0; i < a.count; ++i)
      for (int c = 0; c < nc; ++c)
        out[i * nc + c] =
            read_component(base + i * stride + c * cs, a.component_type, a.normalized);
  }
  if (a.sparse_count > 0) {
    const int ics = component_size(a.sparse_indices_type);
    VECSET_CHECK(ics > 0, ErrorCode::kCorrupt, where, ": bad sparse index type");
    const uint8_t* idx = view_data(d, a.sparse_indices_view, a.sparse_indices_offset,
                                   a.sparse_count, ics, ics, where);
    const uint8_t* val = view_data(d, a.sparse_values_view, a.sparse_values_offset, a.sparse_count,
                                   elem, elem, where);
    for (int s = 0; s < a.sparse_count; ++s) {
      const double t = read_component(idx + size_t(s) * ics, a.sparse_indices_type, false);
      VECSET_CHECK(t >= 0 && t < double(a.count), ErrorCode::kCorrupt, where, ": sparse index ", t,
                   " out of range");
      for (int c = 0; c < nc; ++c)
        out[size_t(t) * nc + c] =
            read_component(val + s * elem + c * cs, a.component_type, a.normalized);
    }
  }
  return out;
}

struct Reader {
  const GltfDoc& d;
  std::string what;
  std::map<int, std::shared_ptr<Image>> images;  // decoded baseColor images by image index
  std::vector<MeshPart> parts;
  int skipped_modes = 0;
  // Nodes already read. glTF's nodes form trees (a node has at most one parent and a scene lists
  // roots only), so a second visit is a corrupt file; without this check a 1.5 KB file of 40 nodes
  // each listing the next twice would take 2^40 visits.
  std::vector<char> visited = {};

  std::shared_ptr<Image> image(int texture_index) {
    if (texture_index < 0 || size_t(texture_index) >= d.texture_sources.size()) {
      log::warn(what, ": texture ", texture_index, " does not exist; ignoring it");
      return nullptr;
    }
    const int source = d.texture_sources[texture_index];
    if (source < 0 || size_t(source) >= d.images.size()) {
      log::warn(what, ": texture ", texture_index,
                " has no usable image source (extension "
                "image formats such as KTX2/WebP are not supported); ignoring it");
      return nullptr;
    }
    auto it = images.find(source);
    if (it != images.end()) return it->second;
    const GltfImage& im = d.images[source];
    std::shared_ptr<Image> decoded;
    if (im.bytes.empty())
      log::warn(what, ": image ", source, " (", im.uri, ") could not be loaded; ignoring it");
    else
      decoded = decode_image(im.bytes.data(), im.bytes.size(), str(what, ": image ", source));
    images[source] = decoded;
    return decoded;
  }

  void primitive(const GltfPrimitive& prim, const Eigen::Matrix4d& M, int mesh_index,
                 int prim_index) {
    const std::string ctx = str(what, ": mesh ", mesh_index, " primitive ", prim_index);
    VECSET_CHECK(!prim.draco, ErrorCode::kUnsupported, ctx,
                 ": KHR_draco_mesh_compression is not supported (re-export it uncompressed)");
    const int mode = prim.mode;
    if (mode != kTriangles && mode != kStrip && mode != kFan) {
      ++skipped_modes;
      return;
    }
    auto pos_it = prim.attributes.find("POSITION");
    VECSET_CHECK(pos_it != prim.attributes.end(), ErrorCode::kCorrupt, ctx,
                 ": no POSITION attribute");
    int nc = 0;
    const std::vector<double> pos = read_accessor(d, pos_it->second, &nc, ctx + " POSITION");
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
      const std::vector<double> idx = read_accessor(d, prim.indices, &nc, ctx + " indices");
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
    // A mirroring node transform turns counter-clockwise faces clockwise: swap two corners.
    const bool flip = L.determinant() < 0;
    auto add = [&](uint32_t a, uint32_t b, uint32_t c, bool skip_degenerate) {
      if (skip_degenerate && (a == b || b == c || a == c)) return;  // strip/fan joints
      if (flip) std::swap(b, c);
      part.faces.emplace_back(int(a), int(b), int(c));
    };
    if (mode == kTriangles) {
      VECSET_CHECK(corners.size() % 3 == 0, ErrorCode::kCorrupt, ctx, ": ", corners.size(),
                   " triangle corners is not a multiple of 3");
      for (size_t i = 0; i + 2 < corners.size(); i += 3)
        add(corners[i], corners[i + 1], corners[i + 2], false);
    } else if (mode == kStrip) {
      for (size_t i = 0; i + 2 < corners.size(); ++i) {
        if (i % 2 == 0)
          add(corners[i], corners[i + 1], corners[i + 2], true);
        else
          add(corners[i + 1], corners[i], corners[i + 2], true);
      }
    } else {
      for (size_t i = 1; i + 1 < corners.size(); ++i)
        add(corners[0], corners[i], corners[i + 1], true);
    }

    // Material: baseColorFactor, baseColorTexture with its texCoord set and transform.
    const GltfMaterial* mat = nullptr;
    if (prim.material >= 0 && size_t(prim.material) < d.materials.size())
      mat = &d.materials[prim.material];
    else if (prim.material >= 0)
      log::warn(ctx, ": material ", prim.material, " does not exist; using white");
    if (mat) {
      part.factor = mat->base_color;
      if (mat->base_color_texture >= 0) part.texture = image(mat->base_color_texture);
    }
    if (part.texture) {
      auto uv_it = prim.attributes.find("TEXCOORD_" + std::to_string(mat->tex_coord));
      if (uv_it != prim.attributes.end()) {
        const std::vector<double> uv = read_accessor(d, uv_it->second, &nc, ctx + " TEXCOORD");
        VECSET_CHECK(nc == 2 && uv.size() / 2 == nv, ErrorCode::kCorrupt, ctx,
                     ": TEXCOORD must be VEC2 with one entry per vertex");
        // KHR_texture_transform: uv' = T * R * S * uv.
        Eigen::Matrix3d K = Eigen::Matrix3d::Identity();
        if (mat->has_transform) {
          const double c = std::cos(mat->rotation), s = std::sin(mat->rotation);
          Eigen::Matrix3d T, R, S;
          T << 1, 0, mat->offset[0], 0, 1, mat->offset[1], 0, 0, 1;
          R << c, s, 0, -s, c, 0, 0, 0, 1;
          S << mat->scale[0], 0, 0, 0, mat->scale[1], 0, 0, 0, 1;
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
      const std::vector<double> col = read_accessor(d, col_it->second, &nc, ctx + " COLOR_0");
      VECSET_CHECK((nc == 3 || nc == 4) && col.size() / nc == nv, ErrorCode::kCorrupt, ctx,
                   ": COLOR_0 must be VEC3 or VEC4 with one entry per vertex");
      part.colors.resize(nv);
      for (size_t i = 0; i < nv; ++i)
        part.colors[i] = Vec3(float(col[i * nc]), float(col[i * nc + 1]), float(col[i * nc + 2]));
    }
    parts.push_back(std::move(part));
  }

  void node(int index, const Eigen::Matrix4d& parent, int depth) {
    VECSET_CHECK(index >= 0 && size_t(index) < d.nodes.size(), ErrorCode::kCorrupt, what, ": node ",
                 index, " does not exist");
    VECSET_CHECK(depth < 256, ErrorCode::kCorrupt, what,
                 ": the node hierarchy is cyclic or deeper than 256 levels");
    if (visited.size() != d.nodes.size()) visited.assign(d.nodes.size(), 0);
    VECSET_CHECK(!visited[size_t(index)], ErrorCode::kCorrupt, what, ": node ", index,
                 " is reached twice (glTF nodes form trees: one parent each, scenes list roots)");
    visited[size_t(index)] = 1;
    const GltfNode& n = d.nodes[index];
    const Eigen::Matrix4d M = parent * n.local;
    if (n.mesh >= 0) {
      VECSET_CHECK(size_t(n.mesh) < d.meshes.size(), ErrorCode::kCorrupt, what, ": node ", index,
                   " refers to mesh ", n.mesh, " which does not exist");
      const auto& prims = d.meshes[n.mesh];
      for (size_t p = 0; p < prims.size(); ++p) primitive(prims[p], M, n.mesh, int(p));
    }
    for (int c : n.children) node(c, M, depth + 1);
  }

  Mesh run() {
    for (const auto& ext : d.extensions_required)
      if (ext == "KHR_draco_mesh_compression" || ext == "EXT_meshopt_compression")
        fail(ErrorCode::kUnsupported, what, ": the file requires ", ext,
             ", which this reader does not decode (re-export it uncompressed)");
    const Eigen::Matrix4d I = Eigen::Matrix4d::Identity();
    if (!d.scenes.empty()) {
      const int s = (d.scene >= 0 && size_t(d.scene) < d.scenes.size()) ? d.scene : 0;
      for (int n : d.scenes[s]) node(n, I, 0);
    } else if (!d.nodes.empty()) {
      std::vector<bool> is_child(d.nodes.size(), false);
      for (const auto& n : d.nodes)
        for (int c : n.children)
          if (c >= 0 && size_t(c) < d.nodes.size()) is_child[c] = true;
      for (size_t n = 0; n < d.nodes.size(); ++n)
        if (!is_child[n]) node(int(n), I, 0);
    } else {  // meshes without a node graph
      for (size_t k = 0; k < d.meshes.size(); ++k)
        for (size_t p = 0; p < d.meshes[k].size(); ++p)
          primitive(d.meshes[k][p], I, int(k), int(p));
    }
    if (skipped_modes)
      log::warn(what, ": skipped ", skipped_modes, " point or line primitives (not triangles)");
    return merge_parts(std::move(parts), what);
  }
};

}  // namespace

Mesh gltf_to_mesh(const GltfDoc& doc, const std::string& what) {
  Reader r{doc, what, {}, {}, 0};
  return r.run();
}

Mesh read_gltf_file(const std::string& path, const std::string& what, const References& refs) {
  const std::string named = str(what, " (", path, ")");
  return gltf_to_mesh(load_with_tinygltf(path, named, refs), named);
}

Mesh read_gltf_memory(const std::vector<uint8_t>& bytes, const std::string& what) {
  return gltf_to_mesh(load_with_tinygltf(bytes, what), what);
}

}  // namespace detail
}  // namespace vecset::io
