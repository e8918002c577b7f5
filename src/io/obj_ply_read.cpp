// OBJ and PLY readers of our own, for builds without assimp (runtime-only builds).
//   OBJ: v (with optional r g b), vt, f (v, v/vt, v//vn, v/vt/vn; negative indices; polygons
//        fan-triangulated), mtllib/usemtl with Kd and map_Kd (one part per material).
//   PLY: ascii, binary_little_endian and binary_big_endian; vertex x y z [red green blue (uchar
//        or float)], face vertex_indices / vertex_index lists (fan-triangulated); other elements
//        and properties are skipped.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <map>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/mesh_io_parts.h"

namespace vecset::io::detail {

using geometry::Mesh;
using geometry::Tri;
using geometry::Vec2;
using geometry::Vec3;

namespace {

struct ObjMaterial {
  Eigen::Vector4f kd{1, 1, 1, 1};
  std::shared_ptr<Image> texture;
};

// A texture or material library named by the OBJ: its bytes, or empty with a warning when it
// cannot be read (a FIFO, a device, over the size limit, absent): both are optional.
std::vector<uint8_t> read_optional(const std::string& path, const std::string& what,
                                   const char* kind) {
  if (!fs::exists(path)) {
    log::warn(what, ": ", kind, " ", path, " not found; ",
              kind[0] == 't' ? "using the material colour" : "using white");
    return {};
  }
  try {
    return fs::read_bytes(path, str(what, ": ", kind), fs::kMaxReferencedFileBytes);
  } catch (const Error& e) {
    log::warn(e.what(), "; ignoring it");
    return {};
  }
}

// `name` as the mtllib line writes it; its textures are named relative to its own folder.
std::map<std::string, ObjMaterial> read_mtl(const std::string& name, const References& refs,
                                            const std::string& what) {
  std::map<std::string, ObjMaterial> out;
  const std::string path = refs.resolve(name, what, "material library");
  if (path.empty()) return out;
  const std::vector<uint8_t> bytes = read_optional(path, what, "material library");
  const std::string sub = std::filesystem::path(name).parent_path().string();
  std::istringstream in(std::string(bytes.begin(), bytes.end()));
  std::string line, current;
  while (std::getline(in, line)) {
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key)) continue;
    if (key == "newmtl") {
      ls >> current;
      out[current];
    } else if (key == "Kd" && !current.empty()) {
      float r = 1, g = 1, b = 1;
      ls >> r >> g >> b;
      out[current].kd = Eigen::Vector4f(r, g, b, 1);
    } else if (key == "map_Kd" && !current.empty()) {
      std::string tok, last;
      while (ls >> tok) last = tok;  // options (-s, -o ...) come before the file name
      const std::string p = refs.resolve(last, what, "texture", sub);
      if (p.empty()) continue;
      const std::vector<uint8_t> tex = read_optional(p, what, "texture");
      if (!tex.empty())
        out[current].texture = decode_image(tex.data(), tex.size(), str(what, ": texture ", p));
    }
  }
  return out;
}

// OBJ index (1-based, negative = relative to the end) to 0-based; -1 when absent.
int obj_index(const std::string& s, size_t n, const std::string& what) {
  if (s.empty()) return -1;
  long v = 0;
  try {
    v = std::stol(s);
  } catch (const std::exception&) {
    fail(ErrorCode::kCorrupt, what, ": bad face index '", s, "'");
  }
  const long i = v < 0 ? long(n) + v : v - 1;
  VECSET_CHECK(v != 0 && i >= 0 && size_t(i) < n, ErrorCode::kCorrupt, what, ": face index ", v,
               " out of range (", n, " entries)");
  return int(i);
}

}  // namespace

Mesh read_obj_native(const std::string& path, const std::string& what, const References& beside) {
  std::istringstream in(fs::read_text(path, what));
  References refs = beside;
  refs.dir = std::filesystem::path(path).parent_path().string();
  std::vector<Vec3> pos, col;
  std::vector<Vec2> tex;
  std::map<std::string, ObjMaterial> materials;
  // One part per material; vertices are (position, uv) pairs.
  struct Builder {
    MeshPart part;
    std::map<std::pair<int, int>, int> ids;
    std::vector<Tri> raw;  // faces by position index
  };
  std::vector<Builder> parts(1);
  std::map<std::string, size_t> part_of = {{"", 0}};
  size_t current = 0;
  std::string line;
  size_t line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key)) continue;
    const std::string where = str(what, " line ", line_no);
    if (key == "v") {
      std::vector<float> v;
      float x;
      while (ls >> x) v.push_back(x);
      VECSET_CHECK(v.size() >= 3, ErrorCode::kCorrupt, where, ": a vertex needs 3 coordinates");
      pos.emplace_back(v[0], v[1], v[2]);
      if (v.size() >= 6) col.emplace_back(v[3], v[4], v[5]);
    } else if (key == "vt") {
      float u = 0, v = 0;
      ls >> u >> v;
      tex.emplace_back(u, 1.f - v);  // OBJ v points up, glTF's down
    } else if (key == "mtllib") {
      std::string name;
      std::getline(ls >> std::ws, name);
      while (!name.empty() && std::isspace(static_cast<unsigned char>(name.back())))
        name.pop_back();
      for (auto& [k, m] : read_mtl(name, refs, what)) materials[k] = m;
    } else if (key == "usemtl") {
      std::string name;
      ls >> name;
      auto it = part_of.find(name);
      if (it == part_of.end()) {
        it = part_of.emplace(name, parts.size()).first;
        parts.emplace_back();
        auto m = materials.find(name);
        if (m != materials.end()) {
          parts.back().part.factor = m->second.texture ? Eigen::Vector4f(1, 1, 1, 1) : m->second.kd;
          parts.back().part.texture = m->second.texture;
        }
      }
      current = it->second;
    } else if (key == "f") {
      Builder& b = parts[current];
      std::vector<int> corner, raw_corner;
      std::string tok;
      while (ls >> tok) {
        const size_t s1 = tok.find('/');
        const int pi = obj_index(tok.substr(0, s1), pos.size(), where);
        VECSET_CHECK(pi >= 0, ErrorCode::kCorrupt, where, ": face corner '", tok,
                     "' has no vertex index (expected v, v/vt, v//vn or v/vt/vn)");
        int ti = -1;
        if (s1 != std::string::npos) {
          const size_t s2 = tok.find('/', s1 + 1);
          ti = obj_index(
              tok.substr(s1 + 1, s2 == std::string::npos ? std::string::npos : s2 - s1 - 1),
              tex.size(), where);
        }
        const auto key2 = std::make_pair(pi, ti);
        auto it = b.ids.find(key2);
        if (it == b.ids.end()) {
          it = b.ids.emplace(key2, int(b.part.vertices.size())).first;
          b.part.vertices.push_back(pos[pi]);
          b.part.uvs.push_back(ti >= 0 ? tex[ti] : Vec2(0, 0));
          if (col.size() == pos.size()) b.part.colors.push_back(col[pi]);
        }
        corner.push_back(it->second);
        raw_corner.push_back(pi);
      }
      VECSET_CHECK(corner.size() >= 3, ErrorCode::kCorrupt, where, ": a face needs 3 corners");
      for (size_t k = 1; k + 1 < corner.size(); ++k) {
        b.part.faces.emplace_back(corner[0], corner[k], corner[k + 1]);
        b.raw.emplace_back(raw_corner[0], raw_corner[k], raw_corner[k + 1]);
      }
    }
  }
  // One untextured part: keep the file's vertex order (and unreferenced vertices).
  int with_faces = 0, last = 0;
  for (size_t i = 0; i < parts.size(); ++i)
    if (!parts[i].part.faces.empty()) ++with_faces, last = int(i);
  if (with_faces == 1 && !parts[last].part.texture) {
    MeshPart& p = parts[last].part;
    p.vertices = pos;
    p.colors = col.size() == pos.size() ? col : std::vector<Vec3>{};
    p.faces = parts[last].raw;
  }
  std::vector<MeshPart> out;
  for (auto& b : parts) {
    if (!b.part.texture) b.part.uvs.clear();
    out.push_back(std::move(b.part));
  }
  return merge_parts(std::move(out), what);
}

namespace {

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

PlyType ply_type(const std::string& t, const std::string& what) {
  if (t == "char" || t == "int8") return PlyType::kI8;
  if (t == "uchar" || t == "uint8") return PlyType::kU8;
  if (t == "short" || t == "int16") return PlyType::kI16;
  if (t == "ushort" || t == "uint16") return PlyType::kU16;
  if (t == "int" || t == "int32") return PlyType::kI32;
  if (t == "uint" || t == "uint32") return PlyType::kU32;
  if (t == "float" || t == "float32") return PlyType::kF32;
  if (t == "double" || t == "float64") return PlyType::kF64;
  fail(ErrorCode::kCorrupt, what, ": unknown PLY property type '", t, "'");
}

int ply_size(PlyType t) {
  switch (t) {
    case PlyType::kI8:
    case PlyType::kU8:
      return 1;
    case PlyType::kI16:
    case PlyType::kU16:
      return 2;
    case PlyType::kI32:
    case PlyType::kU32:
    case PlyType::kF32:
      return 4;
    case PlyType::kF64:
      return 8;
  }
  return 0;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kF32;
  bool list = false;
  PlyType count_type = PlyType::kU8;
};

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> props;
};

class PlyInput {
 public:
  PlyInput(const std::vector<uint8_t>& data, size_t pos, int format, std::string what)
      : data_(data), pos_(pos), format_(format), what_(std::move(what)) {}

  // Bytes left after the current position.
  size_t remaining() const { return data_.size() - pos_; }
  bool ascii_format() const { return format_ == 0; }

  double read(PlyType t) {
    if (format_ == 0) return ascii();
    const int n = ply_size(t);
    VECSET_CHECK(pos_ + n <= data_.size(), ErrorCode::kCorrupt, what_,
                 ": the file ends inside the PLY body (truncated?)");
    uint8_t b[8];
    std::memcpy(b, &data_[pos_], n);
    pos_ += n;
    if (format_ == 2) std::reverse(b, b + n);  // big endian
    switch (t) {
      case PlyType::kI8:
        return int8_t(b[0]);
      case PlyType::kU8:
        return b[0];
      case PlyType::kI16: {
        int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::kU16: {
        uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case PlyType::kI32: {
        int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kU32: {
        uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kF32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case PlyType::kF64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }

 private:
  double ascii() {
    while (pos_ < data_.size() && std::isspace(data_[pos_])) ++pos_;
    size_t end = pos_;
    while (end < data_.size() && !std::isspace(data_[end])) ++end;
    VECSET_CHECK(end > pos_, ErrorCode::kCorrupt, what_,
                 ": the file ends inside the PLY body (truncated?)");
    const std::string tok(reinterpret_cast<const char*>(&data_[pos_]), end - pos_);
    pos_ = end;
    char* stop = nullptr;
    const double v = std::strtod(tok.c_str(), &stop);
    VECSET_CHECK(stop && *stop == '\0', ErrorCode::kCorrupt, what_, ": bad number '", tok, "'");
    return v;
  }

  const std::vector<uint8_t>& data_;
  size_t pos_;
  int format_;  // 0 ascii, 1 little endian, 2 big endian
  std::string what_;
};

}  // namespace

Mesh read_ply_native(const std::string& path, const std::string& what) {
  const std::vector<uint8_t> data = fs::read_bytes(path, what);
  // Header: text lines up to "end_header\n".
  const std::string head_marker = "end_header";
  const std::string text(data.begin(), data.begin() + std::min<size_t>(data.size(), 1 << 16));
  const size_t end = text.find(head_marker);
  VECSET_CHECK(text.rfind("ply", 0) == 0 && end != std::string::npos, ErrorCode::kCorrupt, what,
               ": not a PLY file (no 'ply' magic or 'end_header')");
  size_t body = text.find('\n', end);
  VECSET_CHECK(body != std::string::npos, ErrorCode::kCorrupt, what, ": truncated PLY header");
  ++body;
  std::istringstream hs(text.substr(0, end));
  std::string line;
  int format = -1;
  std::vector<PlyElement> elements;
  while (std::getline(hs, line)) {
    std::istringstream ls(line);
    std::string key;
    if (!(ls >> key)) continue;
    if (key == "format") {
      std::string f;
      ls >> f;
      format = f == "ascii"                  ? 0
               : f == "binary_little_endian" ? 1
               : f == "binary_big_endian"    ? 2
                                             : -1;
      VECSET_CHECK(format >= 0, ErrorCode::kCorrupt, what, ": unknown PLY format '", f, "'");
    } else if (key == "element") {
      PlyElement e;
      std::string count;
      ls >> e.name >> count;
      char* stop = nullptr;
      const unsigned long long n = std::strtoull(count.c_str(), &stop, 10);
      VECSET_CHECK(!count.empty() && std::isdigit(static_cast<unsigned char>(count[0])) && stop &&
                       *stop == '\0' && n <= (1ull << 31),
                   ErrorCode::kCorrupt, what, ": PLY element '", e.name, "' count '", count,
                   "' is not an integer from 0 to 2^31");
      e.count = static_cast<size_t>(n);
      elements.push_back(e);
    } else if (key == "property") {
      VECSET_CHECK(!elements.empty(), ErrorCode::kCorrupt, what, ": property before element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it >> p.name;
        p.list = true;
        p.count_type = ply_type(ct, what);
        p.type = ply_type(it, what);
      } else {
        p.type = ply_type(t, what);
        ls >> p.name;
      }
      elements.back().props.push_back(p);
    }
  }
  VECSET_CHECK(format >= 0, ErrorCode::kCorrupt, what, ": the PLY header has no format line");
  PlyInput input(data, body, format, what);
  MeshPart part;
  bool have_colors = false;
  for (const auto& e : elements) {
    const bool vertex = e.name == "vertex", face = e.name == "face";
    int ix = -1, iy = -1, iz = -1, ir = -1, ig = -1, ib = -1, iface = -1;
    for (size_t k = 0; k < e.props.size(); ++k) {
      const std::string& n = e.props[k].name;
      if (n == "x") ix = int(k);
      if (n == "y") iy = int(k);
      if (n == "z") iz = int(k);
      if (n == "red" || n == "diffuse_red") ir = int(k);
      if (n == "green" || n == "diffuse_green") ig = int(k);
      if (n == "blue" || n == "diffuse_blue") ib = int(k);
      if (face && (n == "vertex_indices" || n == "vertex_index") && e.props[k].list) iface = int(k);
    }
    if (vertex) {
      VECSET_CHECK(ix >= 0 && iy >= 0 && iz >= 0, ErrorCode::kCorrupt, what,
                   ": PLY vertices need x, y and z");
      have_colors = ir >= 0 && ig >= 0 && ib >= 0;
    }
    // Entries without properties take no bytes: skip them (2^31 of them took seconds).
    if (e.props.empty()) continue;
    // The declared count against the bytes that follow, before anything is read or stored: a
    // binary entry takes at least the sizes of its scalars and list counts, an ASCII entry at least
    // one character and one separator per value.
    uint64_t entry_bytes = 0;
    for (const auto& p : e.props)
      entry_bytes += input.ascii_format() ? 2 : ply_size(p.list ? p.count_type : p.type);
    const uint64_t need = uint64_t(e.count) * entry_bytes - (input.ascii_format() ? 1 : 0);
    VECSET_CHECK(e.count == 0 || need <= input.remaining(), ErrorCode::kCorrupt, what,
                 ": the PLY header declares ", e.count, " '", e.name, "' elements, at least ", need,
                 " bytes, but only ", input.remaining(),
                 " bytes are left in the file (truncated, or a wrong count)");
    std::vector<double> vals(e.props.size());
    std::vector<int> poly;
    for (size_t i = 0; i < e.count; ++i) {
      for (size_t k = 0; k < e.props.size(); ++k) {
        const PlyProperty& p = e.props[k];
        if (!p.list) {
          vals[k] = input.read(p.type);
          continue;
        }
        const double n = input.read(p.count_type);
        VECSET_CHECK(n >= 0 && n < 1e6, ErrorCode::kCorrupt, what, ": bad list length ", n);
        poly.clear();
        for (int j = 0; j < int(n); ++j) {
          const double v = input.read(p.type);
          if (int(k) != iface) continue;
          // Checked as a double: a float, double or uint32 value need not fit an int (NaN neither).
          VECSET_CHECK(v >= 0 && v < 2147483648.0, ErrorCode::kCorrupt, what, ": vertex index ", v,
                       " of a face is not an index from 0 to 2^31-1");
          poly.push_back(int(v));
        }
        if (int(k) == iface) {
          for (size_t j = 1; j + 1 < poly.size(); ++j)
            part.faces.emplace_back(poly[0], poly[j], poly[j + 1]);
        }
      }
      if (vertex) {
        part.vertices.emplace_back(float(vals[ix]), float(vals[iy]), float(vals[iz]));
        if (have_colors) {
          const float s = e.props[ir].type == PlyType::kF32 || e.props[ir].type == PlyType::kF64
                              ? 1.f
                              : 1.f / 255.f;
          part.colors.emplace_back(float(vals[ir]) * s, float(vals[ig]) * s, float(vals[ib]) * s);
        }
      }
    }
  }
  for (const auto& f : part.faces)
    VECSET_CHECK(f.maxCoeff() < int(part.vertices.size()), ErrorCode::kCorrupt, what,
                 ": a face refers to vertex ", f.maxCoeff(), " of ", part.vertices.size());
  std::vector<MeshPart> parts;
  parts.push_back(std::move(part));
  return merge_parts(std::move(parts), what);
}

}  // namespace vecset::io::detail
