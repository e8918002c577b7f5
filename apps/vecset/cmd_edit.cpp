// vecset edit: VecSet-Edit from the command line (a thin layer over edit/mesh_edit.h).
#include <cstdio>
#include <memory>

#include "cli.h"
#include "core/error.h"
#include "core/log.h"
#include "edit/mesh_edit.h"
#include "eval/bake_edit.h"

namespace {
using namespace vecset;

struct EditArgs {
  edit::EditInputs in;
  std::string model, output, report, diagnostics, preset = "official", device = "cpu",
                                                  dtype = "fp32";
  std::string frame = "auto", latent = "mean";
  uint64_t seed = 42;
  int resolution = 0, tokens = 0;
  int64_t surface_points = 204800;
  std::shared_ptr<cli::EditParamValues> params = std::make_shared<cli::EditParamValues>();
  bool full_frame_mask = false, reference_scale = false;
  float mask_threshold = 0.5f;
  bool texture = false;
};

void run(const EditArgs& a) {
  const auto preset = edit::parse_preset(a.preset);
  edit::check_params(preset, *a.params);  // before any file is read
  auto job = edit::load_edit_job(a.in);
  sampling::PipelineOptions po;
  po.device = sampling::parse_device(a.device);
  po.dtype = sampling::parse_dtype(a.dtype);
  sampling::Pipeline pipe(a.model, po);
  edit::EditOptions opt;
  opt.params =
      edit::EditParams::preset_params(preset, static_cast<int>(pipe.transformer()->blocks.size()));
  opt.params.edit_seed = a.seed;
  edit::set_params(opt.params, *a.params);
  opt.frame = sampling::parse_frame_mode(a.frame);
  opt.encode.seed = a.seed;
  opt.encode.surface_points = a.surface_points;
  opt.encode.tokens = a.tokens;
  if (a.latent == "sample")
    opt.encode.latent = sampling::LatentChoice::kSample;
  else if (a.latent != "mean")
    fail(ErrorCode::kUsage, "--latent must be 'mean' or 'sample'");
  if (a.resolution > 0) opt.extract.resolutions = sampling::resolution_ladder(a.resolution);
  opt.extract.reference_scale = a.reference_scale;
  opt.mask_mapping =
      a.full_frame_mask ? model::MaskMapping::kFullFrame : model::MaskMapping::kCropAligned;
  opt.mask_patch_threshold = a.mask_threshold;
  opt.diagnostics = !a.diagnostics.empty();
  auto out = edit::run_edit(pipe, job, opt);
  if (a.texture) out.report["texture"] = eval::bake_edit_result(job, &out).to_json();
  edit::write_edit_outputs(out, job, a.output, a.report, a.diagnostics);
  const auto& t = out.report["edit"]["tokens"];
  log::info("edited ", a.in.mesh_path, " -> ", a.output, ": ", t["editable"].get<int64_t>(), " of ",
            t["source"].get<int64_t>(), " tokens editable, ", t["pruned"].get<int64_t>(),
            " pruned, ", out.report["seconds"]["total"].get<double>(), " s");
}

vecset::cli::Registrar reg("edit", [](CLI::App& root) {
  auto a = std::make_shared<EditArgs>();
  auto* c = root.add_subcommand(
      "edit", "VecSet-Edit: change the masked part of a mesh from one edited view");
  c->add_option("--model", a->model, "model folder (TripoSG or vecset-tiny)")->required();
  c->add_option("--mesh", a->in.mesh_path, "input mesh (.glb/.gltf/.obj/.ply)")->required();
  c->add_option("--source-view", a->in.source_view_path,
                "source view I_S (rendered from the camera when omitted)");
  c->add_option("--edited-view", a->in.edited_view_path, "edited view I_E")->required();
  c->add_option("--mask", a->in.mask_path, "2-D edit mask (white = edit), the views' aspect ratio")
      ->required();
  c->add_option("--azimuth", a->in.azimuth_deg, "camera azimuth in degrees (0: front, +Z)");
  c->add_option("--elevation", a->in.elevation_deg, "camera elevation in degrees");
  c->add_option("--distance", a->in.distance, "camera distance (benchmark: 1.8)");
  c->add_option("--fov", a->in.fov_deg, "vertical field of view in degrees (benchmark: 49.13)");
  c->add_flag("--ortho", a->in.orthographic, "the views are orthographic (see --ortho-half)");
  c->add_option("--ortho-half", a->in.ortho_half,
                "half height of an orthographic view at the origin");
  c->add_option("-o,--output", a->output, "edited mesh (.glb)")->required();
  c->add_option("--report", a->report,
                "JSON report (token counts, thresholds, timings, parameters)");
  c->add_option("--diagnostics", a->diagnostics,
                "folder for token overlay, V_E/V_P meshes, side-by-side PNG");
  c->add_option("--preset", a->preset, "paper | official (docs/edit-presets.md)");
  c->add_option("--seed", a->seed, "seed of every random draw");
  cli::add_edit_param_options(c, a->params);
  c->add_flag("--texture", a->texture,
              "bake colours onto the result: the source's where the geometry is unchanged, the "
              "edited view's where it changed");
  c->add_option("--mask-threshold", a->mask_threshold,
                "share of an image patch the mask must cover for the patch to count (0.5)")
      ->check(CLI::Range(0.0f, 0.99f));
  c->add_flag("--full-frame-mask", a->full_frame_mask,
              "map the mask from the full frame as the reference does");
  c->add_option("--frame", a->frame, "auto | bench | normalize | model");
  c->add_option("--latent", a->latent, "mean | sample (posterior)");
  c->add_option("--surface-points", a->surface_points, "surface samples for the VAE encoder");
  c->add_option("--tokens", a->tokens, "latent tokens (0: the model's)");
  c->add_option("--resolution", a->resolution, "finest extraction grid (cells)");
  c->add_flag("--reference-scale", a->reference_scale,
              "reproduce the reference's vertex scale quirk");
  c->add_option("--device", a->device, "cpu | cuda[:N]");
  c->add_option("--dtype", a->dtype, "fp32 | fp16 | bf16 (CUDA)");
  c->callback([a] { run(*a); });
});
}  // namespace
