#include "edit/bake_edit.h"

#include "core/error.h"

namespace vecset::edit {

texture::BakeStats bake_edit_result(const edit::EditJob& job, edit::EditOutput* out,
                                    texture::BakeOptions options) {
  VECSET_CHECK(out != nullptr && out->report.contains("frame"), ErrorCode::kUsage,
               "bake_edit_result: expected the output of run_edit (with its frame in the report)");
  // The source's colours where the geometry did not move, I_E's where it did and the view sees
  // it, diffusion elsewhere; distances in the frame the edit ran in.
  options.frame_scale = out->report["frame"]["scale"].get<float>();
  const auto cam = edit::view_camera(job.inputs, job.edited_view.width, job.edited_view.height);
  texture::BakeStats stats;
  out->edited = bake_result(job.mesh, out->edited, out->kept_source ? &*out->kept_source : nullptr,
                            job.edited_view, cam, options, &stats);
  return stats;
}

geometry::Mesh bake_result(const geometry::Mesh& source, const geometry::Mesh& result,
                           edit::KeptSource* kept, const Image& edited_view,
                           const render::Camera& camera, const texture::BakeOptions& options,
                           texture::BakeStats* stats) {
  if (kept == nullptr) {
    auto baked = texture::bake_texture(source, result, edited_view, camera, options);
    if (stats) *stats = baked.stats;
    return std::move(baked.mesh);
  }
  if (kept->region_empty) return source;  // nothing changed: the source with its own colours
  if (!kept->added.empty()) {
    auto baked = texture::bake_texture(source, kept->added, edited_view, camera, options);
    if (stats) *stats = baked.stats;
    kept->added = std::move(baked.mesh);
  }
  return edit::merge_parts(kept->kept, kept->added);
}

}  // namespace vecset::edit
