#include "eval/toy_edit.h"

#include <cmath>

#include "core/fs.h"
#include "geometry/frame.h"

namespace vecset::eval {

edit::EditJob toy_edit_job(const toy::ToyCase& c, ToyMask mask, const std::string& dir) {
  edit::EditJob job;
  job.inputs.mesh_path = fs::join(dir, "source.glb");
  job.inputs.source_view_path = fs::join(dir, "source_view.png");
  job.inputs.edited_view_path = fs::join(dir, "edited_view.png");
  job.inputs.mask_path = fs::join(dir, "mask.png");
  job.inputs.azimuth_deg = c.view.azimuth_deg;
  job.inputs.elevation_deg = c.view.elevation_deg;
  job.inputs.orthographic = c.view.orthographic;
  job.inputs.ortho_half = c.view.ortho_half;
  job.inputs.distance = c.view.distance;
  job.inputs.fov_deg = c.view.fov_deg;
  job.mesh = c.source_mesh;
  job.source_view = c.source_view;
  job.edited_view = c.edited_view;
  job.mask = mask == ToyMask::kRegion ? c.region_mask : c.mask;
  return job;
}

geometry::Mesh toy_roundtrip(sampling::Pipeline& pipeline, const toy::ToyCase& c,
                             const sampling::EncodeOptions& encode,
                             const geometry::ExtractOptions& extract) {
  const auto frame = sampling::choose_frame(c.source_mesh, sampling::FrameMode::kBench);
  const auto enc =
      pipeline.encode_mesh(geometry::transformed(c.source_mesh, frame.to_model), encode);
  auto dec = pipeline.decode_to_mesh(enc.latents, extract);
  return geometry::transformed(dec.mesh, frame.to_user());
}

std::vector<Vec3> points_of(const torch::Tensor& query_points) {
  auto p = query_points.reshape({-1, 3}).to(torch::kCPU).to(torch::kFloat32).contiguous();
  std::vector<Vec3> out(static_cast<size_t>(p.size(0)));
  const float* d = p.data_ptr<float>();
  for (size_t i = 0; i < out.size(); ++i) out[i] = Vec3(d[3 * i], d[3 * i + 1], d[3 * i + 2]);
  return out;
}

GeometryPropertyFigure geometry_property(sampling::Pipeline& pipeline, const toy::ToyCase& c,
                                         const sampling::EncodeOptions& encode,
                                         const geometry::ExtractOptions& extract,
                                         const ChamferOptions& chamfer) {
  const auto frame = sampling::choose_frame(c.source_mesh, sampling::FrameMode::kBench);
  const auto enc =
      pipeline.encode_mesh(geometry::transformed(c.source_mesh, frame.to_model), encode);
  GeometryPropertyFigure f;
  f.tokens = enc.latents.size(1);
  const auto inside =
      tokens_inside(c.region_mesh, points_of(enc.query_points), 1.f / toy::kModelScale);
  f.tokens_in_region = static_cast<int64_t>(inside.size());
  f.chamfer.chamfer = NAN;
  if (inside.empty()) return f;
  auto decode = [&](const torch::Tensor& latents) {
    return geometry::transformed(pipeline.decode_to_mesh(latents, extract).mesh, frame.to_user());
  };
  const auto full = decode(enc.latents);
  const auto idx = torch::tensor(inside, torch::kInt64).to(enc.latents.device());
  const auto part = decode(enc.latents.index_select(1, idx));
  if (full.empty() || part.empty()) return f;
  f.chamfer = edited_chamfer_to_target(part, full, c.region_mesh, chamfer);
  return f;
}

nlohmann::json GeometryPropertyFigure::to_json() const {
  return {{"tokens", tokens},
          {"tokens_in_region", tokens_in_region},
          {"chamfer", std::isfinite(chamfer.chamfer) ? nlohmann::json(chamfer.chamfer)
                                                     : nlohmann::json(nullptr)}};
}

namespace {
nlohmann::json figure(const RegionChamfer& c) {
  return std::isfinite(c.chamfer) ? nlohmann::json(c.chamfer) : nlohmann::json(nullptr);
}
}  // namespace

nlohmann::json ToyEditFigures::to_json() const {
  return {{"unedited_chamfer", figure(kept)},
          {"edited_chamfer_to_target", figure(moved)},
          {"source_chamfer_to_target_in_region", figure(untouched)}};
}

ToyEditFigures score_toy_edit(const toy::ToyCase& c, const geometry::Mesh& result,
                              const ChamferOptions& options) {
  ToyEditFigures f;
  const auto s = score_toy_case(c, result, options);
  f.kept = s.unedited;
  f.moved = s.edited;
  f.untouched = score_toy_case(c, c.source_mesh, options).edited;
  return f;
}

}  // namespace vecset::eval
