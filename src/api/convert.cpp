#include "api/convert.h"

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

edit::EditInputs to_inputs(const ViewCamera& c) {
  edit::EditInputs in;
  in.azimuth_deg = c.azimuth_deg;
  in.elevation_deg = c.elevation_deg;
  in.distance = c.distance;
  in.fov_deg = c.fov_deg;
  in.orthographic = c.orthographic;
  in.ortho_half = c.ortho_half;
  return in;
}

render::Camera to_camera(const ViewCamera& c, int width, int height) {
  return edit::view_camera(to_inputs(c), width, height);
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
