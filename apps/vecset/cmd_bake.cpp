// vecset bake: detail-preserving texture baking of an edited mesh from its source mesh and the
// edited view (texture::bake_texture); writes a .glb with vertex colours.
#include <cstdio>
#include <memory>
#include <string>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "render/camera.h"
#include "texture/bake.h"
#include "texture/measure.h"

namespace {

struct BakeArgs {
  std::string source, edited, view, out, report, mv_command, mv_folder;
  float azimuth = 0.f, elevation = 0.f;
  float distance = vecset::render::kBenchDistance;
  float fov = vecset::render::kBenchFovDeg;
  float tau = 0.f, tau_model = 0.005f, frame_scale = 0.f;
  std::string detect = "distance";
  int shrink = 1, grow = 2;
  bool measure = false;
};

void run(const BakeArgs& a) {
  using namespace vecset;
  fs::require_file(a.source, "--source");
  fs::require_file(a.edited, "--edited");
  fs::require_file(a.view, "--edited-view");
  fs::check_not_input(a.out, {a.source, a.edited, a.view});
  if (!a.report.empty()) fs::check_not_input(a.report, {a.source, a.edited, a.view, a.out});
  VECSET_CHECK(fs::extension_lower(a.out) == ".glb", ErrorCode::kUsage, "-o ", a.out,
               ": the output must be a .glb");
  texture::BakeOptions opt;
  if (a.detect == "distance")
    opt.detection = texture::ChangeDetection::kSurfaceDistance;
  else if (a.detect == "render")
    opt.detection = texture::ChangeDetection::kRenderSpace;
  else
    fail(ErrorCode::kUsage, "--detect ", a.detect, ": expected distance or render");
  opt.tau = a.tau;
  opt.tau_model = a.tau_model;
  opt.frame_scale = a.frame_scale;
  opt.shrink_rings = a.shrink;
  opt.grow_rings = a.grow;
  opt.mv_command = a.mv_command;
  opt.mv_folder = a.mv_folder;

  const geometry::Mesh source = io::read_mesh(a.source, "--source");
  const geometry::Mesh edited = io::read_mesh(a.edited, "--edited");
  const Image view = read_image(a.view, "--edited-view");
  const render::Camera cam =
      texture::edit_camera(a.azimuth, a.elevation, a.distance, a.fov, view.width, view.height);
  const texture::BakeResult r = texture::bake_texture(source, edited, view, cam, opt);
  io::write_glb(a.out, r.mesh);
  log::info("bake: wrote ", a.out);
  if (!a.report.empty()) {
    nlohmann::json rep = {{"source", a.source},
                          {"edited", a.edited},
                          {"edited_view", a.view},
                          {"output", a.out},
                          {"camera",
                           {{"azimuth", a.azimuth},
                            {"elevation", a.elevation},
                            {"distance", a.distance},
                            {"fov", a.fov}}},
                          {"detection", a.detect},
                          {"stats", r.stats.to_json()}};
    if (a.measure) rep["preservation"] = texture::measure_preservation(r.mesh, source).to_json();
    fs::write_json_atomic(a.report, rep);
  }
  std::printf(
      "changed %.4f projected %.4f multiview %.4f filled %.4f (tau %.6g user, %.6g model)\n",
      r.stats.changed_fraction, r.stats.projected_fraction, r.stats.multiview_fraction,
      r.stats.filled_fraction, r.stats.tau_user, r.stats.tau_model);
}

vecset::cli::Registrar reg("bake", [](CLI::App& root) {
  auto a = std::make_shared<BakeArgs>();
  auto* cmd = root.add_subcommand(
      "bake",
      "colour an edited mesh: source colours where the geometry is unchanged, the edited view "
      "where it changed and is visible, diffusion (or a multi-view generator) elsewhere");
  cmd->add_option("--source", a->source, "source mesh with its texture or colours")->required();
  cmd->add_option("--edited", a->edited, "edited mesh, same frame as the source")->required();
  cmd->add_option("--edited-view", a->view, "edited view I_E (PNG, RGB or RGBA)")->required();
  cmd->add_option("--azimuth", a->azimuth, "camera of I_E, degrees (0 = on +Z, 90 = on +X)")
      ->required();
  cmd->add_option("--elevation", a->elevation, "camera of I_E, degrees")->required();
  cmd->add_option("--distance", a->distance, "camera distance")->capture_default_str();
  cmd->add_option("--fov", a->fov, "vertical field of view, degrees")->capture_default_str();
  cmd->add_option("--tau", a->tau,
                  "change threshold in the meshes' frame (default: --tau-model / frame scale)");
  cmd->add_option("--tau-model", a->tau_model, "change threshold in the +-1 model frame")
      ->capture_default_str();
  cmd->add_option("--frame-scale", a->frame_scale,
                  "user -> model scale (0: the source's bounds normalised to +-0.95)");
  cmd->add_option("--detect", a->detect, "distance | render (six-view position masks)")
      ->capture_default_str();
  cmd->add_option("--shrink", a->shrink, "rings the changed region is first shrunk by")
      ->capture_default_str();
  cmd->add_option("--grow", a->grow, "rings it is then grown by")->capture_default_str();
  cmd->add_option("--mv-command", a->mv_command,
                  "multi-view generator, run as CMD <folder> (docs/texture.md)");
  cmd->add_option("--mv-folder", a->mv_folder, "keep the multi-view exchange folder here");
  cmd->add_option("-o,--out", a->out, "output .glb with vertex colours")->required();
  cmd->add_option("--report", a->report, "JSON report (fractions, thresholds)");
  cmd->add_flag("--measure", a->measure,
                "add masked PSNR/SSIM of 16 benchmark renders vs the source to the report");
  cmd->callback([a] { run(*a); });
});

}  // namespace
