#include "toy/view.h"

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "render/renderer.h"

namespace vecset::toy {

render::Camera View::camera() const {
  return orthographic
             ? render::ortho_camera(azimuth_deg, elevation_deg, distance, ortho_half, width, height)
             : render::orbit_camera(azimuth_deg, elevation_deg, distance, fov_deg, width, height);
}

View View::scaled(float s) const {
  View v = *this;
  v.ortho_half *= s;
  v.distance *= s;
  return v;
}

nlohmann::json to_json(const View& v) {
  return {{"azimuth_deg", v.azimuth_deg},
          {"elevation_deg", v.elevation_deg},
          {"projection", v.orthographic ? "orthographic" : "perspective"},
          {"ortho_half", v.ortho_half},
          {"distance", v.distance},
          {"fov_deg", v.fov_deg},
          {"width", v.width},
          {"height", v.height}};
}

View view_from_json(const nlohmann::json& j) {
  View v;
  try {
    v.azimuth_deg = j.at("azimuth_deg").get<float>();
    v.elevation_deg = j.at("elevation_deg").get<float>();
    const std::string proj = j.at("projection").get<std::string>();
    VECSET_CHECK(proj == "orthographic" || proj == "perspective", ErrorCode::kCorrupt,
                 "camera: projection must be 'orthographic' or 'perspective', got '", proj, "'");
    v.orthographic = proj == "orthographic";
    v.ortho_half = j.at("ortho_half").get<float>();
    v.distance = j.at("distance").get<float>();
    v.fov_deg = j.at("fov_deg").get<float>();
    v.width = j.at("width").get<int>();
    v.height = j.at("height").get<int>();
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, "camera: ", e.what());
  }
  VECSET_CHECK(v.width > 0 && v.height > 0, ErrorCode::kCorrupt,
               "camera: width and height must be positive");
  return v;
}

Image render_view(const geometry::Mesh& mesh, const View& view, const ViewOptions& opt,
                  Image* coverage) {
  render::RenderOptions ro;
  ro.supersample = opt.supersample;
  ro.threads = opt.threads;
  ro.background = opt.background;
  const render::RenderResult r = render::render(mesh, view.camera(), ro);
  if (coverage) *coverage = r.mask;
  return composite_over(r.color, opt.background.x(), opt.background.y(), opt.background.z());
}

Image upscale_nearest(const Image& image, int factor) {
  VECSET_CHECK(factor >= 1, ErrorCode::kUsage, "upscale_nearest: factor must be >= 1");
  Image out(image.width * factor, image.height * factor, image.channels);
  for (int y = 0; y < out.height; ++y)
    for (int x = 0; x < out.width; ++x)
      for (int c = 0; c < image.channels; ++c)
        out.at(x, y, c) = image.at(x / factor, y / factor, c);
  return out;
}

}  // namespace vecset::toy
