// Per-case geometry metrics of the toy benchmark (docs/benchmarks.md). All meshes are in the
// benchmark frame (toy cases: model frame / 2), the edit region is a closed volume mesh.
//
// * unedited_chamfer: the Edit3D-Bench CD recipe (geometry/metrics.h): area-uniform surface samples
//   of both meshes, samples inside the edit-region volume removed, voxel downsampling, symmetric
//   mean nearest-neighbour distance (not squared). Both meshes are sampled with the SAME seed
//   (the reference is unseeded), so identical meshes score exactly 0.
// * unedited_surface_chamfer: the same samples (not voxel-downsampled: a voxel's mean point lies
//   off a curved surface), each measured to the other mesh's surface instead of to its samples (0.5
//   * (mean source-sample to result surface + mean result-sample to source surface)).
//   Point-to-point Chamfer has a floor where two meshes are one surface triangulated differently (a
//   source cut and re-joined): their samples differ, and at 20480 samples that floor is about 0.004
//   on the toy shapes. Point-to-surface is 0 there, so it can tell a result that keeps the source
//   from one that is merely close to it.
// * edited_chamfer_to_target: the same recipe restricted to the samples INSIDE the edit region,
//   between a method's result and the true edited mesh.
// * selection precision / recall: a method's selected tokens against the relevant tokens (those
//   whose query points lie in the edit region or the changed part).
#pragma once

#include <cstdint>
#include <vector>

#include "geometry/mesh.h"
#include "toy/cases.h"

namespace vecset::eval {

using geometry::Mesh;
using geometry::Vec3;
using vecset::Image;

struct ChamferOptions {
  int64_t samples = 20480;  // surface samples per mesh, before region filtering
  float voxel = 0.01f;      // voxel downsampling size; <= 0 skips it
  uint64_t seed = 0;        // one seed for both meshes
};

struct RegionChamfer {
  double chamfer = 0;                 // NaN when either side keeps no point
  size_t a_points = 0, b_points = 0;  // kept points after filtering and downsampling
  // unedited_surface_chamfer only: the two directions (a's samples to b's surface: what b lost
  // or moved of a; b's samples to a's surface: what b has that a has not).
  double a_to_b = 0, b_to_a = 0;
};

// Samples of `mesh` kept by the region filter: keep_inside false keeps the points outside
// `region` (null region: all points), true the points inside it.
std::vector<Vec3> region_samples(const Mesh& mesh, const Mesh* region, bool keep_inside,
                                 const ChamferOptions& options);

// Chamfer between `source` and `result` outside the edit region (null: no removal).
RegionChamfer unedited_chamfer(const Mesh& source, const Mesh& result, const Mesh* region,
                               const ChamferOptions& options = {});
// The same samples measured to the other mesh's surface (unedited_surface_chamfer above).
RegionChamfer unedited_surface_chamfer(const Mesh& source, const Mesh& result, const Mesh* region,
                                       const ChamferOptions& options = {});
// Chamfer between `result` and `target` inside the edit region.
RegionChamfer edited_chamfer_to_target(const Mesh& result, const Mesh& target, const Mesh& region,
                                       const ChamferOptions& options = {});

struct SelectionScore {
  double precision = 0;  // |S and R| / |S|; NaN when nothing is selected
  double recall = 0;     // |S and R| / |R|; NaN when nothing is relevant
  size_t selected = 0, relevant = 0, hits = 0;
};

// `selected` and `relevant` are token indices (any order, duplicates ignored).
SelectionScore selection_score(const std::vector<int64_t>& selected,
                               const std::vector<int64_t>& relevant);

// Indices of the query points that lie inside the closed `region` mesh (winding number), sorted.
// `scale` maps the points into the region's frame first (toy cases: 1 / kModelScale for
// model-frame query points).
std::vector<int64_t> tokens_inside(const Mesh& region, const std::vector<Vec3>& points,
                                   float scale = 1.f);

// psnr_masked of the benchmark (geometry::masked_psnr, unedited pixels: mask == 0) with identical
// included pixels scored as `cap` dB instead of being skipped; NaN when no pixel is included.
constexpr double kPsnrCap = 100.0;
double psnr_masked_capped(const Image& a, const Image& b, const Image* mask, double cap = kPsnrCap);

// Geometry scores of one toy case for one method's result mesh (benchmark frame): the unedited
// Chamfer against the case's source and the edited Chamfer against its true target, both with the
// case's edit-region volume.
struct CaseGeometryScore {
  RegionChamfer unedited, unedited_surface, edited;
};
CaseGeometryScore score_toy_case(const toy::ToyCase& c, const Mesh& result,
                                 const ChamferOptions& options = {});

}  // namespace vecset::eval
