// Keeping the source's own mesh outside the edit (our addition to VecSet-Edit; docs/paper_map.md).
//
// A decoded edit re-meshes the whole object. Here the result is assembled from
//   * the source's own triangles wherever the edit did not act (positions, UVs, colours and
//     texture exactly as read; faces that straddle the boundary are cut, their new vertices
//     interpolated linearly along the cut edge, so the surface and its texture mapping stay the
//     same),
//   * the edited decode's triangles inside the change region, cut at the same boundary,
//   * a strip of bridge triangles that zips each cut loop of the source to the nearest cut loop
//     of the edited decode, so that a closed source gives a closed result.
//
// The change region R (change_region): a voxel grid over the decode box in the edit's model
// frame, marked where the edit acted, and only where it was allowed to act (the point projects
// into the grown 2-D mask of the edit view):
//   * appeared or moved: a vertex of the edited decode lies farther than tau from the source's
//     round trip, unless it lies in front of (or on) a source surface that I_E shows unchanged
//     (it would be seen there: drift of the decode);
//   * went away, as I_E shows: a point of the source projects onto I_E's background (whatever
//     the decode did there);
//   * lost: a vertex of the round trip lies farther than tau from the edited decode, unless I_E
//     shows the object there just as I_S did (then the decode broke it, and the source keeps it).
// The marks grow by `margin` voxels; then the voxels of such broken points, and those of the
// source's surface that I_E shows unchanged (visible, within depth_band of the visible depth), are
// taken out again, so that the growth does not eat source parts next to the edit. So are the
// source's hidden parts (keep_hidden): behind the first solid that the mask's rays pass through,
// what the view cannot show is not the edit's; the decode's changes there are its drift. The
// result is smoothed into a field phi (trilinear, > 0 inside R).
//
// Inside R the decode is carved by what I_E shows: within the mask frustum, whatever projects onto
// I_E's background would be visible in I_E and is not there; wherever I_E shows the source
// unchanged, whatever lies in front of its visible surface would hide it. The decode is cut along
// both (the same linear cut). Cut loops that find no partner on the other side (of the source or
// of the decode, the carving's included) are capped with a fan about their centroid.
//
// An empty change region returns the source mesh itself.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include <nlohmann/json.hpp>

#include "geometry/frame.h"
#include "geometry/mesh.h"

namespace vecset::edit {

struct KeepSourceOptions {
  bool enabled = true;
  float tau = 0.02f;         // change threshold, model frame (the decode box is +-1)
  int grid = 64;             // change-region voxels per axis over the decode box
  int margin = 1;            // voxels the marked region grows by (docs/benchmarks.md: 1 beat 2)
  float mask_grow = 0.03f;   // the 2-D mask grows by this fraction of the view's width
  float max_gap = 0.1f;      // model frame: cut loops farther apart than this are not zipped
  float depth_band = 0.04f;  // model frame: "on the visible surface" along the view ray
  bool keep_hidden = true;   // the source keeps its parts hidden behind the first solid in view
  nlohmann::json to_json() const;
  void check() const;  // throws kUsage naming the field
};

// The change region as a field over the decode box: phi(p) > 0 inside.
struct ChangeRegion {
  int n = 0;                    // voxels per axis
  float lo = 0, cell = 0;       // box corner and voxel size (model frame)
  std::vector<uint8_t> marked;  // n^3 after growth (x fastest)
  std::vector<float> field;     // n^3 smoothed indicator
  int64_t seed_voxels = 0;      // marked before growth
  bool empty() const { return seed_voxels == 0; }
  int64_t voxels() const;
  double volume() const { return static_cast<double>(voxels()) * cell * cell * cell; }
  // Trilinear field at a model-frame point, minus 0.5 (outside the box: -0.5).
  float phi(const geometry::Vec3& p) const;
};

// What the edit view says about a model-frame point (an empty function: nothing known).
struct EditViewTests {
  std::function<bool(const geometry::Vec3&)> allowed;  // projects into the (grown) mask
  // I_E's silhouette at the projection, continuous: > 0 on the object, < 0 on the background.
  std::function<float(const geometry::Vec3&)> silhouette;
  std::function<bool(const geometry::Vec3&)> seen_same;  // I_E equals I_S at the projection
  // View depth of p minus the source's visible depth at its pixel (model frame; +inf where the
  // source is not seen there).
  std::function<float(const geometry::Vec3&)> depth_behind;
  // p lies in a part of the source that the edit view cannot see: behind the first solid the
  // ray of its pixel passes through, at a pixel where I_E shows the object (where I_E shows the
  // background, everything along the ray went away).
  std::function<bool(const geometry::Vec3&)> hidden;
  bool seen_empty(const geometry::Vec3& p) const { return silhouette && silhouette(p) < 0.f; }
  bool is_hidden(const geometry::Vec3& p) const { return hidden && hidden(p); }
  // p lies in front of, or within `band` behind, a source surface that I_E shows unchanged.
  bool seen_unchanged_front(const geometry::Vec3& p, float band) const;
  // p lies within `band` of a source surface that I_E shows unchanged (the visible surface).
  bool seen_unchanged_surface(const geometry::Vec3& p, float band) const;
};

// `source_model` is the source mesh in the model frame (its vertices and face centres are tested
// against I_E's background).
ChangeRegion change_region(const geometry::Mesh& source_model, const geometry::Mesh& edited_model,
                           const geometry::Mesh& roundtrip_model, const EditViewTests& view,
                           const KeepSourceOptions& options);

// One side of a mesh cut by a per-vertex field: keeps the part where phi < 0 (keep_inside false)
// or phi >= 0 (keep_inside true). Whole faces keep their vertices; a straddling face is cut along
// the linear zero of phi on its edges, new vertices interpolating position, UV and colour.
// `cut` (per output vertex) marks the vertices made on cut edges, and those marked in
// `cut_before` (per input vertex) when given (a second cut of a cut mesh).
geometry::Mesh clip_mesh(const geometry::Mesh& mesh, const std::vector<float>& phi,
                         bool keep_inside, std::vector<uint8_t>* cut = nullptr,
                         const std::vector<uint8_t>* cut_before = nullptr);

// Closed loops of boundary edges between cut vertices, as vertex indices in the order of the
// mesh's boundary half-edges. Vertices at the same position are one point (UV seams).
// Chains that do not close are left out and counted in *open_chains when given.
std::vector<std::vector<int>> cut_loops(const geometry::Mesh& mesh, const std::vector<uint8_t>& cut,
                                        int* open_chains = nullptr);

// The bridge between loop a (of one mesh) and loop b (of the other, opposite orientation):
// triangles over the points a[0..n) then b[0..m) (indices n + j), oriented like both meshes.
std::vector<geometry::Tri> zip_loops(const std::vector<geometry::Vec3>& a,
                                     const std::vector<geometry::Vec3>& b);

struct KeptSource {
  geometry::Mesh kept;   // the source's part (user frame, its own attributes)
  geometry::Mesh added;  // the edited decode's part and the bridges (user frame, no colours)
  int64_t source_faces_kept = 0, source_faces_cut = 0, source_faces = 0;
  int loops_zipped = 0, loops_capped = 0;
  int loops_open = 0;        // cut chains on either side that do not close (left open)
  int64_t carved_faces = 0;  // faces of the decode inside R that I_E's silhouette cut or removed
  double seam_length = 0;    // user frame, the kept side's cut loops
  double max_gap = 0;        // user frame: farthest kept-loop point from the other side's loop
  double region_volume = 0;  // model frame
  bool region_empty = false;
  double seconds = 0;
  nlohmann::json to_json() const;
};

// Assembles the result from the source (user frame), the edited decode and the round trip (both
// model frame). `to_model` maps the user frame to the model frame.
KeptSource keep_source(const geometry::Mesh& source_user, const geometry::Mesh& edited_model,
                       const geometry::Mesh& roundtrip_model, const geometry::Similarity& to_model,
                       const EditViewTests& view, const KeepSourceOptions& options);

// kept + added as one mesh (the kept part's vertices first, in order). Colours: none when neither
// part has any; otherwise per vertex, each part's own vertex colours, or its texture at the vertex
// (geometry::surface_color), or its base colour. A textured kept part thus becomes vertex-coloured
// in the merged mesh; write_kept_source keeps it textured.
geometry::Mesh merge_parts(const geometry::Mesh& kept, const geometry::Mesh& added);

}  // namespace vecset::edit
