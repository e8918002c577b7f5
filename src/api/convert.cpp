#include "api/convert.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"
#include "core/fs.h"
#include "core/json_field.h"
#include "geometry/extract.h"
#include "sampling/pipeline.h"

namespace vecset::api {

Image to_image(const ImageBuffer& b, const std::string& what) {
  if (b.empty() && b.width == 0 && b.height == 0) return {};
  VECSET_CHECK(b.width > 0 && b.height > 0, ErrorCode::kInvalidInput, what, ": width and height ",
               "must be positive, got ", b.width, "x", b.height);
  VECSET_CHECK(b.channels == 1 || b.channels == 3 || b.channels == 4, ErrorCode::kInvalidInput,
               what, ": channels must be 1, 3 or 4, got ", b.channels);
  const size_t n = static_cast<size_t>(b.width) * b.height * b.channels;
  VECSET_CHECK(b.pixels.size() == n, ErrorCode::kShape, what, ": ", b.width, "x", b.height, "x",
               b.channels, " needs ", n, " bytes of pixels, got ", b.pixels.size());
  Image im(b.width, b.height, b.channels);
  for (size_t i = 0; i < n; ++i) im.data[i] = b.pixels[i] / 255.f;
  return im;
}

ImageBuffer to_buffer(const Image& im) {
  ImageBuffer b;
  b.width = im.width;
  b.height = im.height;
  b.channels = im.channels;
  b.pixels.resize(im.data.size());
  for (size_t i = 0; i < im.data.size(); ++i) {
    const float v = std::isfinite(im.data[i]) ? std::min(1.f, std::max(0.f, im.data[i])) : 0.f;
    b.pixels[i] = static_cast<uint8_t>(std::lround(v * 255.f));
  }
  return b;
}

geometry::Mesh to_mesh(const MeshBuffer& b, const std::string& what) {
  VECSET_CHECK(b.positions.size() % 3 == 0, ErrorCode::kInvalidInput, what,
               ".positions: expected 3 floats per vertex, got ", b.positions.size());
  VECSET_CHECK(b.triangles.size() % 3 == 0, ErrorCode::kInvalidInput, what,
               ".triangles: expected 3 indices per face, got ", b.triangles.size());
  const size_t nv = b.vertex_count();
  VECSET_CHECK(b.colors.empty() || b.colors.size() == 3 * nv, ErrorCode::kInvalidInput, what,
               ".colors: expected empty or 3 per vertex (", 3 * nv, "), got ", b.colors.size());
  VECSET_CHECK(b.uvs.empty() || b.uvs.size() == 2 * nv, ErrorCode::kInvalidInput, what,
               ".uvs: expected empty or 2 per vertex (", 2 * nv, "), got ", b.uvs.size());
  geometry::Mesh m;
  m.vertices.resize(nv);
  for (size_t i = 0; i < nv; ++i)
    m.vertices[i] = {b.positions[3 * i], b.positions[3 * i + 1], b.positions[3 * i + 2]};
  m.faces.resize(b.triangle_count());
  for (size_t f = 0; f < m.faces.size(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const int32_t v = b.triangles[3 * f + k];
      VECSET_CHECK(v >= 0 && static_cast<size_t>(v) < nv, ErrorCode::kInvalidInput, what,
                   ".triangles[", 3 * f + k, "] = ", v, " is not a vertex index (", nv,
                   " vertices)");
    }
    m.faces[f] = {b.triangles[3 * f], b.triangles[3 * f + 1], b.triangles[3 * f + 2]};
  }
  for (size_t i = 0; i < b.colors.size() / 3; ++i)
    m.colors.emplace_back(b.colors[3 * i], b.colors[3 * i + 1], b.colors[3 * i + 2]);
  for (size_t i = 0; i < b.uvs.size() / 2; ++i) m.uvs.emplace_back(b.uvs[2 * i], b.uvs[2 * i + 1]);
  if (!b.texture.empty())
    m.texture = std::make_shared<Image>(to_image(b.texture, what + ".texture"));
  m.base_color = {b.base_color[0], b.base_color[1], b.base_color[2], b.base_color[3]};
  return m;
}

MeshBuffer to_buffer(const geometry::Mesh& m) {
  MeshBuffer b;
  b.positions.reserve(3 * m.vertices.size());
  for (const auto& v : m.vertices) b.positions.insert(b.positions.end(), {v.x(), v.y(), v.z()});
  b.triangles.reserve(3 * m.faces.size());
  for (const auto& f : m.faces) b.triangles.insert(b.triangles.end(), {f.x(), f.y(), f.z()});
  for (const auto& c : m.colors) b.colors.insert(b.colors.end(), {c.x(), c.y(), c.z()});
  for (const auto& t : m.uvs) b.uvs.insert(b.uvs.end(), {t.x(), t.y()});
  if (m.texture) b.texture = to_buffer(*m.texture);
  for (int k = 0; k < 4; ++k) b.base_color[k] = m.base_color[k];
  return b;
}

render::ModelCamera to_model_camera(const ModelCamera& c) {
  render::ModelCamera m;
  m.orthographic = c.orthographic;
  m.distance = c.distance;
  m.fov_deg = c.fov_deg;
  m.ortho_half = c.ortho_half;
  m.image_size = c.image_size;
  m.background = geometry::Vec3(c.background[0], c.background[1], c.background[2]);
  return m;
}

ModelCamera to_public(const render::ModelCamera& m) {
  ModelCamera c;
  c.orthographic = m.orthographic;
  c.distance = m.distance;
  c.fov_deg = m.fov_deg;
  c.ortho_half = m.ortho_half;
  c.image_size = m.image_size;
  for (int k = 0; k < 3; ++k) c.background[k] = m.background[k];
  return c;
}

nlohmann::json camera_json(const render::ModelCamera& m) {
  nlohmann::json j{{"projection", m.orthographic ? "orthographic" : "perspective"},
                   {"distance", m.distance},
                   {"image_size", m.image_size},
                   {"background", {m.background.x(), m.background.y(), m.background.z()}},
                   {"frame", "model"}};
  if (m.orthographic)
    j["ortho_half"] = m.ortho_half;
  else
    j["fov_deg"] = m.fov_deg;
  return j;
}

void check_view_camera(const ViewCamera& c) {
  const CameraLimits l = camera_limits();
  auto within = [](float v, float lo, float hi) { return std::isfinite(v) && v >= lo && v <= hi; };
  VECSET_CHECK(within(c.azimuth_deg, -l.max_abs_azimuth_deg, l.max_abs_azimuth_deg),
               ErrorCode::kUsage, "--azimuth must lie in [", -l.max_abs_azimuth_deg, ", ",
               l.max_abs_azimuth_deg, "] degrees, got ", c.azimuth_deg);
  VECSET_CHECK(within(c.elevation_deg, -l.max_abs_elevation_deg, l.max_abs_elevation_deg),
               ErrorCode::kUsage, "--elevation must lie in [", -l.max_abs_elevation_deg, ", ",
               l.max_abs_elevation_deg, "] degrees, got ", c.elevation_deg);
  if (c.projection == Projection::kModel) return;  // the model's camera sets the rest
  VECSET_CHECK(within(c.distance, l.min_distance, l.max_distance), ErrorCode::kUsage,
               "--distance must lie in [", l.min_distance, ", ", l.max_distance, "], got ",
               c.distance);
  if (c.projection == Projection::kPerspective)
    VECSET_CHECK(within(c.fov_deg, l.min_fov_deg, l.max_fov_deg), ErrorCode::kUsage,
                 "--fov must lie in [", l.min_fov_deg, ", ", l.max_fov_deg, "] degrees, got ",
                 c.fov_deg);
  else
    VECSET_CHECK(within(c.ortho_half, l.min_ortho_half, l.max_ortho_half), ErrorCode::kUsage,
                 "--ortho-half must lie in [", l.min_ortho_half, ", ", l.max_ortho_half, "], got ",
                 c.ortho_half);
}

edit::EditInputs to_inputs(const ViewCamera& c, const render::ModelCamera& model,
                           sampling::FrameMode frame) {
  check_view_camera(c);
  edit::EditInputs in;
  in.azimuth_deg = c.azimuth_deg;
  in.elevation_deg = c.elevation_deg;
  in.distance = c.distance;
  in.fov_deg = c.fov_deg;
  in.orthographic = c.projection == Projection::kOrthographic;
  in.ortho_half = c.ortho_half;
  if (c.projection == Projection::kModel) {
    in.model_camera = model;
    in.frame = frame;
  }
  return in;
}

render::Camera to_camera(const ViewCamera& c, const geometry::Mesh& mesh,
                         const render::ModelCamera& model, sampling::FrameMode frame, int width,
                         int height) {
  edit::EditInputs in = to_inputs(c, model, frame);
  edit::check_edit_camera(in);
  if (in.model_camera) edit::place_model_camera(in, mesh, *in.model_camera, frame);
  return edit::view_camera(in, width, height);
}

namespace {
render::ModelCamera read_camera(const nlohmann::json& j, const std::string& path) {
  render::ModelCamera c;
  const std::string what = path + " camera";
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, what, ": expected a JSON object");
  std::string projection = "perspective";
  read_field(j, "projection", projection, what);
  VECSET_CHECK(projection == "perspective" || projection == "orthographic", ErrorCode::kCorrupt,
               what, ": field 'projection' is '", projection,
               "'; expected perspective or orthographic");
  c.orthographic = projection == "orthographic";
  read_field(j, "distance", c.distance, what);
  read_field(j, "fov_deg", c.fov_deg, what);
  read_field(j, "ortho_half", c.ortho_half, what);
  read_field(j, "image_size", c.image_size, what);
  std::vector<float> bg;
  read_field(j, "background", bg, what);
  if (!bg.empty()) {
    VECSET_CHECK(
        bg.size() == 3 &&
            std::all_of(bg.begin(), bg.end(), [](float v) { return v >= 0.f && v <= 1.f; }),
        ErrorCode::kCorrupt, what, ": field 'background' must be 3 numbers in [0, 1] (RGB)");
    c.background = geometry::Vec3(bg[0], bg[1], bg[2]);
  }
  VECSET_CHECK(c.distance > 0.f && c.distance <= 1000.f, ErrorCode::kCorrupt, what,
               ": field 'distance' is ", c.distance, "; expected more than 0, at most 1000");
  VECSET_CHECK(c.fov_deg > 0.f && c.fov_deg < 180.f, ErrorCode::kCorrupt, what,
               ": field 'fov_deg' is ", c.fov_deg, "; expected more than 0, less than 180");
  VECSET_CHECK(c.ortho_half > 0.f && c.ortho_half <= 1000.f, ErrorCode::kCorrupt, what,
               ": field 'ortho_half' is ", c.ortho_half, "; expected more than 0, at most 1000");
  VECSET_CHECK(c.image_size >= 16 && c.image_size <= 4096, ErrorCode::kCorrupt, what,
               ": field 'image_size' is ", c.image_size, "; expected 16 to 4096");
  return c;
}
}  // namespace

std::string domain_notice(const std::string& domain) {
  if (domain == "general") return {};
  return "this model knows only the toy world (unions of boxes, spheres, cylinders and other "
         "simple primitives in nine families); a real asset gives shredded or blob-like results. "
         "Load a TripoSG folder (--model) for real meshes.";
}

ModelDefaults model_defaults(const std::string& model_dir) {
  ModelDefaults d;
  const std::string path = fs::join(model_dir, "vecset_defaults.json");
  if (!fs::exists(path)) return d;
  const auto j = fs::read_json(path, "model defaults");
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, path, ": expected a JSON object");
  read_field(j, "extract_resolution", d.extract_resolution, path);
  read_field(j, "surface_points", d.surface_points, path);
  read_field(j, "mask_threshold", d.mask_threshold, path);
  if (j.contains("camera")) d.camera = read_camera(j.at("camera"), path);
  read_field(j, "domain", d.domain, path);
  VECSET_CHECK(d.domain == "general" || d.domain == "toy-world", ErrorCode::kCorrupt, path,
               ": field 'domain' is '", d.domain, "'; expected general or toy-world");
  // TripoSG's finest level is 512 cells and its encoder reads 204,800 points.
  VECSET_CHECK(d.extract_resolution >= 0 && d.extract_resolution <= 2048, ErrorCode::kCorrupt, path,
               ": extract_resolution is ", d.extract_resolution, "; expected 0 to 2048");
  VECSET_CHECK(d.surface_points > 0 && d.surface_points <= 10000000, ErrorCode::kCorrupt, path,
               ": surface_points is ", d.surface_points, "; expected 1 to 10000000");
  VECSET_CHECK(d.mask_threshold >= 0.f && d.mask_threshold < 1.f, ErrorCode::kCorrupt, path,
               ": mask_threshold is ", d.mask_threshold, "; expected 0 or more, less than 1");
  return d;
}

std::vector<int> extract_resolutions(const ExtractSettings& s, const ModelDefaults& model) {
  VECSET_CHECK(s.resolution >= 0, ErrorCode::kUsage, "--resolution must be >= 0, got ",
               s.resolution);
  VECSET_CHECK(s.octree_depth >= 0 && s.octree_depth <= 12, ErrorCode::kUsage,
               "--octree-depth must be in 0..12, got ", s.octree_depth);
  std::vector<int> ladder;
  if (s.resolution > 0)
    ladder = sampling::resolution_ladder(s.resolution);
  else if (s.octree_depth > 0)
    ladder = geometry::flash_ladder(s.octree_depth);
  else if (model.extract_resolution > 0)
    ladder = sampling::resolution_ladder(model.extract_resolution);
  else
    ladder = geometry::flash_ladder(9);
  if (s.dense) ladder = {ladder.back()};
  return ladder;
}

void rethrow_tensor_error(const std::exception& e) {
  std::string what = e.what();
  const auto cut = what.find("\nException raised from");
  if (cut != std::string::npos) what.resize(cut);
  throw Error(ErrorCode::kRuntime, "tensor error: " + what);
}

}  // namespace vecset::api
