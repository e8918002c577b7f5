// VecSet-Edit on toy cases: the edit job of a case (views, mask and camera straight from the case,
// no files), the plain round trip of its source mesh, and the region Chamfer figures that say how
// far an edit kept the unedited part and moved the edited one (benchmark frame throughout).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "edit/mesh_edit.h"
#include "eval/metrics.h"
#include "sampling/pipeline.h"
#include "toy/cases.h"

namespace vecset::eval {

enum class ToyMask {
  kRegion,      // region_mask: the projection of the edit-region box (Edit3D-Bench's 2d_mask)
  kDifference,  // mask: where I_S and I_E differ, dilated
};

// The job of `c` as load_edit_job would build it from the case's files; `dir` names the paths
// recorded in reports (source.glb, source_view.png, edited_view.png, mask.png).
edit::EditJob toy_edit_job(const toy::ToyCase& c, ToyMask mask = ToyMask::kRegion,
                           const std::string& dir = ".");

// Encode -> decode of the case's source mesh in the benchmark frame (the edit's floor).
geometry::Mesh toy_roundtrip(sampling::Pipeline& pipeline, const toy::ToyCase& c,
                             const sampling::EncodeOptions& encode,
                             const geometry::ExtractOptions& extract);

struct ToyEditFigures {
  RegionChamfer kept;              // outside the region: result vs source (preservation)
  RegionChamfer moved;             // inside the region: result vs target
  RegionChamfer untouched;         // inside the region: source vs target (no edit at all)
  nlohmann::json to_json() const;  // NaN figures as null
};

// Query points [1, T, 3] (any device) as a list of points.
std::vector<Vec3> points_of(const torch::Tensor& query_points);

// The VecSet geometry property (paper §4.1, Table 1) on a toy case: the tokens whose query points
// lie in the case's edit region, decoded alone, against the full decode inside that region
// (Chamfer of the samples of both inside the region, benchmark frame).
struct GeometryPropertyFigure {
  int64_t tokens = 0, tokens_in_region = 0;
  RegionChamfer chamfer;  // NaN when no token lies in the region or a side has no surface there
  nlohmann::json to_json() const;
};
GeometryPropertyFigure geometry_property(sampling::Pipeline& pipeline, const toy::ToyCase& c,
                                         const sampling::EncodeOptions& encode,
                                         const geometry::ExtractOptions& extract,
                                         const ChamferOptions& chamfer = {});

ToyEditFigures score_toy_edit(const toy::ToyCase& c, const geometry::Mesh& result,
                              const ChamferOptions& options = {});

}  // namespace vecset::eval
