// vecset demo: one toy object and an edited variant, edited with VecSet-Edit on the bundled
// vecset-tiny model; meshes, a side-by-side picture and report.json land in the output folder.
#include <cmath>
#include <memory>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "edit/mesh_edit.h"
#include "eval/metrics.h"
#include "io/mesh_io.h"
#include "toy/cases.h"

namespace {
using namespace vecset;

struct DemoArgs {
  std::string out = "demo_out";
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  uint64_t seed = 1000000007;  // held-out seed range (>= 1e9)
  std::string preset = "official";
  int image_size = 256;
};

nlohmann::json chamfer_json(const eval::RegionChamfer& c) {
  return std::isfinite(c.chamfer) ? nlohmann::json(c.chamfer) : nlohmann::json(nullptr);
}

void run(const DemoArgs& a) {
  log::Progress stages("demo", 4, 0.0);
  fs::require_dir(a.model, "--model (the bundled model is models/vecset-tiny)");
  toy::CaseOptions co;
  co.image_size = a.image_size;
  auto c = toy::make_toy_case(a.seed, co);
  fs::make_dirs(a.out);
  io::write_glb(fs::join(a.out, "source.glb"), c.source_mesh);
  io::write_glb(fs::join(a.out, "target.glb"), c.target_mesh);
  write_png(fs::join(a.out, "source_view.png"), c.source_view);
  write_png(fs::join(a.out, "edited_view.png"), c.edited_view);
  write_png(fs::join(a.out, "mask.png"), c.mask);
  stages.step(1, "toy case " + c.name);

  // The job comes from the case in memory (inputs made here, so no file checks are needed).
  edit::EditJob job;
  job.inputs.mesh_path = fs::join(a.out, "source.glb");
  job.inputs.edited_view_path = fs::join(a.out, "edited_view.png");
  job.inputs.source_view_path = fs::join(a.out, "source_view.png");
  job.inputs.mask_path = fs::join(a.out, "mask.png");
  job.inputs.azimuth_deg = c.view.azimuth_deg;
  job.inputs.elevation_deg = c.view.elevation_deg;
  job.inputs.orthographic = c.view.orthographic;
  job.inputs.ortho_half = c.view.ortho_half;
  job.inputs.distance = c.view.distance;
  job.inputs.fov_deg = c.view.fov_deg;
  job.mesh = c.source_mesh;
  job.source_view = c.source_view;
  job.edited_view = c.edited_view;
  job.mask = c.mask;

  sampling::Pipeline pipe(a.model);
  edit::EditOptions opt;
  opt.params = edit::EditParams::preset_params(edit::parse_preset(a.preset),
                                               static_cast<int>(pipe.transformer()->blocks.size()));
  opt.frame = sampling::FrameMode::kBench;
  opt.encode.surface_points = 20480;
  opt.extract.resolutions = sampling::resolution_ladder(128);
  opt.diagnostics = true;
  stages.step(2, "model loaded");
  auto out = edit::run_edit(pipe, job, opt);
  stages.step(3, "edited");

  edit::write_edit_outputs(out, job, fs::join(a.out, "edited.glb"), "", a.out);
  // How far the edit went: Chamfer outside the edit region against the source (preservation)
  // and inside it against the true target, in the benchmark frame.
  eval::ChamferOptions ch;
  auto kept = eval::unedited_chamfer(c.source_mesh, out.edited, &c.region_mesh, ch);
  auto moved = eval::edited_chamfer_to_target(out.edited, c.target_mesh, c.region_mesh, ch);
  auto untouched = eval::edited_chamfer_to_target(c.source_mesh, c.target_mesh, c.region_mesh, ch);
  nlohmann::json report = out.report;
  report["demo"] = {{"case", c.name},
                    {"edit", c.edit.description},
                    {"unedited_chamfer", chamfer_json(kept)},
                    {"edited_chamfer_to_target", chamfer_json(moved)},
                    {"source_chamfer_to_target_in_region", chamfer_json(untouched)}};
  fs::write_json_atomic(fs::join(a.out, "report.json"), report);
  stages.step(4, "written to " + a.out);
  log::info("demo: ", c.edit.description, "; unedited Chamfer ", kept.chamfer,
            ", in-region Chamfer to the target ", moved.chamfer, " (source: ", untouched.chamfer,
            "); see ", fs::join(a.out, "side_by_side.png"));
}

vecset::cli::Registrar reg("demo", [](CLI::App& root) {
  auto a = std::make_shared<DemoArgs>();
  auto* c = root.add_subcommand("demo", "edit a toy object with the bundled vecset-tiny model");
  c->add_option("-o,--output", a->out, "output folder");
  c->add_option("--model", a->model, "model folder");
  c->add_option("--seed", a->seed, "toy case seed");
  c->add_option("--preset", a->preset, "paper | official");
  c->add_option("--size", a->image_size, "view size in pixels");
  c->callback([a] { run(*a); });
});
}  // namespace
