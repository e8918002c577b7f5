// Views of toy meshes: a serialisable camera description (the orbit convention of
// render/camera.h) and a thin wrapper over render::render that returns RGB over a background.
//
// Camera convention: the camera looks at the origin from
//   eye = distance * (cos(el) sin(az), sin(el), cos(el) cos(az)),
// +Y up. Azimuth 0, elevation 0 is the front view from +Z (image x = world +X, image y down =
// world -Y); azimuth 90 looks from +X; positive elevation raises the camera. Angles in degrees.
// Orthographic views show [-ortho_half * aspect, ortho_half * aspect] x [-ortho_half, ortho_half]
// (world units) around the origin; perspective views have the full vertical field of view fov_deg.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include "core/image.h"
#include "geometry/mesh.h"
#include "render/camera.h"

namespace vecset::toy {

struct View {
  float azimuth_deg = 0.f;
  float elevation_deg = 0.f;
  bool orthographic = true;
  float ortho_half = 1.f;  // orthographic: half height of the view at the origin
  float distance = 2.7f;   // from the origin to the eye
  float fov_deg = 40.f;    // perspective: full vertical angle
  int width = 64;
  int height = 64;

  render::Camera camera() const;
  // The same view of a scene scaled by s about the origin.
  View scaled(float s) const;
};

nlohmann::json to_json(const View& view);
// The largest view side a case file may ask for (views are rendered at their size).
constexpr int kMaxViewSide = 8192;
// Reads a view written by to_json; kCorrupt names the field that is missing, of another type or
// out of range.
View view_from_json(const nlohmann::json& j);

struct ViewOptions {
  int supersample = 2;                        // s x s rays per pixel
  Eigen::Vector3f background{1.f, 1.f, 1.f};  // white
  int threads = 1;                            // render threads (callers parallelise over shapes)
};

// RGB picture of the mesh (vertex colours, headlight shading of render::render) composited over
// the background. coverage (optional): 1-channel fraction of each pixel covered by the mesh.
Image render_view(const geometry::Mesh& mesh, const View& view, const ViewOptions& options = {},
                  Image* coverage = nullptr);

// Nearest-neighbour upscale by an integer factor (for inspection sheets).
Image upscale_nearest(const Image& image, int factor);

}  // namespace vecset::toy
