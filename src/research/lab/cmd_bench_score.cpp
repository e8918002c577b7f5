// vecset bench score-edit --source S --result R --region V [--json OUT]: the Edit3D-Bench geometry
// and texture figures of one edit result against its source, outside the edit-region volume V
// (unedited Chamfer; masked PSNR and SSIM over the 16 benchmark views with V's silhouette removed).
#include <cstdio>
#include <memory>
#include <string>

#include "core/fs.h"
#include "eval/metrics.h"
#include "io/mesh_io.h"
#include "lab/lab_cli.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "texture/measure.h"

namespace {

struct ScoreEditArgs {
  std::string source, result, region, json;
  int view_size = 256;
  vecset::eval::ChamferOptions chamfer;
};

void run(const ScoreEditArgs& a) {
  using namespace vecset;
  const auto source = io::read_mesh(a.source, "--source");
  const auto result = io::read_mesh(a.result, "--result");
  const auto region = io::read_mesh(a.region, "--region");
  const auto cd = eval::unedited_chamfer(source, result, &region, a.chamfer);
  const auto cs = eval::unedited_surface_chamfer(source, result, &region, a.chamfer);
  std::vector<Image> masks;
  for (const auto& view : render::benchmark_views(a.view_size))
    masks.push_back(render::render(region, view).mask);
  texture::PreservationOptions po;
  po.size = a.view_size;
  po.masks = &masks;
  const auto pm = texture::measure_preservation(result, source, po);
  auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); };
  nlohmann::json out = {{"format", "vecset-score-edit/1"},
                        {"source", a.source},
                        {"result", a.result},
                        {"region", a.region},
                        {"unedited_chamfer", number(cd.chamfer)},
                        {"unedited_surface_chamfer", number(cs.chamfer)},
                        {"psnr_masked", number(pm.psnr_masked)},
                        {"ssim_masked", number(pm.ssim_masked)},
                        {"result_faces", result.faces.size()},
                        {"chamfer_samples", a.chamfer.samples},
                        {"view_size", a.view_size}};
  if (!a.json.empty()) fs::write_json_atomic(a.json, out);
  std::printf("%s\n", out.dump(2).c_str());
}

vecset::lab::Registrar registered_bench_score_edit("bench_score_edit", [](CLI::App& root) {
  auto a = std::make_shared<ScoreEditArgs>();
  auto* c = vecset::lab::group(root, "bench", "measure performance on this machine")
                ->add_subcommand("score-edit",
                                 "unedited Chamfer and masked PSNR/SSIM of one edit result "
                                 "against its source, outside an edit-region volume");
  c->add_option("--source", a->source, "source mesh")->required();
  c->add_option("--result", a->result, "edited mesh (coloured or textured for PSNR/SSIM)")
      ->required();
  c->add_option("--region", a->region, "closed mesh of the edit region (3d_edit_region.glb)")
      ->required();
  c->add_option("--json", a->json, "write the figures here too");
  c->add_option("--view-size", a->view_size, "pixels of the 16 scoring views")
      ->check(CLI::Range(32, 2048));
  c->add_option("--samples", a->chamfer.samples, "surface samples per mesh")
      ->check(CLI::Range(int64_t(16), int64_t(10000000)));
  c->callback([a] { run(*a); });
});

}  // namespace
