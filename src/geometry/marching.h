// Iso-surface extraction from a regular scalar grid (marching cubes).
//
// Choice: classic marching cubes whose 256-case table is generated at start-up, not typed in.
// For every case the generator walks the six cube faces, joins the edge crossings of each face
// into oriented segments and chains the segments into closed loops; each loop is triangulated
// with chords that never lie on a cube face (so that no triangle edge can coincide with one of the
// neighbouring cell, which keeps every edge shared by exactly two triangles). A face with two
// diagonally opposite inside corners (the ambiguous face) always separates the inside corners. The
// decision depends only on the four corner signs of that face, so the two cells sharing a face make
// the same choice and the surface is watertight: a vertex is created once per grid edge and shared
// by every cell around that edge.
//
// Triangle count: a loop through k edge crossings gives k - 2 triangles, the same as the
// standard tables (1 to 5 triangles per surface cell, no extra vertices), i.e. roughly half the
// triangles of marching tetrahedra on the same grid.
//
// Conventions: values are positive inside; a corner is inside when value > iso. Faces are wound
// counter-clockwise seen from outside (positive signed volume for a closed surface). A cell with a
// NaN corner produces no faces (the surface has a hole there). Grid point (i, j, k) lies at
// origin + (i, j, k) * spacing; the values are stored with k fastest: values[(i * ny + j) * nz + k]
// (torch's "ij" meshgrid order for a grid indexed [x][y][z]).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include "geometry/mesh.h"

namespace vecset::geometry {

struct ScalarGrid {
  std::array<int64_t, 3> dims{0, 0, 0};  // grid points per axis (cells + 1)
  Vec3 origin{0, 0, 0};                  // world position of point (0, 0, 0)
  Vec3 spacing{1, 1, 1};                 // world step per index along x, y, z
  std::vector<float> values;             // dims[0] * dims[1] * dims[2], k fastest

  int64_t index(int64_t i, int64_t j, int64_t k) const { return (i * dims[1] + j) * dims[2] + k; }
  float at(int64_t i, int64_t j, int64_t k) const { return values[index(i, j, k)]; }
  Vec3 point(int64_t i, int64_t j, int64_t k) const {
    return Vec3(origin.x() + float(i) * spacing.x(), origin.y() + float(j) * spacing.y(),
                origin.z() + float(k) * spacing.z());
  }
  int64_t size() const { return dims[0] * dims[1] * dims[2]; }
};

struct MarchingStats {
  int64_t surface_cells = 0;  // cells that produced at least one triangle
  int64_t nan_cells = 0;      // cells skipped because a corner is NaN
};

// Extracts the iso-surface {value == iso}. Throws kShape when values.size() does not match dims or
// a dimension is below 2. Vertex positions are interpolated linearly along grid edges.
Mesh marching_cubes(const ScalarGrid& grid, float iso = 0.f, MarchingStats* stats = nullptr);

// The generated table, for inspection and tests: for case `mask` (bit c set when corner c is
// inside; corner c sits at offset (c & 1, (c >> 1) & 1, (c >> 2) & 1)), the triangles as triples
// of cube edge ids. Edge e = 4 * axis + the two other corner bits (lower axis first).
const std::vector<std::array<int, 3>>& marching_cubes_case(int mask);

}  // namespace vecset::geometry
