// Exact point-to-mesh distance: closest point on a triangle (Ericson, Real-Time Collision
// Detection, 5.1.5, Voronoi-region test) over the faces found by a bounding-volume hierarchy:
// Embree 3's (rtcPointQuery) where the build has Embree, else one of our own (axis-aligned boxes,
// median split on the longest axis, leaves of <= 4 faces, nearest-child-first traversal with
// box-distance pruning). Both give the same result: the smallest distance, and among faces at that
// very distance the lowest face index. Used to find, for each point of an edited mesh, the
// distance to the source surface and the source face + barycentrics (texture transfer).
#pragma once

#include <limits>
#include <memory>
#include <mutex>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::geometry {

struct ClosestPoint {
  float distance = std::numeric_limits<float>::infinity();  // Euclidean, unsquared
  int face = -1;
  Vec2 barycentrics{0, 0};  // (b1, b2) of `point` in `face`
  Vec3 point{0, 0, 0};
};

// Closest point on triangle (a, b, c) to p; returns it and writes its barycentrics (b1, b2).
Vec3 closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c,
                               Vec2* barycentrics);

class SurfaceLocator {
 public:
  // Keeps a copy of the vertices and faces. Throws kInvalidInput for an empty mesh. `embree`:
  // closest() through Embree where the build has it (false: our BVH, for comparisons).
  explicit SurfaceLocator(const Mesh& mesh, bool embree = true);
  ~SurfaceLocator();
  SurfaceLocator(const SurfaceLocator&) = delete;
  SurfaceLocator& operator=(const SurfaceLocator&) = delete;
  // Whether closest() goes through Embree.
  bool uses_embree() const { return embree_ != nullptr; }

  ClosestPoint closest(const Vec3& p) const;
  // Parallel over points (at::parallel_for); the result does not depend on the thread count.
  std::vector<ClosestPoint> closest(const std::vector<Vec3>& points) const;
  // Distances only.
  std::vector<float> distances(const std::vector<Vec3>& points) const;
  // Number of faces the ray origin + t * dir (t > 0) crosses (Moller-Trumbore in double).
  // `ambiguous` is set when a crossing lies within a relative 1e-7 of an edge or vertex, or the
  // origin on a face, where counting may be wrong; callers then use another test. Always our BVH
  // (built on first use where Embree answers closest()): Embree's rays are single precision and
  // report one hit, not the near-edge cases this test must detect.
  int ray_crossings(const Vec3& origin, const Vec3& dir, bool* ambiguous) const;

 private:
  struct Node {
    Eigen::Vector3f lo, hi;
    int first = 0, count = 0;  // leaf: faces order_[first, first + count)
    int left = -1, right = -1;
  };
  struct Embree;
  int build(int first, int count, int depth) const;
  const std::vector<Node>& bvh() const;  // builds it once, thread-safe
  ClosestPoint closest_bvh(const Vec3& p) const;
  std::vector<Vec3> vertices_;
  std::vector<Tri> faces_;
  mutable std::once_flag bvh_once_;
  mutable std::vector<int> order_;  // face ids in leaf order
  mutable std::vector<Node> nodes_;
  std::unique_ptr<Embree> embree_;
};

}  // namespace vecset::geometry
