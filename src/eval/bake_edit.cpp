#include "eval/bake_edit.h"

#include "core/error.h"

namespace vecset::eval {

texture::BakeStats bake_edit_result(const edit::EditJob& job, edit::EditOutput* out,
                                    texture::BakeOptions options) {
  VECSET_CHECK(out != nullptr && out->report.contains("frame"), ErrorCode::kUsage,
               "bake_edit_result: expected the output of run_edit (with its frame in the report)");
  // The source's colours where the geometry did not move, I_E's where it did and the view sees
  // it, diffusion elsewhere; distances in the frame the edit ran in.
  options.frame_scale = out->report["frame"]["scale"].get<float>();
  const auto cam = edit::view_camera(job.inputs, job.edited_view.width, job.edited_view.height);
  auto baked = texture::bake_texture(job.mesh, out->edited, job.edited_view, cam, options);
  out->edited = std::move(baked.mesh);
  return baked.stats;
}

}  // namespace vecset::eval
