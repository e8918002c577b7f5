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
#include "core/json_field.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "toy/mesher.h"
#include "toy/rng.h"

namespace vecset::toy {

namespace {

const char* const kFiles[][2] = {
    {"source_mesh", "source.glb"},
    {"target_mesh", "target.glb"},
    {"edit_region_mesh", "edit_region.glb"},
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
  return dilate_square(raw, dilate);
}

Image dilate_square(const Image& mask, int radius) {
  if (radius <= 0) return mask;
  Image out(mask.width, mask.height, 1, 0.f);
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x) {
      if (mask.at(x, y, 0) == 0.f) continue;
      for (int dy = -radius; dy <= radius; ++dy)
        for (int dx = -radius; dx <= radius; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < mask.width && yy < mask.height) out.at(xx, yy, 0) = 1.f;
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

io::GlbWriteOptions toy_glb_options(const ToyCase& c, const std::string& role) {
  io::GlbWriteOptions o;
  o.toy_world = {{"seed", c.seed}, {"family", c.source.family}, {"role", role}};
  return o;
}

void write_toy_case(const ToyCase& c, const std::string& dir) {
  fs::make_dirs(dir);
  auto file = [&](const char* role) {
    for (const auto& f : kFiles)
      if (std::strcmp(f[0], role) == 0) return fs::join(dir, f[1]);
    fail(ErrorCode::kRuntime, "toy case: unknown file role ", role);
  };
  io::write_glb(file("source_mesh"), c.source_mesh, toy_glb_options(c, "source"));
  io::write_glb(file("target_mesh"), c.target_mesh, toy_glb_options(c, "target"));
  io::write_glb(file("edit_region_mesh"), c.region_mesh, toy_glb_options(c, "edit_region"));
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
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, path, ": expected a JSON object");
  auto need = [&](const char* key) -> const nlohmann::json& {
    VECSET_CHECK(j.contains(key), ErrorCode::kCorrupt, path, ": missing field '", key, "'");
    return j.at(key);
  };
  auto number = [&](const nlohmann::json& v, const char* key, auto type) {
    return detail::json_number<decltype(type)>(v, key, path);
  };
  ToyCase c;
  nlohmann::json files;
  try {
    const std::string format = need("format").get<std::string>();
    VECSET_CHECK(format == kToyCaseFormat, ErrorCode::kCorrupt, path, ": format '", format,
                 "' is not supported (expected '", kToyCaseFormat, "')");
    c.name = need("name").get<std::string>();
    c.seed = number(need("seed"), "seed", uint64_t{});
    const float scale = number(need("model_scale"), "model_scale", float{});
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
    c.mask_threshold = number(m.at("threshold"), "threshold", float{});
    c.mask_dilate = number(m.at("dilate_px"), "dilate_px", int{});
    VECSET_CHECK(need("parts").is_array(), ErrorCode::kCorrupt, path, ": parts must be an array");
    for (const auto& p : need("parts")) {
      CasePart cp;
      cp.id = number(p.at("id"), "id", int{});
      cp.name = p.at("name").get<std::string>();
      const auto& col = p.at("color");
      VECSET_CHECK(col.is_array() && col.size() == 3, ErrorCode::kCorrupt, path,
                   ": part colour needs 3 values");
      cp.color = Vec3(number(col[0], "color", float{}), number(col[1], "color", float{}),
                      number(col[2], "color", float{}));
      cp.in_source = p.at("in_source").get<bool>();
      cp.in_target = p.at("in_target").get<bool>();
      cp.changed = p.at("changed").get<bool>();
      c.parts.push_back(cp);
    }
    files = need("files");
    VECSET_CHECK(files.is_object(), ErrorCode::kCorrupt, path, ": files must be an object");
    for (auto it = files.begin(); it != files.end(); ++it)
      VECSET_CHECK(it->is_string(), ErrorCode::kCorrupt, path, ": files.", it.key(),
                   " must be a file name");
  } catch (const nlohmann::json::exception& ex) {
    fail(ErrorCode::kCorrupt, path, ": ", ex.what());
  }
  auto file = [&](const char* role) {
    VECSET_CHECK(files.contains(role), ErrorCode::kCorrupt, path, ": files has no '", role, "'");
    return fs::join(dir, files.at(role).get<std::string>());
  };
  c.source_mesh = io::read_mesh(file("source_mesh"), "toy case source mesh");
  c.target_mesh = io::read_mesh(file("target_mesh"), "toy case target mesh");
  c.region_mesh = io::read_mesh(file("edit_region_mesh"), "toy case edit region");
  c.source_view = to_rgb(read_image(file("source_view"), "toy case source view"));
  c.edited_view = to_rgb(read_image(file("edited_view"), "toy case edited view"));
  c.mask = to_grey(read_image(file("mask"), "toy case mask"));
  c.region_mask = to_grey(read_image(file("region_mask"), "toy case region mask"));
  const nlohmann::json labels = fs::read_json(file("labels"), "toy case labels");
  auto label_list = [&](const char* key) {
    VECSET_CHECK(labels.is_object() && labels.contains(key) && labels[key].is_array(),
                 ErrorCode::kCorrupt, file("labels"), ": '", key, "' must be an array of part ids");
    std::vector<int> ids;
    for (const auto& v : labels[key]) ids.push_back(number(v, key, int{}));
    return ids;
  };
  c.source_labels = label_list("source");
  c.target_labels = label_list("target");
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
  VECSET_CHECK(j.is_object() && j.contains("format") && j["format"] == kToyCaseIndexFormat,
               ErrorCode::kCorrupt, path, ": format is not '", kToyCaseIndexFormat, "'");
  try {
    return j.at("cases").get<std::vector<std::string>>();
  } catch (const nlohmann::json::exception& ex) {
    fail(ErrorCode::kCorrupt, path, ": ", ex.what());
  }
}

}  // namespace vecset::toy
