// Ray-triangle queries against one mesh: Embree 3 when the build has it (VECSET_HAVE_EMBREE), and
// a bounding-volume hierarchy of our own (binned SAH, Moeller-Trumbore) everywhere, so that
// runtime-only builds render too. Both report the closest hit with the barycentrics of vertices 1
// and 2 of the face (geometry::surface_color's b1, b2). Triangles are two-sided.
#pragma once

#include <limits>
#include <memory>

#include "geometry/mesh.h"

namespace vecset::render {

using geometry::Vec3;

struct Hit {
  float t = std::numeric_limits<float>::infinity();  // distance along the (unit) ray direction
  int face = -1;                                     // -1: no hit
  float b1 = 0, b2 = 0;                              // barycentrics of face vertices 1 and 2
  bool hit() const { return face >= 0; }
};

enum class Backend { kAuto, kEmbree, kBvh };

class RayCaster {
 public:
  // Builds the acceleration structure over `mesh` (which must outlive nothing: the geometry is
  // copied). kAuto picks Embree when available. Throws kUnsupported for kEmbree in a build
  // without it, kInvalidInput for an invalid mesh.
  explicit RayCaster(const geometry::Mesh& mesh, Backend backend = Backend::kAuto);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  // Closest hit with t in [t_near, t_far]; thread-safe.
  Hit intersect(const Vec3& origin, const Vec3& dir, float t_near = 0.f,
                float t_far = std::numeric_limits<float>::infinity()) const;
  // Whether anything is hit with t in [t_near, t_far].
  bool occluded(const Vec3& origin, const Vec3& dir, float t_near, float t_far) const;

  Backend backend() const { return backend_; }
  static bool embree_available();

 private:
  struct Bvh;
  struct Embree;
  Backend backend_;
  std::unique_ptr<Bvh> bvh_;
  std::unique_ptr<Embree> embree_;
};

}  // namespace vecset::render
