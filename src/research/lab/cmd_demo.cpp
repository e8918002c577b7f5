// vecset demo: one toy object and an edited variant, edited with VecSet-Edit on the bundled
// vecset-tiny model; meshes, a side-by-side picture and report.json land in the output folder.
#include <cmath>
#include <memory>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "edit/mesh_edit.h"
#include "eval/toy_edit.h"
#include "io/mesh_io.h"
#include "lab/lab_cli.h"
#include "toy/cases.h"

namespace {
using namespace vecset;

struct DemoArgs {
  std::string out = "demo_out";
  std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  uint64_t seed = 1000000006;  // held-out seed range (>= 1e9): a lamp whose shade is removed
  std::string preset = "official";
  int image_size = 256;
  // vecset-tiny sees the 64 px view as 8 x 8 patches, so a small edit covers no patch by half:
  // a patch counts from a quarter masked.
  float mask_threshold = 0.25f;
  std::string dtype = "auto";
};

void run(const DemoArgs& a) {
  log::Progress stages("demo", 4, 0.0);
  fs::require_dir(a.model, "--model (the bundled model is models/vecset-tiny)");
  toy::CaseOptions co;
  co.image_size = a.image_size;
  auto c = toy::make_toy_case(a.seed, co);
  fs::make_dirs(a.out);
  io::write_glb(fs::join(a.out, "source.glb"), c.source_mesh, toy::toy_glb_options(c, "source"));
  io::write_glb(fs::join(a.out, "target.glb"), c.target_mesh, toy::toy_glb_options(c, "target"));
  write_png(fs::join(a.out, "source_view.png"), c.source_view);
  write_png(fs::join(a.out, "edited_view.png"), c.edited_view);
  // The mask is the projection of the edit region, as Edit3D-Bench's 2d_mask.png.
  write_png(fs::join(a.out, "mask.png"), c.region_mask);
  stages.step(1, "toy case " + c.name);

  // The job comes from the case in memory (inputs made here, so no file checks are needed).
  const edit::EditJob job = eval::toy_edit_job(c, eval::ToyMask::kRegion, a.out);

  sampling::PipelineOptions po;
  po.dtype = sampling::parse_dtype(a.dtype, po.device);
  sampling::Pipeline pipe(a.model, po);
  edit::EditOptions opt;
  opt.params = edit::preset_params(pipe, edit::parse_preset(a.preset));
  opt.frame = sampling::FrameMode::kBench;
  opt.encode.surface_points = 20480;
  opt.extract.resolutions = sampling::resolution_ladder(96);  // 48 -> 96 cells
  opt.mask_patch_threshold = a.mask_threshold;
  opt.diagnostics = true;
  stages.step(2, "model loaded");
  auto out = edit::run_edit(pipe, job, opt);
  stages.step(3, "edited");

  edit::write_edit_outputs(out, job, fs::join(a.out, "edited.glb"), "", a.out);
  // How far the edit went: Chamfer outside the edit region against the source (preservation)
  // and inside it against the true target, in the benchmark frame.
  const auto fig = eval::score_toy_edit(c, out.edited);
  nlohmann::json report = out.report;
  report["demo"] = fig.to_json();
  report["demo"]["case"] = c.name;
  report["demo"]["edit"] = c.edit.description;
  fs::write_json_atomic(fs::join(a.out, "report.json"), report);
  stages.step(4, "written to " + a.out);
  log::info("demo: ", c.edit.description, "; unedited Chamfer ", fig.kept.chamfer,
            ", in-region Chamfer to the target ", fig.moved.chamfer,
            " (source: ", fig.untouched.chamfer, "); see ", fs::join(a.out, "side_by_side.png"));
}

vecset::lab::Registrar registered_demo("demo", [](CLI::App& root) {
  auto a = std::make_shared<DemoArgs>();
  auto* c = root.add_subcommand("demo", "edit a toy object with the bundled vecset-tiny model");
  c->add_option("-o,--output", a->out, "output folder");
  c->add_option("--model", a->model, "model folder");
  c->add_option("--seed", a->seed, "toy case seed");
  c->add_option("--preset", a->preset, "paper | official");
  c->add_option("--dtype", a->dtype,
                "auto (bf16 on a CPU with native bf16, else fp32) | fp32 | bf16");
  c->add_option("--size", a->image_size, "view size in pixels");
  c->add_option("--mask-threshold", a->mask_threshold, "share of a patch the mask must cover")
      ->check(CLI::Range(0.0f, 0.99f));
  c->callback([a] { run(*a); });
});
}  // namespace
