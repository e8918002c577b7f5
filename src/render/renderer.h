// Ray-casting renderer: one primary ray per sample, no secondary rays. Every render produces all
// passes at once (the ray cast dominates the cost):
//   color   RGBA: surface colour (texture, vertex colour or base colour: geometry::surface_color)
//           times ambient + diffuse * |n . v| (a headlight at the camera), or the unlit colour;
//           alpha = coverage; RGB under alpha 0 is `background`.
//   normal  RGBA: world-space unit face normal (interpolated vertex normals with smooth_normals)
//           mapped to (n + 1) / 2, as wound (outward for a consistently wound mesh).
//   mask    1 channel: coverage in [0, 1].
//   depth   float per pixel: view depth (distance along the camera's forward axis) of the pixel
//           centre ray; +inf where it hits nothing.
//   face_id int per pixel: the face hit by the pixel centre ray, -1 where it hits nothing.
// With supersample s > 1, colour, normal and mask average s x s stratified samples per pixel;
// depth and face_id always come from the pixel-centre ray. Rows are shared among std::threads.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/image.h"
#include "geometry/mesh.h"
#include "render/camera.h"
#include "render/raycast.h"

namespace vecset::render {

enum class Pass { kColor, kNormal, kDepth, kMask, kFaceId };
// "color", "normal", "depth", "mask", "face"; throws kUsage otherwise.
Pass parse_pass(const std::string& name);

struct RenderOptions {
  int supersample = 1;  // samples per pixel along each axis
  int threads = 0;      // 0: std::thread::hardware_concurrency()
  bool shading = true;  // false: unlit surface colour
  float ambient = 0.35f;
  float diffuse = 0.65f;
  bool smooth_normals = false;  // area-weighted vertex normals, interpolated (shading and pass)
  Vec3 background{0, 0, 0};
  Backend backend = Backend::kAuto;
};

struct RenderResult {
  Image color;                   // RGBA
  Image normal;                  // RGBA
  Image mask;                    // 1 channel
  std::vector<float> depth;      // width * height, row-major
  std::vector<int32_t> face_id;  // width * height, row-major
  int width = 0, height = 0;

  // Depth as a grey RGBA image: nearest hit white, farthest hit dark grey (0.2), background
  // transparent. `near`/`far` <= 0: taken from the hits.
  Image depth_image(float near = 0.f, float far = 0.f) const;
  // The face-id pass as a colour-coded RGBA image (a fixed hash colour per face).
  Image face_image() const;
  // The image of one pass, as written by `vecset render --pass`.
  Image pass_image(Pass pass) const;
};

RenderResult render(const geometry::Mesh& mesh, const Camera& camera,
                    const RenderOptions& options = {});
// Same, reusing a ray caster built over `mesh` (for several views of one mesh).
RenderResult render(const RayCaster& caster, const geometry::Mesh& mesh, const Camera& camera,
                    const RenderOptions& options = {});
// Renders one mesh from several cameras, building the acceleration structure once.
std::vector<RenderResult> render_views(const geometry::Mesh& mesh,
                                       const std::vector<Camera>& cameras,
                                       const RenderOptions& options = {});

// Area-weighted unit vertex normals (zero for isolated vertices).
std::vector<Vec3> vertex_normals(const geometry::Mesh& mesh);

}  // namespace vecset::render
