// vecset bake: colours an edited mesh from the source's colours and the edited view
// (vecset::bake); writes a .glb with vertex colours.
#include <cstdio>
#include <memory>

#include "cli.h"

namespace {
using namespace vecset;

}  // namespace

namespace vecset::cli {

void add_bake_command(CLI::App& root) {
  auto f = std::make_shared<BakeFiles>();
  auto& s = f->settings;
  auto* cmd = root.add_subcommand(
      "bake",
      "colour an edited mesh: source colours where the geometry is unchanged, the edited view "
      "where it changed and is visible, diffusion (or a multi-view generator) elsewhere");
  cmd->add_option("--source", f->source, "source mesh with its texture or colours")->required();
  cmd->add_option("--edited", f->edited, "edited mesh, same frame as the source")->required();
  cmd->add_option("--edited-view", f->edited_view, "edited view I_E (PNG, RGB or RGBA)")
      ->required();
  auto cam = std::make_shared<cli::CameraFlags>();
  cli::add_camera_options(cmd, s.camera, *cam, true);
  auto model = std::make_shared<std::string>();
  cmd->add_option("--model", *model,
                  "the model folder whose camera --projection model places (default: TripoSG's)");
  cmd->add_option("--tau", s.tau,
                  "change threshold in the meshes' frame (default: --tau-model / frame scale)");
  cmd->add_option("--tau-model", s.tau_model, "change threshold in the +-1 model frame")
      ->capture_default_str();
  cmd->add_option("--frame-scale", s.frame_scale,
                  "user -> model scale (0: the source's bounds normalised to +-0.95)");
  cmd->add_option("--detect", s.detect, "distance | render (six-view position masks)")
      ->capture_default_str();
  cmd->add_option("--shrink", s.shrink, "rings the changed region is first shrunk by")
      ->capture_default_str();
  cmd->add_option("--grow", s.grow, "rings it is then grown by")->capture_default_str();
  cmd->add_option("--mv-command", s.mv_command,
                  "multi-view generator, run as CMD <folder> (docs/texture.md)");
  cmd->add_option("--mv-folder", s.mv_folder, "keep the multi-view exchange folder here");
  cmd->add_option("-o,--out", f->output, "output .glb with vertex colours")->required();
  cmd->add_option("--report", f->report, "JSON report (fractions, thresholds)");
  cmd->add_flag("--measure", s.measure,
                "add masked PSNR/SSIM of 16 benchmark renders vs the source to the report");
  cmd->callback([f, cam, model] {
    cli::finish_camera(f->settings.camera, *cam);
    if (!model->empty()) f->settings.model = model_camera(*model);
    std::printf("%s\n", vecset::bake(*f).summary.c_str());
  });
}

}  // namespace vecset::cli
