// Closed analytic meshes (outward-facing, counter-clockwise seen from outside) for tests, demos and
// benchmarks.
#pragma once

#include "geometry/mesh.h"

namespace vecset::geometry {

// Axis-aligned box [lo, hi]: 8 vertices, 12 faces.
Mesh make_box(const Vec3& lo, const Vec3& hi);
// Icosphere: an icosahedron subdivided `subdivisions` times (20 * 4^s faces, 10 * 4^s + 2
// vertices), every vertex projected onto the sphere.
Mesh make_icosphere(int subdivisions, float radius = 1.f, const Vec3& center = Vec3::Zero());

}  // namespace vecset::geometry
