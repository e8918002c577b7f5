// Mesh extraction from an implicit field given as a batched query callback (a VAE decoder, an
// analytic SDF), by marching cubes over a dense grid or over a coarse-to-fine band of grids.
//
// Coarse-to-fine (TripoSG `flash_extract_geometry`, spec §4.1): the first level is a dense grid of
// r0 cells (r0 + 1 points per axis over [bound_min, bound_max]); each next level doubles the
// cells. From level l to l + 1:
//   1. mark the known voxels of level l whose sign differs from a 6-neighbour's (unknown and
//      out-of-range neighbours count as the voxel itself) or with |value| < band;
//   2. when l + 1 is not the last level, dilate the mark twice (3x3x3 box, Chebyshev radius 2);
//   3. coarse voxel (i, j, k) marks fine voxel (2i, 2j, 2k); dilate the fine mark once, or twice
//      at the last level;
//   4. query the field at every marked fine voxel; the others stay unknown (NaN).
// Marching cubes then runs on the last grid; unknown voxels produce no faces. A ladder with a
// single entry is the dense variant (VecSet-Edit: {255}, i.e. 256^3 points).
//
// Scale quirk of the reference: it maps vertex index v to v / 2^depth * size + bound_min, where
// 2^depth is the next power of two of the finest cell count (512 for 504 cells, 256 for 255), so
// its meshes are the true iso-surface scaled by 504/512 (or 255/256) about the min corner. By
// default this module returns the true geometry; `reference_scale` reproduces the reference.
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "geometry/marching.h"
#include "geometry/mesh.h"

namespace vecset::geometry {

// Fills out[0..n) with the field at the points xyz[3 * i .. 3 * i + 2] (world coordinates).
// Positive inside.
using FieldFn = std::function<void(const float* xyz, int64_t n, float* out)>;

struct ExtractOptions {
  float bound_min = -1.005f;  // the cube [bound_min, bound_max]^3 (TripoSG pipeline default)
  float bound_max = 1.005f;
  // Cells per axis of each level; each entry must be twice the previous. Default: TripoSG's
  // flash ladder for octree depth 9.
  std::vector<int> resolutions{63, 126, 252, 504};
  float band = 0.95f;  // |value| below this is "near the surface" (field units)
  float iso = 0.f;
  int64_t batch = 65536;         // points per field call
  bool reference_scale = false;  // reproduce the 504/512 (255/256) vertex scale of the reference
  // Where the levels after the first are refined (empty: everywhere). Only the marked voxels whose
  // point it accepts are queried; the others stay unknown. Farther than refine_margin() from every
  // point it rejects, the extraction is the whole one's (the marks near that border differ).
  std::function<bool(const Vec3&)> refine_where;
};

// How far inside the region that ExtractOptions::refine_where accepts the extraction equals the
// whole one: sum over the partial levels l >= 1 of what the next level's mark reads around a
// voxel (its 6 neighbours, h_l; the coarse dilations, 2 h_l before a level that is not the last;
// the fine dilations, h_(l+1) or 2 h_(l+1) at the last), plus a finest cell's diagonal.
float refine_margin(const ExtractOptions& options);

struct ExtractLevel {
  int cells = 0;
  int64_t queries = 0;
  double seconds = 0;  // wall time of the level, field queries included
};

struct ExtractResult {
  Mesh mesh;
  int64_t queries = 0;  // field evaluations over all levels
  std::vector<ExtractLevel> levels;
  double query_seconds = 0;     // time spent inside the field callback
  double marching_seconds = 0;  // time of the iso-surface pass
  double seconds = 0;           // total wall time
  MarchingStats marching;
  // The dense first level saw the surface (a voxel near it or a sign change): with refine_where,
  // an empty mesh then means only that the surface lies outside the refined region.
  bool first_level_surface = false;
};

// TripoSG's resolution ladder for an octree depth (spec §4.1): 63 * 2^k cells, k = 0 .. depth - 6
// (depth 9: 63, 126, 252, 504; depth 8: 63, 126, 252). Throws kUsage for depth < 6.
std::vector<int> flash_ladder(int depth);

// Runs the extraction. Throws kUsage for an empty or non-doubling ladder, a resolution below 2,
// an empty box or a batch below 1. NaN values returned by the field count as unknown.
ExtractResult extract_mesh(const FieldFn& field, const ExtractOptions& options = {});

// Samples the field on one dense grid of `cells` cells per axis (cells + 1 points).
ScalarGrid sample_dense(const FieldFn& field, int cells, float bound_min, float bound_max,
                        int64_t batch = 65536, int64_t* queries = nullptr);

}  // namespace vecset::geometry
