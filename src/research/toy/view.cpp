#include "toy/view.h"

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/json_field.h"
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
  constexpr const char* kWhat = "camera";
  VECSET_CHECK(j.is_object(), ErrorCode::kCorrupt, "camera: expected a JSON object, got ",
               j.dump());
  auto field = [&](const char* key) -> const nlohmann::json& {
    VECSET_CHECK(j.contains(key), ErrorCode::kCorrupt, "camera: missing field '", key, "'");
    return j.at(key);
  };
  View v;
  v.azimuth_deg = detail::json_number<float>(field("azimuth_deg"), "azimuth_deg", kWhat);
  v.elevation_deg = detail::json_number<float>(field("elevation_deg"), "elevation_deg", kWhat);
  const auto& projection = field("projection");
  const std::string proj = projection.is_string() ? projection.get<std::string>() : "";
  VECSET_CHECK(proj == "orthographic" || proj == "perspective", ErrorCode::kCorrupt,
               "camera: projection must be 'orthographic' or 'perspective', got ",
               projection.dump());
  v.orthographic = proj == "orthographic";
  v.ortho_half = detail::json_number<float>(field("ortho_half"), "ortho_half", kWhat);
  v.distance = detail::json_number<float>(field("distance"), "distance", kWhat);
  v.fov_deg = detail::json_number<float>(field("fov_deg"), "fov_deg", kWhat);
  v.width = detail::json_number<int>(field("width"), "width", kWhat);
  v.height = detail::json_number<int>(field("height"), "height", kWhat);
  // Views are rendered at this size: a bound, like the model folder's image sizes.
  VECSET_CHECK(v.width > 0 && v.height > 0 && v.width <= kMaxViewSide && v.height <= kMaxViewSide,
               ErrorCode::kCorrupt, "camera: width and height are ", v.width, " x ", v.height,
               "; expected 1 to ", kMaxViewSide, " each");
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
