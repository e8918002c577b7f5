// Detail-preserving texture baking: colours for an edited mesh from its source mesh and the edited
// view I_E. Per vertex of the edited mesh:
//   1. change detection: the distance to the source surface (changed when > tau), or the
//      render-space difference masks of six orthographic views (position maps, as the reference
//      code does), cleaned by shrinking then growing the changed set over the vertex adjacency;
//   2. unchanged: the source colour (texture or vertex colour) at the closest point of the source
//      surface, an exact transfer;
//   3. changed and visible from the edit camera (ray cast against the edited mesh, incidence
//      cosine >= min_cosine): I_E sampled bilinearly at the vertex's projection;
//   4. changed, not visible: the views of an external multi-view generator when a command is
//      configured (docs/texture.md, folder protocol), blended with cos^p weights; whatever is
//      still unknown is filled by diffusion over the surface (harmonic interpolation from the
//      known colours, which stay fixed).
// The result is the edited geometry (untouched, nothing subdivided) with per-vertex colours.
//
// Frames: both meshes and the camera are in the same (user) frame. tau defaults to 0.005 in the
// +-1 model frame, i.e. tau_user = 0.005 / frame_scale with frame_scale the user -> model scale
// (by default that of geometry::normalize_mesh(source): the largest extent becomes 1.9; for
// benchmark meshes in [-0.5, 0.5]^3 it is about 1.9, tau_user about 0.0026).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "geometry/mesh.h"
#include "render/camera.h"

namespace vecset::texture {

enum class ChangeDetection { kSurfaceDistance, kRenderSpace };

struct BakeOptions {
  // Change detection.
  ChangeDetection detection = ChangeDetection::kSurfaceDistance;
  float tau_model = 0.005f;  // in the +-1 model frame
  float tau = 0.f;           // user frame; > 0 overrides tau_model / frame_scale
  float frame_scale = 0.f;   // user -> model scale; 0: geometry::normalize_mesh(source).scale
  int shrink_rings = 1;      // clean-up: erode the changed set, then
  int grow_rings = 2;        // dilate it (rings of vertex neighbours)
  // Render-space masks (six orthographic views; also written for the multi-view generator).
  int view_size = 768;
  float tau_texture = 0.005f;  // mean |position difference| in the unit-normalised position map
  int mask_erode_kernel = 7, mask_erode_iterations = 2;
  int mask_dilate_kernel = 5, mask_dilate_iterations = 13;
  // Projection.
  float min_cosine = 0.2f;     // |n . view direction| below this: not usable (grazing)
  float cosine_power = 3.f;    // blend weight cos^p of multi-view views
  float visibility_eps = 0.f;  // ray-cast tolerance; 0: 1e-3 x the edited mesh's bbox diagonal
  // Diffusion fill.
  int diffusion_iterations = 2000;
  float diffusion_tolerance = 1e-5f;  // stop when no colour moves more than this
  // A multi-view generator's pictures of the six views (six_views; write_multiview_inputs
  // describes them), square, any size; empty: not used. The library never runs the generator.
  std::vector<Image> multiview_results;
  // Coarseness warning: mean edge length above this fraction of the bbox diagonal.
  float coarse_edge_fraction = 1.f / 200.f;
};

// Where each vertex's colour came from.
enum class ColorSource : uint8_t { kSource = 0, kEditView = 1, kMultiView = 2, kDiffused = 3 };

struct BakeStats {
  size_t vertices = 0;
  size_t changed = 0, projected = 0, multiview = 0, filled = 0;
  double changed_fraction = 0, projected_fraction = 0, multiview_fraction = 0, filled_fraction = 0;
  float tau_user = 0, tau_model = 0, frame_scale = 0;
  double mean_edge_length = 0;
  bool coarse = false;  // the edited mesh is coarse: vertex colours will look blurred
  int diffusion_iterations = 0;
  double seconds = 0;
  nlohmann::json to_json() const;
};

struct BakeResult {
  geometry::Mesh mesh;               // edited geometry with per-vertex colours
  std::vector<uint8_t> changed;      // per vertex, after clean-up
  std::vector<ColorSource> sources;  // per vertex
  std::vector<float> distances;      // per vertex: distance to the source surface (user frame)
  BakeStats stats;
};

// The camera of I_E: the benchmark's orbit convention (render::orbit_camera), sized like I_E.
render::Camera edit_camera(float azimuth_deg, float elevation_deg, float distance, float fov_deg,
                           int width, int height);

// Throws kInvalidInput for empty or non-finite meshes, an empty edited view, a camera whose size
// differs from I_E or multi-view results that are not six square pictures, kUsage for bad options.
BakeResult bake_texture(const geometry::Mesh& source, const geometry::Mesh& edited,
                        const Image& edited_view, const render::Camera& camera,
                        const BakeOptions& options = {});

// The exchange folder of a multi-view generator (docs/texture.md): views.json (format
// vecset-multiview-1: the six cameras, the edit camera, the position map's formula) and per view
// normal_i, position_i, coverage_i (the edited mesh), mask_i (what changed), prior_i (the source's
// colours), and edited_view.png. The generator writes result_0..5.png beside them.
void write_multiview_inputs(const geometry::Mesh& source, const geometry::Mesh& edited,
                            const Image& edited_view, const render::Camera& camera,
                            const BakeOptions& options, const std::string& folder);

// --- Building blocks (exposed for tests and tools) ---

// The tau actually used in the user frame, and the frame scale behind it.
float resolve_frame_scale(const geometry::Mesh& source, const BakeOptions& options);
float resolve_tau(const geometry::Mesh& source, const BakeOptions& options);

// Per vertex of `edited`: 1 when its distance to the source surface exceeds tau.
std::vector<uint8_t> distance_changes(const geometry::Mesh& source, const geometry::Mesh& edited,
                                      float tau, std::vector<float>* distances = nullptr);

// The six orthographic views around the source mesh (front +Z, right +X, back, left, top,
// bottom), centred on the source's bounding box with a half height of 1.1 x its largest half
// extent (the reference's 0.55 for meshes normalised to +-0.5).
std::vector<render::Camera> six_views(const geometry::Mesh& source, int size);
extern const char* const kSixViewNames[6];

// One view's maps of a mesh: position (p - centre) / (2 half) + 0.5 clamped to [0, 1], world
// normal (n + 1) / 2, coverage, albedo (unlit surface colour over 0.5 grey); background 0.
struct ViewMaps {
  Image position, normal, coverage, albedo;  // RGB, RGB, 1 channel, RGB
};
ViewMaps render_maps(const geometry::Mesh& mesh, const render::Camera& camera,
                     const geometry::Vec3& centre, float half);

struct RenderSpaceMasks {
  std::vector<render::Camera> cameras;
  std::vector<ViewMaps> edited, source;
  std::vector<Image> raw;      // mean |pos_edited - pos_source| > tau_texture
  std::vector<Image> cleaned;  // eroded, then dilated
  geometry::Vec3 centre{0, 0, 0};
  float half = 0.5f;
};
RenderSpaceMasks render_space_masks(const geometry::Mesh& source, const geometry::Mesh& edited,
                                    const BakeOptions& options);

// Per vertex: 1 when it is visible in some view (ray cast, incidence cosine >= min_cosine) whose
// cleaned mask is set at its projection; for a vertex that no view sees, `fallback` decides.
std::vector<uint8_t> mask_changes(const geometry::Mesh& edited, const RenderSpaceMasks& masks,
                                  const std::vector<uint8_t>& fallback, float visibility_eps,
                                  float min_cosine);

// Harmonic fill: colours of vertices with known[v] == 0 are replaced by the iterated average of
// their neighbours' colours (Gauss-Seidel, known colours fixed), starting from a breadth-first
// propagation. Components without any known vertex keep their input colours. Returns the number
// of iterations run.
int diffuse_colors(const geometry::Mesh& mesh, const std::vector<uint8_t>& known,
                   std::vector<geometry::Vec3>& colors, int max_iterations, float tolerance);

}  // namespace vecset::texture
