// Embree 3 scenes over a mesh's triangles, shared by closest points (geometry/closest_point.cpp,
// rtcPointQuery) and the ray caster (render/raycast.cpp, rtcIntersect1). Only in builds with
// Embree (VECSET_HAVE_EMBREE, set by geometry/CMakeLists.txt unless VECSET_RUNTIME_ONLY).
#pragma once

#ifdef VECSET_HAVE_EMBREE

#include <embree3/rtcore.h>

#include <string>

#include "geometry/mesh.h"

namespace vecset::geometry {

// The process's Embree device, created on first use. Throws kRuntime when Embree cannot start.
RTCDevice embree_device();

// A committed scene holding one triangle geometry (geomID 0; primID = face index) over `mesh`'s
// vertices and faces, copied. The caller releases it with rtcReleaseScene. Throws kRuntime naming
// `what` when Embree cannot allocate or build it.
RTCScene embree_triangle_scene(const Mesh& mesh, RTCBuildQuality quality, RTCSceneFlags flags,
                               const std::string& what);

}  // namespace vecset::geometry

#endif  // VECSET_HAVE_EMBREE
