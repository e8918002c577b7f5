#include "toy/cases.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "toy/mesher.h"
#include "toy/rng.h"

namespace vecset::toy {

namespace {

const char* const kFiles[][2] = {
    {"source_mesh", "source.ply"},
    {"target_mesh", "target.ply"},
    {"edit_region_mesh", "edit_region.ply"},
    {"source_view", "source_view.png"},
    {"edited_view", "edited_view.png"},
    {"mask", "mask.png"},
    {"region_mask", "region_mask.png"},
    {"labels", "labels.json"},
    {"visual", "visual.png"},
};

geometry::Mesh scaled_mesh(geometry::Mesh m, float s) {
  for (auto& v : m.vertices) v *= s;
  return m;
}

OrientedBox scaled_box(OrientedBox b, float s) {
  b.center *= s;
  b.half *= s;
  return b;
}

geometry::Mesh box_mesh(const OrientedBox& b) {
  geometry::Mesh m;
  std::vector<Eigen::Vector3i> faces;
  b.mesh(&m.vertices, &faces);
  m.faces.assign(faces.begin(), faces.end());
  return m;
}

Image visual_sheet(const ToyCase& c) {
  Image overlay = c.edited_view;
  for (int y = 0; y < overlay.height; ++y)
    for (int x = 0; x < overlay.width; ++x)
      if (c.mask.at(x, y, 0) > 0.5f) {
        overlay.at(x, y, 0) = 0.5f * overlay.at(x, y, 0) + 0.5f;
        overlay.at(x, y, 1) *= 0.5f;
        overlay.at(x, y, 2) *= 0.5f;
      }
  const Image sheet = hstack({c.source_view, c.edited_view, overlay}, 0.85f);
  const int factor = std::max(1, 256 / std::max(1, c.source_view.height));
  return upscale_nearest(sheet, factor);
}

std::vector<int> labels_of(const Shape& shape, const std::vector<int>& vertex_part,
                           const std::vector<CasePart>& table) {
  std::vector<int> out(vertex_part.size());
  std::vector<int> id_of(shape.parts.size(), -1);
  for (size_t i = 0; i < shape.parts.size(); ++i)
    for (const auto& p : table)
      if (p.name == shape.parts[i].name) id_of[i] = p.id;
  for (size_t v = 0; v < vertex_part.size(); ++v) out[v] = id_of[vertex_part[v]];
  return out;
}

nlohmann::json vec_json(const Vec3& v) {
  return {v.x(), v.y(), v.z()};
}

}  // namespace

OrientedBox ToyCase::region() const {
  return scaled_box(edit.region, 1.f / kModelScale);
}

Image difference_mask(const Image& a, const Image& b, float threshold, int dilate) {
  VECSET_CHECK(a.width == b.width && a.height == b.height && a.channels == b.channels,
               ErrorCode::kShape, "difference_mask: images differ in size (", a.width, "x",
               a.height, "x", a.channels, " vs ", b.width, "x", b.height, "x", b.channels, ")");
  Image raw(a.width, a.height, 1, 0.f);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      float d = 0.f;
      for (int c = 0; c < a.channels; ++c) d = std::max(d, std::abs(a.at(x, y, c) - b.at(x, y, c)));
      raw.at(x, y, 0) = d > threshold ? 1.f : 0.f;
    }
  if (dilate <= 0) return raw;
  Image out(a.width, a.height, 1, 0.f);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      if (raw.at(x, y, 0) == 0.f) continue;
      for (int dy = -dilate; dy <= dilate; ++dy)
        for (int dx = -dilate; dx <= dilate; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < a.width && yy < a.height) out.at(xx, yy, 0) = 1.f;
        }
    }
  return out;
}

ToyCase make_toy_case(uint64_t seed, const CaseOptions& opt) {
  ToyCase c;
  c.seed = seed;
  c.name = "toy_" + std::to_string(seed);
  c.source = generate_shape(seed, opt.world);
  View model_view = opt.view;
  model_view.width = model_view.height = opt.image_size;
  c.view = model_view.scaled(1.f / kModelScale);

  MeshOptions mo;
  mo.resolution = opt.mesh_resolution;
  std::vector<int> src_parts;
  c.source_mesh = scaled_mesh(mesh_shape(c.source, mo, &src_parts), 1.f / kModelScale);
  c.source_view = render_view(c.source_mesh, c.view, opt.render);

  std::string last = "no attempts";
  bool found = false;
  std::vector<int> tgt_parts;
  for (int attempt = 0; attempt < opt.max_attempts && !found; ++attempt) {
    EditResult e;
    try {
      e = random_edit(c.source, mix_seed(seed, 0xED17 + attempt), opt.edit);
    } catch (const Error& err) {
      if (err.code() != ErrorCode::kInvalidInput) throw;
      last = err.what();
      continue;
    }
    geometry::Mesh tm = scaled_mesh(mesh_shape(e.target, mo, &tgt_parts), 1.f / kModelScale);
    Image iv = render_view(tm, c.view, opt.render);
    const Image raw = difference_mask(c.source_view, iv, opt.mask_threshold, 0);
    int count = 0;
    for (float v : raw.data) count += v > 0.f;
    if (count < opt.min_mask_pixels) {
      last = str("edit '", e.description, "' changes ", count, " pixels of the view");
      continue;
    }
    c.edit = std::move(e);
    c.target_mesh = std::move(tm);
    c.edited_view = std::move(iv);
    found = true;
  }
  VECSET_CHECK(found, ErrorCode::kInvalidInput, "toy case seed ", seed, " (", c.source.family,
               "): no visible edit in ", opt.max_attempts, " attempts (last: ", last, ")");
  c.mask_threshold = opt.mask_threshold;
  c.mask_dilate = opt.mask_dilate;
  c.mask = difference_mask(c.source_view, c.edited_view, opt.mask_threshold, opt.mask_dilate);
  c.region_mesh = box_mesh(c.region());
  Image cov;
  render_view(c.region_mesh, c.view, opt.render, &cov);
  c.region_mask = Image(cov.width, cov.height, 1, 0.f);
  for (size_t i = 0; i < cov.data.size(); ++i)
    c.region_mask.data[i] = cov.data[i] > 0.f ? 1.f : 0.f;

  // Part table: source parts in order, then parts only in the target.
  for (const auto& p : c.source.parts) {
    CasePart cp;
    cp.id = static_cast<int>(c.parts.size());
    cp.name = p.name;
    cp.color = p.color;
    cp.in_source = true;
    cp.in_target = c.edit.target.find_part(p.name) >= 0;
    c.parts.push_back(cp);
  }
  for (const auto& p : c.edit.target.parts) {
    auto it = std::find_if(c.parts.begin(), c.parts.end(),
                           [&](const CasePart& q) { return q.name == p.name; });
    if (it != c.parts.end()) {
      it->in_target = true;
      continue;
    }
    CasePart cp;
    cp.id = static_cast<int>(c.parts.size());
    cp.name = p.name;
    cp.color = p.color;
    cp.in_target = true;
    c.parts.push_back(cp);
  }
  for (auto& p : c.parts)
    p.changed =
        std::find(c.edit.changed.begin(), c.edit.changed.end(), p.name) != c.edit.changed.end();
  c.source_labels = labels_of(c.source, src_parts, c.parts);
  c.target_labels = labels_of(c.edit.target, tgt_parts, c.parts);
  return c;
}

void write_toy_case(const ToyCase& c, const std::string& dir) {
  fs::make_dirs(dir);
  auto file = [&](const char* role) {
    for (const auto& f : kFiles)
      if (std::strcmp(f[0], role) == 0) return fs::join(dir, f[1]);
    fail(ErrorCode::kRuntime, "toy case: unknown file role ", role);
  };
  write_ply_mesh(file("source_mesh"), c.source_mesh);
  write_ply_mesh(file("target_mesh"), c.target_mesh);
  write_ply_mesh(file("edit_region_mesh"), c.region_mesh);
  write_png(file("source_view"), c.source_view);
  write_png(file("edited_view"), c.edited_view);
  write_png(file("mask"), c.mask);
  write_png(file("region_mask"), c.region_mask);
  fs::write_json_atomic(file("labels"), {{"source", c.source_labels}, {"target", c.target_labels}});
  write_png(file("visual"), visual_sheet(c));

  nlohmann::json files = nlohmann::json::object();
  for (const auto& f : kFiles) files[f[0]] = f[1];
  nlohmann::json parts = nlohmann::json::array();
  for (const auto& p : c.parts)
    parts.push_back({{"id", p.id},
                     {"name", p.name},
                     {"color", vec_json(p.color)},
                     {"in_source", p.in_source},
                     {"in_target", p.in_target},
                     {"changed", p.changed}});
  nlohmann::json edit = to_json(c.edit.edit);
  edit["description"] = c.edit.description;
  edit["changed_parts"] = c.edit.changed;
  const nlohmann::json j = {
      {"format", kToyCaseFormat},
      {"name", c.name},
      {"seed", c.seed},
      {"family", c.source.family},
      {"prompt", c.edit.description},
      {"frame",
       "benchmark: meshes, camera and edit_region are the model frame divided by model_scale"},
      {"model_scale", kModelScale},
      {"files", files},
      {"camera", to_json(c.view)},
      {"mask",
       {{"kind", "image_difference"},
        {"threshold", c.mask_threshold},
        {"dilate_px", c.mask_dilate}}},
      {"edit", edit},
      {"edit_region", to_json(c.region())},
      {"parts", parts},
      {"source_shape", to_json(c.source)},
      {"target_shape", to_json(c.edit.target)},
  };
  fs::write_json_atomic(fs::join(dir, "case.json"), j);
}

ToyCase read_toy_case(const std::string& dir) {
  const std::string path = fs::join(dir, "case.json");
  const nlohmann::json j = fs::read_json(path, "toy case");
  auto need = [&](const char* key) -> const nlohmann::json& {
    VECSET_CHECK(j.contains(key), ErrorCode::kCorrupt, path, ": missing field '", key, "'");
    return j.at(key);
  };
  const std::string format = need("format").get<std::string>();
  VECSET_CHECK(format == kToyCaseFormat, ErrorCode::kCorrupt, path, ": format '", format,
               "' is not supported (expected '", kToyCaseFormat, "')");
  ToyCase c;
  try {
    c.name = need("name").get<std::string>();
    c.seed = need("seed").get<uint64_t>();
    const float scale = need("model_scale").get<float>();
    VECSET_CHECK(scale == kModelScale, ErrorCode::kCorrupt, path, ": model_scale ", scale,
                 " (expected ", kModelScale, ")");
    c.view = view_from_json(need("camera"));
    c.source = shape_from_json(need("source_shape"));
    c.edit.target = shape_from_json(need("target_shape"));
    const auto& e = need("edit");
    c.edit.edit = edit_from_json(e);
    c.edit.description = e.at("description").get<std::string>();
    c.edit.changed = e.at("changed_parts").get<std::vector<std::string>>();
    c.edit.region = scaled_box(box_from_json(need("edit_region")), kModelScale);
    const auto& m = need("mask");
    c.mask_threshold = m.at("threshold").get<float>();
    c.mask_dilate = m.at("dilate_px").get<int>();
    for (const auto& p : need("parts")) {
      CasePart cp;
      cp.id = p.at("id").get<int>();
      cp.name = p.at("name").get<std::string>();
      const auto col = p.at("color").get<std::vector<float>>();
      VECSET_CHECK(col.size() == 3, ErrorCode::kCorrupt, path, ": part colour needs 3 values");
      cp.color = Vec3(col[0], col[1], col[2]);
      cp.in_source = p.at("in_source").get<bool>();
      cp.in_target = p.at("in_target").get<bool>();
      cp.changed = p.at("changed").get<bool>();
      c.parts.push_back(cp);
    }
  } catch (const nlohmann::json::exception& ex) {
    fail(ErrorCode::kCorrupt, path, ": ", ex.what());
  }
  const auto& files = need("files");
  auto file = [&](const char* role) {
    VECSET_CHECK(files.contains(role), ErrorCode::kCorrupt, path, ": files has no '", role, "'");
    return fs::join(dir, files.at(role).get<std::string>());
  };
  c.source_mesh = read_ply_mesh(file("source_mesh"), "toy case source mesh");
  c.target_mesh = read_ply_mesh(file("target_mesh"), "toy case target mesh");
  c.region_mesh = read_ply_mesh(file("edit_region_mesh"), "toy case edit region");
  c.source_view = to_rgb(read_image(file("source_view"), "toy case source view"));
  c.edited_view = to_rgb(read_image(file("edited_view"), "toy case edited view"));
  c.mask = to_grey(read_image(file("mask"), "toy case mask"));
  c.region_mask = to_grey(read_image(file("region_mask"), "toy case region mask"));
  const nlohmann::json labels = fs::read_json(file("labels"), "toy case labels");
  try {
    c.source_labels = labels.at("source").get<std::vector<int>>();
    c.target_labels = labels.at("target").get<std::vector<int>>();
  } catch (const nlohmann::json::exception& ex) {
    fail(ErrorCode::kCorrupt, file("labels"), ": ", ex.what());
  }
  VECSET_CHECK(c.source_labels.size() == c.source_mesh.vertices.size() &&
                   c.target_labels.size() == c.target_mesh.vertices.size(),
               ErrorCode::kCorrupt, file("labels"), ": label counts (", c.source_labels.size(),
               ", ", c.target_labels.size(), ") do not match the mesh vertex counts (",
               c.source_mesh.vertices.size(), ", ", c.target_mesh.vertices.size(), ")");
  return c;
}

std::vector<std::string> make_toy_cases(uint64_t seed_base, int count, const std::string& dir,
                                        const CaseOptions& opt) {
  VECSET_CHECK(count >= 1, ErrorCode::kUsage, "make_toy_cases: --count must be >= 1, got ", count);
  if (seed_base < kTrainSeedEnd)
    log::warn("toy cases: seeds ", seed_base, "..", seed_base + count - 1,
              " overlap the training range [0, ", kTrainSeedEnd,
              "); held-out cases use seeds >= ", kEvalSeedBase);
  fs::make_dirs(dir);
  std::vector<std::string> names;
  nlohmann::json summary = nlohmann::json::array();
  log::Progress progress("toy cases", count);
  for (int i = 0; i < count; ++i) {
    const ToyCase c = make_toy_case(seed_base + static_cast<uint64_t>(i), opt);
    write_toy_case(c, fs::join(dir, c.name));
    names.push_back(c.name);
    summary.push_back({{"name", c.name},
                       {"family", c.source.family},
                       {"edit", edit_kind_name(c.edit.edit.kind)},
                       {"prompt", c.edit.description}});
    progress.step(i + 1, c.name);
  }
  fs::write_json_atomic(fs::join(dir, "cases.json"), {{"format", kToyCaseIndexFormat},
                                                      {"seed_base", seed_base},
                                                      {"count", count},
                                                      {"mesh_resolution", opt.mesh_resolution},
                                                      {"image_size", opt.image_size},
                                                      {"cases", names},
                                                      {"summary", summary}});
  return names;
}

std::vector<std::string> list_toy_cases(const std::string& dir) {
  const std::string path = fs::join(dir, "cases.json");
  const nlohmann::json j = fs::read_json(path, "toy case index");
  VECSET_CHECK(j.value("format", std::string()) == kToyCaseIndexFormat, ErrorCode::kCorrupt, path,
               ": format is not '", kToyCaseIndexFormat, "'");
  try {
    return j.at("cases").get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& ex) {
    fail(ErrorCode::kCorrupt, path, ": ", ex.what());
  }
}

// --- PLY ---

void write_ply_mesh(const std::string& path, const geometry::Mesh& mesh) {
  const bool colors = mesh.has_colors();
  std::ostringstream head;
  head << "ply\nformat binary_little_endian 1.0\ncomment vecset toy\nelement vertex "
       << mesh.vertices.size() << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (colors) head << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  head << "element face " << mesh.faces.size()
       << "\nproperty list uchar int vertex_indices\nend_header\n";
  std::string out = head.str();
  auto put = [&out](const void* p, size_t n) { out.append(static_cast<const char*>(p), n); };
  for (size_t i = 0; i < mesh.vertices.size(); ++i) {
    const float xyz[3] = {mesh.vertices[i].x(), mesh.vertices[i].y(), mesh.vertices[i].z()};
    put(xyz, sizeof(xyz));
    if (colors) {
      uint8_t rgb[3];
      for (int k = 0; k < 3; ++k)
        rgb[k] = static_cast<uint8_t>(std::lround(std::clamp(mesh.colors[i][k], 0.f, 1.f) * 255.f));
      put(rgb, 3);
    }
  }
  for (const auto& f : mesh.faces) {
    const uint8_t n = 3;
    const int32_t idx[3] = {f[0], f[1], f[2]};
    put(&n, 1);
    put(idx, sizeof(idx));
  }
  fs::write_bytes_atomic(path, out.data(), out.size());
}

namespace {

enum class PlyType { kI8, kU8, kI16, kU16, kI32, kU32, kF32, kF64 };

PlyType ply_type(const std::string& t, const std::string& path) {
  if (t == "char" || t == "int8") return PlyType::kI8;
  if (t == "uchar" || t == "uint8") return PlyType::kU8;
  if (t == "short" || t == "int16") return PlyType::kI16;
  if (t == "ushort" || t == "uint16") return PlyType::kU16;
  if (t == "int" || t == "int32") return PlyType::kI32;
  if (t == "uint" || t == "uint32") return PlyType::kU32;
  if (t == "float" || t == "float32") return PlyType::kF32;
  if (t == "double" || t == "float64") return PlyType::kF64;
  fail(ErrorCode::kCorrupt, path, ": unknown PLY property type '", t, "'");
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
  return 1;
}

struct PlyProperty {
  std::string name;
  bool list = false;
  PlyType count_type = PlyType::kU8, type = PlyType::kF32;
};
struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<PlyProperty> props;
};

class PlyReader {
 public:
  PlyReader(const std::vector<uint8_t>& bytes, size_t pos, bool ascii, const std::string& path)
      : b_(bytes), pos_(pos), ascii_(ascii), path_(path) {
    if (ascii_) text_.str(std::string(bytes.begin() + static_cast<long>(pos), bytes.end()));
  }
  double read(PlyType t) {
    if (ascii_) {
      double v;
      if (!(text_ >> v)) fail(ErrorCode::kCorrupt, path_, ": truncated PLY (ASCII) data");
      return v;
    }
    const int n = ply_size(t);
    if (pos_ + n > b_.size()) fail(ErrorCode::kCorrupt, path_, ": truncated PLY data");
    const uint8_t* p = b_.data() + pos_;
    pos_ += n;
    switch (t) {
      case PlyType::kI8:
        return static_cast<int8_t>(*p);
      case PlyType::kU8:
        return *p;
      case PlyType::kI16: {
        int16_t v;
        std::memcpy(&v, p, 2);
        return v;
      }
      case PlyType::kU16: {
        uint16_t v;
        std::memcpy(&v, p, 2);
        return v;
      }
      case PlyType::kI32: {
        int32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
      case PlyType::kU32: {
        uint32_t v;
        std::memcpy(&v, p, 4);
        return v;
      }
      case PlyType::kF32: {
        float v;
        std::memcpy(&v, p, 4);
        return v;
      }
      case PlyType::kF64: {
        double v;
        std::memcpy(&v, p, 8);
        return v;
      }
    }
    return 0;
  }

 private:
  const std::vector<uint8_t>& b_;
  size_t pos_;
  bool ascii_;
  std::string path_;
  std::istringstream text_;
};

}  // namespace

geometry::Mesh read_ply_mesh(const std::string& path, const std::string& what) {
  const std::vector<uint8_t> bytes = fs::read_bytes(path, what);
  const std::string marker = "end_header";
  const std::string head_probe(
      bytes.begin(), bytes.begin() + static_cast<long>(std::min<size_t>(bytes.size(), 65536)));
  const size_t end = head_probe.find(marker);
  VECSET_CHECK(head_probe.rfind("ply", 0) == 0 && end != std::string::npos, ErrorCode::kCorrupt,
               what, ": ", path, " is not a PLY file");
  size_t data = end + marker.size();
  if (data < bytes.size() && bytes[data] == '\r') ++data;
  if (data < bytes.size() && bytes[data] == '\n') ++data;
  std::istringstream head(head_probe.substr(0, end));
  std::string line, format;
  std::vector<PlyElement> elements;
  while (std::getline(head, line)) {
    std::istringstream ls(line);
    std::string kw;
    ls >> kw;
    if (kw == "format") {
      ls >> format;
    } else if (kw == "element") {
      PlyElement e;
      ls >> e.name >> e.count;
      elements.push_back(e);
    } else if (kw == "property") {
      VECSET_CHECK(!elements.empty(), ErrorCode::kCorrupt, path,
                   ": PLY property before any element");
      PlyProperty p;
      std::string t;
      ls >> t;
      if (t == "list") {
        std::string ct, it;
        ls >> ct >> it;
        p.list = true;
        p.count_type = ply_type(ct, path);
        p.type = ply_type(it, path);
      } else {
        p.type = ply_type(t, path);
      }
      ls >> p.name;
      elements.back().props.push_back(p);
    }
  }
  VECSET_CHECK(format == "binary_little_endian" || format == "ascii", ErrorCode::kUnsupported, path,
               ": PLY format '", format, "' is not supported (binary_little_endian or ascii)");
  PlyReader rd(bytes, data, format == "ascii", path);
  geometry::Mesh mesh;
  bool has_color = false;
  for (const auto& e : elements) {
    const bool is_vertex = e.name == "vertex", is_face = e.name == "face";
    if (is_vertex) {
      mesh.vertices.resize(e.count);
      for (const auto& p : e.props) has_color |= p.name == "red";
      if (has_color) mesh.colors.resize(e.count, Vec3(1, 1, 1));
    }
    for (size_t i = 0; i < e.count; ++i) {
      for (const auto& p : e.props) {
        if (p.list) {
          const int n = static_cast<int>(rd.read(p.count_type));
          std::vector<int> idx(std::max(n, 0));
          for (int k = 0; k < n; ++k) idx[k] = static_cast<int>(rd.read(p.type));
          if (is_face && p.name.rfind("vertex_ind", 0) == 0)
            for (int k = 1; k + 1 < n; ++k) mesh.faces.emplace_back(idx[0], idx[k], idx[k + 1]);
          continue;
        }
        const double v = rd.read(p.type);
        if (!is_vertex) continue;
        const float scale = (p.type == PlyType::kU8)
                                ? 1.f / 255.f
                                : (p.type == PlyType::kU16 ? 1.f / 65535.f : 1.f);
        if (p.name == "x")
          mesh.vertices[i].x() = float(v);
        else if (p.name == "y")
          mesh.vertices[i].y() = float(v);
        else if (p.name == "z")
          mesh.vertices[i].z() = float(v);
        else if (p.name == "red")
          mesh.colors[i].x() = float(v) * scale;
        else if (p.name == "green")
          mesh.colors[i].y() = float(v) * scale;
        else if (p.name == "blue")
          mesh.colors[i].z() = float(v) * scale;
      }
    }
  }
  geometry::validate(mesh, what + " (" + path + ")");
  return mesh;
}

}  // namespace vecset::toy
