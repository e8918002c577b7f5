// Area-weighted uniform sampling of a triangle mesh surface (the distribution of
// trimesh.sample.sample_surface): a face is drawn with probability area / total area, then a point
// uniformly inside it by the parallelogram fold (r1, r2 ~ U[0,1); when r1 + r2 > 1 both are
// replaced by 1 - r). Normals are the unit face normals of the sampled faces (not interpolated),
// as VecSet-Edit feeds the TripoSG encoder.
//
// Randomness: std::mt19937_64 seeded with `seed`, three 53-bit uniform doubles per point (face,
// r1, r2) in point order, single-threaded, so the output depends only on the mesh and the seed
// (not on the thread count). It does not reproduce NumPy's stream: same distribution, other draws.
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::geometry {

struct SurfaceSamples {
  std::vector<Vec3> points;
  std::vector<Vec3> normals;  // unit face normal of face_ids[i]
  std::vector<int> face_ids;
  std::vector<Vec2> barycentrics;  // (b1, b2): point = (1-b1-b2) v0 + b1 v1 + b2 v2

  size_t size() const { return points.size(); }
};

// Throws kInvalidInput for an empty mesh or one of zero total area, kUsage for count < 0.
SurfaceSamples sample_surface(const Mesh& mesh, int64_t count, uint64_t seed);

// Colour of each sample (geometry::surface_color: texture, vertex colour or base colour).
std::vector<Vec3> sample_colors(const Mesh& mesh, const SurfaceSamples& samples);

// Interleaved [x y z nx ny nz] per point, the layout of TripoSG's encoder input [1, N, 6].
std::vector<float> points_with_normals(const SurfaceSamples& samples);

}  // namespace vecset::geometry
