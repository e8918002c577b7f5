// Mesh reading dispatch, merging of parts (with texture atlas packing) and the PLY/OBJ writers.
// The glTF reader and writer live in gltf_read.cpp / gltf_write.cpp, assimp in assimp_read.cpp.
#include "io/mesh_io.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>
#include <tuple>

#define STB_RECT_PACK_IMPLEMENTATION
#include <stb_rect_pack.h>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/mesh_io_parts.h"

namespace vecset::io {

using geometry::Mesh;
using geometry::Tri;
using geometry::Vec2;
using geometry::Vec3;

namespace detail {

std::shared_ptr<Image> decode_image(const uint8_t* data, size_t size, const std::string& what) {
  return std::make_shared<Image>(vecset::decode_image(data, size, what));
}

void References::ignore(const std::string& name) const {
  if (!ignored || std::find(ignored->begin(), ignored->end(), name) != ignored->end()) return;
  ignored->push_back(name);
}

std::string References::resolve(const std::string& name, const std::string& what, const char* kind,
                                const std::string& sub) const {
  if (!follow) {
    ignore(name);
    return "";
  }
  std::string why;
  const std::string path = fs::resolve_reference(
      dir, sub.empty() || name.empty() ? name : (std::filesystem::path(sub) / name).string(), &why);
  if (path.empty()) log::warn(what, ": ", kind, " '", name, "' is not read: ", why);
  return path;
}

namespace {

constexpr int kAtlasPad = 2;   // texels of wrap-around padding around each tile
constexpr int kSolidTile = 4;  // size of the tile of an untextured part
constexpr int kMaxAtlasSide = 16384;

bool same_factor(const Eigen::Vector4f& a, const Eigen::Vector4f& b) {
  return a == b;
}

// Vertex colours that are all white carry no information (some exporters always write them).
bool trivial_colors(const std::vector<Vec3>& colors) {
  for (const auto& c : colors)
    if ((c - Vec3(1, 1, 1)).cwiseAbs().maxCoeff() > 0.5f / 255.f) return false;
  return true;
}

void append(Mesh& out, const MeshPart& p) {
  const int base = static_cast<int>(out.vertices.size());
  out.vertices.insert(out.vertices.end(), p.vertices.begin(), p.vertices.end());
  for (const auto& f : p.faces) out.faces.push_back(f + Tri::Constant(base));
}

Mesh bake_vertex_colors(const std::vector<MeshPart>& parts) {
  Mesh out;
  for (const auto& p : parts) {
    append(out, p);
    for (size_t i = 0; i < p.vertices.size(); ++i) {
      Vec3 c = p.factor.head<3>();
      if (!p.colors.empty()) c = c.cwiseProduct(p.colors[i]);
      if (p.texture) c = c.cwiseProduct(geometry::sample_texture(*p.texture, p.uvs[i]));
      out.colors.push_back(c);
    }
  }
  return out;
}

struct Tile {
  const Image* image = nullptr;  // null: solid tile of `factor`
  Eigen::Vector4f factor{1, 1, 1, 1};
  int w = kSolidTile, h = kSolidTile;
  int x = 0, y = 0;  // top-left of the padded tile in the atlas
};

// Packs the parts' images into one atlas; false when some part cannot be represented.
bool build_atlas(const std::vector<MeshPart>& parts, Mesh& out) {
  std::vector<Tile> tiles;
  std::vector<int> tile_of(parts.size());
  std::vector<Vec2> shift(parts.size(), Vec2(0, 0));
  int channels = 3;
  for (size_t i = 0; i < parts.size(); ++i) {
    const MeshPart& p = parts[i];
    if (!p.texture && !p.colors.empty()) return false;  // vertex colours cannot go in an atlas
    if (p.texture && !p.colors.empty()) return false;   // COLOR_0 would multiply the texture
    if (p.texture) {
      if (p.texture->channels == 4) channels = 4;
      // One integer period of UVs per part (with a margin the padding covers).
      const float mu = 1.f / p.texture->width, mv = 1.f / p.texture->height;
      Vec2 lo = p.uvs.front(), hi = p.uvs.front();
      for (const auto& uv : p.uvs) {
        lo = lo.cwiseMin(uv);
        hi = hi.cwiseMax(uv);
      }
      if (!lo.allFinite() || !hi.allFinite()) return false;
      const Vec2 s(std::floor(lo.x() + mu), std::floor(lo.y() + mv));
      if (hi.x() - s.x() > 1.f + mu || hi.y() - s.y() > 1.f + mv) return false;
      shift[i] = s;
    }
    int found = -1;
    for (size_t t = 0; t < tiles.size(); ++t)
      if (tiles[t].image == p.texture.get() && same_factor(tiles[t].factor, p.factor))
        found = static_cast<int>(t);
    if (found < 0) {
      Tile t;
      t.image = p.texture.get();
      t.factor = p.factor;
      if (t.image) {
        t.w = t.image->width;
        t.h = t.image->height;
      }
      tiles.push_back(t);
      found = static_cast<int>(tiles.size()) - 1;
    }
    tile_of[i] = found;
  }
  // stb_rect_pack's skyline packer (bottom-left) into the width a square of the tiles' area would
  // have, in place of the shelf packer (tallest first) of our own: over 200 random sets each of
  // 2-40 tiles (4 to 2048 texels a side) its atlas was smaller in 13 (3 tiles) to 199 (40 tiles)
  // sets, larger in at most 5, and fuller on average (8 tiles: 74.0% vs 70.6%, 16: 76.8% vs 68.2%,
  // 40: 87.5% vs 75.5%); with two tiles both gave the same atlas.
  double area = 0;
  int widest = 0;
  for (const auto& t : tiles) {
    area += double(t.w + 2 * kAtlasPad) * (t.h + 2 * kAtlasPad);
    widest = std::max(widest, t.w + 2 * kAtlasPad);
  }
  const int W = std::max(widest, static_cast<int>(std::ceil(std::sqrt(area))));
  if (W > kMaxAtlasSide) return false;
  std::vector<stbrp_rect> rects(tiles.size());
  for (size_t i = 0; i < tiles.size(); ++i) {
    rects[i].id = static_cast<int>(i);
    rects[i].w = tiles[i].w + 2 * kAtlasPad;
    rects[i].h = tiles[i].h + 2 * kAtlasPad;
  }
  std::vector<stbrp_node> nodes(static_cast<size_t>(W));
  stbrp_context packer;
  stbrp_init_target(&packer, W, kMaxAtlasSide, nodes.data(), W);
  if (!stbrp_pack_rects(&packer, rects.data(), static_cast<int>(rects.size()))) return false;
  int H = 0;
  for (const auto& r : rects) {
    tiles[size_t(r.id)].x = r.x;
    tiles[size_t(r.id)].y = r.y;
    H = std::max(H, r.y + r.h);
  }

  auto atlas = std::make_shared<Image>(W, H, channels, 0.f);
  for (const auto& t : tiles) {
    for (int ty = -kAtlasPad; ty < t.h + kAtlasPad; ++ty)
      for (int tx = -kAtlasPad; tx < t.w + kAtlasPad; ++tx) {
        const int ax = t.x + kAtlasPad + tx, ay = t.y + kAtlasPad + ty;
        float rgba[4] = {t.factor[0], t.factor[1], t.factor[2], t.factor[3]};
        if (t.image) {
          const Image& im = *t.image;
          const int sx = ((tx % im.width) + im.width) % im.width;
          const int sy = ((ty % im.height) + im.height) % im.height;
          for (int k = 0; k < 3; ++k) rgba[k] *= im.at(sx, sy, im.channels >= 3 ? k : 0);
          if (im.channels == 4) rgba[3] *= im.at(sx, sy, 3);
        }
        for (int k = 0; k < channels; ++k) atlas->at(ax, ay, k) = rgba[k];
      }
  }
  for (size_t i = 0; i < parts.size(); ++i) {
    const MeshPart& p = parts[i];
    const Tile& t = tiles[tile_of[i]];
    append(out, p);
    const float ox = float(t.x + kAtlasPad), oy = float(t.y + kAtlasPad);
    if (p.texture) {
      for (const auto& uv : p.uvs) {
        const Vec2 r = uv - shift[i];
        out.uvs.emplace_back((ox + r.x() * t.w) / W, (oy + r.y() * t.h) / H);
      }
    } else {
      const Vec2 centre((ox + 0.5f * t.w) / W, (oy + 0.5f * t.h) / H);
      out.uvs.insert(out.uvs.end(), p.vertices.size(), centre);
    }
  }
  out.texture = atlas;
  return true;
}

}  // namespace

Mesh merge_parts(std::vector<MeshPart> parts, const std::string& what) {
  // Drop empty parts; drop all-white vertex colours; a texture needs one UV per vertex.
  std::vector<MeshPart> kept;
  for (auto& p : parts) {
    if (p.faces.empty() || p.vertices.empty()) continue;
    if (!p.colors.empty() && (p.colors.size() != p.vertices.size() || trivial_colors(p.colors)))
      p.colors.clear();
    if (p.texture && p.uvs.size() != p.vertices.size()) {
      log::warn(what,
                ": a primitive has a baseColor texture but no texture coordinates; using "
                "its baseColorFactor");
      p.texture.reset();
    }
    if (!p.texture) p.uvs.clear();
    kept.push_back(std::move(p));
  }
  Mesh out;
  if (kept.empty()) return out;

  bool any_texture = false, uniform_texture = true, uniform_plain = true;
  for (const auto& p : kept) {
    any_texture |= static_cast<bool>(p.texture);
    uniform_texture &= p.texture && p.texture == kept[0].texture && p.factor == kept[0].factor;
    uniform_plain &= !p.texture && p.colors.empty() && p.factor == kept[0].factor;
  }

  if (!any_texture) {
    if (uniform_plain) {
      for (const auto& p : kept) append(out, p);
      out.base_color = kept[0].factor;
      return out;
    }
    return bake_vertex_colors(kept);
  }
  if (uniform_texture) {
    bool all_colors = true;
    for (const auto& p : kept) all_colors &= !p.colors.empty();
    for (const auto& p : kept) {
      append(out, p);
      out.uvs.insert(out.uvs.end(), p.uvs.begin(), p.uvs.end());
      if (all_colors) out.colors.insert(out.colors.end(), p.colors.begin(), p.colors.end());
    }
    out.texture = kept[0].texture;
    out.base_color = kept[0].factor;
    return out;
  }
  if (build_atlas(kept, out)) {
    log::debug(what, ": packed ", kept.size(), " primitives into a ", out.texture->width, "x",
               out.texture->height, " texture atlas");
    return out;
  }
  log::warn(what,
            ": the primitives' textures cannot share one atlas (UVs repeat the texture or "
            "vertex colours are mixed with textures); baking them to vertex colours");
  return bake_vertex_colors(kept);
}

}  // namespace detail

namespace {

std::string supported_list() {
  return ".glb, .gltf, .obj, .ply, .stl, .off";
}

}  // namespace

bool assimp_supported() {
#ifdef VECSET_HAVE_ASSIMP
  return true;
#else
  return false;
#endif
}

Mesh read_mesh(const std::string& path, const std::string& what, const MeshReadOptions& options) {
  const std::string ext = fs::extension_lower(path);
  const bool gltf = ext == ".glb" || ext == ".gltf";
  const bool other = ext == ".obj" || ext == ".ply" || ext == ".stl" || ext == ".off";
  if (!gltf && !other)
    fail(ErrorCode::kUnsupported, what, ": unsupported mesh format '", ext, "' of ", path,
         " (supported: ", supported_list(), ")");
  fs::require_file(path, what);
  detail::References refs;
  refs.follow = options.external_references;
  refs.ignored = options.ignored;
  Mesh mesh;
  if (gltf)
    mesh = detail::read_gltf_file(path, what, refs);
  else if (ext == ".ply")
    // Our own reader, also where assimp is present: assimp 5.2's PLY loader crashed or hung on 38
    // of 80 mutated PLY files (docs/robustness.md), ours on none.
    mesh = detail::read_ply_native(path, str(what, " (", path, ")"));
  else if (assimp_supported() || ext != ".obj")
    mesh = detail::read_assimp_file(path, what, refs);
  else
    mesh = detail::read_obj_native(path, str(what, " (", path, ")"), refs);
  geometry::validate(mesh, str(what, " (", path, ")"));
  return mesh;
}

Mesh read_glb_bytes(const std::vector<uint8_t>& bytes, const std::string& what) {
  Mesh mesh = detail::read_gltf_memory(bytes, what);
  geometry::validate(mesh, what);
  return mesh;
}

namespace {

uint8_t to_u8(float v) {
  if (!(v == v)) v = 0.f;
  return static_cast<uint8_t>(std::lround(std::clamp(v, 0.f, 1.f) * 255.f));
}

}  // namespace

void write_ply(const std::string& path, const Mesh& mesh) {
  const bool colors = mesh.has_colors();
  std::ostringstream head;
  head << "ply\nformat binary_little_endian 1.0\ncomment written by vecset\n"
       << "element vertex " << mesh.vertices.size() << "\n"
       << "property float x\nproperty float y\nproperty float z\n";
  if (colors) head << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (!mesh.faces.empty())
    head << "element face " << mesh.faces.size() << "\nproperty list uchar int vertex_indices\n";
  head << "end_header\n";
  std::string out = head.str();
  const size_t vsize = 12 + (colors ? 3 : 0);
  out.reserve(out.size() + mesh.vertices.size() * vsize + mesh.faces.size() * 13);
  auto put = [&out](const void* p, size_t n) { out.append(static_cast<const char*>(p), n); };
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    put(mesh.vertices[i].data(), 12);
    if (colors) {
      const uint8_t c[3] = {to_u8(mesh.colors[i][0]), to_u8(mesh.colors[i][1]),
                            to_u8(mesh.colors[i][2])};
      put(c, 3);
    }
  }
  for (const auto& f : mesh.faces) {
    const uint8_t n = 3;
    put(&n, 1);
    const int32_t idx[3] = {f[0], f[1], f[2]};
    put(idx, 12);
  }
  fs::write_bytes_atomic(path, out.data(), out.size());
}

void write_obj(const std::string& path, const Mesh& mesh) {
  std::ostringstream os;
  os.precision(9);
  os << "# written by vecset\n";
  const bool colors = mesh.has_colors();
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const auto& v = mesh.vertices[i];
    os << "v " << v.x() << ' ' << v.y() << ' ' << v.z();
    if (colors)
      os << ' ' << mesh.colors[i].x() << ' ' << mesh.colors[i].y() << ' ' << mesh.colors[i].z();
    os << '\n';
  }
  const bool uvs = mesh.uvs.size() == mesh.vertices.size() && !mesh.uvs.empty();
  if (uvs)
    for (const auto& t : mesh.uvs) os << "vt " << t.x() << ' ' << 1.f - t.y() << '\n';
  for (const auto& f : mesh.faces) {
    os << 'f';
    for (int k = 0; k < 3; ++k) {
      os << ' ' << f[k] + 1;
      if (uvs) os << '/' << f[k] + 1;
    }
    os << '\n';
  }
  fs::write_text_atomic(path, os.str());
}

void write_mesh(const std::string& path, const Mesh& mesh) {
  const std::string ext = fs::extension_lower(path);
  if (ext == ".glb") return write_glb(path, mesh);
  if (ext == ".ply") return write_ply(path, mesh);
  if (ext == ".obj") return write_obj(path, mesh);
  fail(ErrorCode::kUnsupported, "cannot write mesh ", path, ": unsupported extension '", ext,
       "' (supported: .glb, .ply, .obj)");
}

}  // namespace vecset::io
