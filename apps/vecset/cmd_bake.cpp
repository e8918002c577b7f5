// vecset bake: colours an edited mesh from the source's colours and the edited view
// (vecset::bake); writes a .glb with vertex colours.
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <random>
#include <string>

#include "cli.h"

namespace {
using namespace vecset;

// A multi-view generator run by the program (the library only writes its inputs and takes its
// pictures): docs/texture.md.
struct MultiviewRun {
  std::string command;
  std::string folder;  // kept when given; else a fresh folder under the temp dir, removed after
};

std::string fresh_folder() {
  std::random_device rd;
  const auto base = std::filesystem::temp_directory_path();
  for (int i = 0; i < 100; ++i) {
    auto p = base / ("vecset_mv_" + std::to_string(rd()));
    std::error_code ec;
    if (std::filesystem::create_directory(p, ec)) return p.string();
  }
  throw Error(ErrorCode::kRuntime, "--mv-command: cannot create a folder under " + base.string());
}

// Writes the generator's inputs, runs `command <folder>` and hands its six pictures to the bake.
void run_multiview(BakeFiles& f, const MultiviewRun& mv) {
  const std::string dir = mv.folder.empty() ? fresh_folder() : mv.folder;
  struct Cleanup {
    std::string dir;
    ~Cleanup() {
      std::error_code ec;
      if (!dir.empty()) std::filesystem::remove_all(dir, ec);
    }
  } cleanup{mv.folder.empty() ? dir : std::string()};
  write_multiview_inputs(f, dir);
  const std::string cmd = mv.command + " " + shell_quote(dir);
  write_log(LogLevel::kInfo, "bake: running the multi-view command: " + cmd);
  const int rc = std::system(cmd.c_str());
  if (rc != 0)
    throw Error(ErrorCode::kRuntime,
                "--mv-command failed (status " + std::to_string(rc) + "): " + cmd);
  f.settings.multiview_images.clear();
  for (int i = 0; i < 6; ++i) {
    const std::string p = dir + "/result_" + std::to_string(i) + ".png";
    if (!std::filesystem::is_regular_file(p))
      throw Error(ErrorCode::kNotFound, "--mv-command wrote no " + p);
    f.settings.multiview_images.push_back(load_image(p, "multi-view result"));
  }
}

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
  cli::add_choice(cmd, "--detect", s.detect, parse_change_detection,
                  "distance | render (six-view position masks)");
  cmd->add_option("--shrink", s.shrink, "rings the changed region is first shrunk by")
      ->capture_default_str();
  cmd->add_option("--grow", s.grow, "rings it is then grown by")->capture_default_str();
  auto mv = std::make_shared<MultiviewRun>();
  cmd->add_option("--mv-command", mv->command,
                  "multi-view generator, run as CMD <folder> (docs/texture.md)");
  cmd->add_option("--mv-folder", mv->folder, "keep the multi-view exchange folder here");
  cmd->add_option("-o,--out", f->output, "output .glb with vertex colours")->required();
  cmd->add_option("--report", f->report, "JSON report (fractions, thresholds)");
  cmd->add_flag("--measure", s.measure,
                "add masked PSNR/SSIM of 16 benchmark renders vs the source to the report");
  cmd->callback([f, cam, model, mv] {
    cli::finish_camera(f->settings.camera, *cam);
    if (!model->empty()) f->settings.model = model_camera(*model);
    if (!mv->command.empty()) run_multiview(*f, *mv);
    std::printf("%s\n", vecset::bake(*f).summary.c_str());
  });
}

}  // namespace vecset::cli
