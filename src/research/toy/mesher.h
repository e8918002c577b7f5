// Meshes of toy shapes straight from the analytic SDF: dual contouring on a regular grid over
// [-bound, bound]^3 (one vertex per surface cell placed by a quadric fit to the exact edge normals,
// which keeps the sharp edges of boxes and cylinders), then every vertex Newton-projected onto the
// exact zero set. A narrow band (blocks far from the surface are skipped) keeps it fast.
// The mesh is closed where every part is thicker than a cell; faces wind outward.
#pragma once

#include <vector>

#include "geometry/mesh.h"
#include "toy/world.h"

namespace vecset::toy {

struct MeshOptions {
  int resolution = 64;  // cells per axis
  float bound = 1.f;    // grid covers [-bound, bound]^3
  bool sharp = true;    // quadric vertex placement (else the mean of the edge crossings)
  bool project = true;  // Newton-project vertices onto the exact zero set
  bool colors = true;   // vertex colours from the nearest part
};

// vertex_part (optional) gets, per vertex, the index of the nearest part of `shape`.
geometry::Mesh mesh_shape(const Shape& shape, const MeshOptions& options = {},
                          std::vector<int>* vertex_part = nullptr);

// Moves p onto the zero set of the shape's SDF by Newton steps p -= f grad / |grad|^2. Returns
// false (leaving p at its last iterate) when |f| > tol after max_iter steps.
bool project_to_surface(const Shape& shape, Vec3& p, int max_iter = 8, float tol = 1e-6f);

}  // namespace vecset::toy
