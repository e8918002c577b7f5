// vecset render: one view of a mesh with the benchmark camera by default.
#include <memory>
#include <string>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "render/camera.h"
#include "render/renderer.h"

namespace {

struct RenderArgs {
  std::string mesh;
  std::string out;
  float azimuth = 0.f;
  float elevation = vecset::render::kBenchElevationDeg;
  float distance = vecset::render::kBenchDistance;
  float fov = vecset::render::kBenchFovDeg;
  int size = vecset::render::kBenchSize;
  std::string pass = "color";
  bool ortho = false;
  float ortho_half = 0.55f;
  int supersample = 1;
  bool unlit = false;
  bool smooth = false;
  int view = -1;
};

void run(const RenderArgs& a) {
  using namespace vecset;
  const render::Pass pass = render::parse_pass(a.pass);
  fs::require_file(a.mesh, "--mesh");
  fs::check_not_input(a.out, {a.mesh});
  VECSET_CHECK(a.size > 0 && a.size <= 16384, ErrorCode::kUsage, "--size ", a.size,
               " must be in 1..16384");
  const geometry::Mesh mesh = io::read_mesh(a.mesh, "--mesh");
  render::Camera cam;
  if (a.view >= 0) {
    VECSET_CHECK(a.view < 16, ErrorCode::kUsage, "--view ", a.view, " must be in 0..15");
    cam = render::benchmark_views(a.size)[a.view];
  } else if (a.ortho) {
    cam = render::ortho_camera(a.azimuth, a.elevation, a.distance, a.ortho_half, a.size, a.size);
  } else {
    cam = render::orbit_camera(a.azimuth, a.elevation, a.distance, a.fov, a.size, a.size);
  }
  render::RenderOptions opt;
  opt.supersample = a.supersample;
  opt.shading = !a.unlit;
  opt.smooth_normals = a.smooth;
  opt.threads = cli::globals().threads;
  log::Progress progress("render", 1, 0.0);
  const render::RenderResult r = render::render(mesh, cam, opt);
  write_png(a.out, r.pass_image(pass));
  progress.step(1, str(a.out, " (", a.pass, ", ", a.size, " px)"));
}

vecset::cli::Registrar reg("render", [](CLI::App& root) {
  auto args = std::make_shared<RenderArgs>();
  auto* cmd = root.add_subcommand(
      "render",
      "render a mesh to PNG by ray casting (default: the Edit3D-Bench camera, azimuth 0 = front "
      "view from +Z, azimuth 90 = from +X)");
  cmd->add_option("--mesh", args->mesh, "input mesh (.glb, .gltf, .obj, .ply)")->required();
  cmd->add_option("-o,--out", args->out, "output PNG")->required();
  cmd->add_option("--azimuth", args->azimuth, "degrees; 0 = camera on +Z, 90 = on +X");
  cmd->add_option("--elevation", args->elevation, "degrees above the XZ plane")
      ->capture_default_str();
  cmd->add_option("--distance", args->distance, "camera distance from the origin")
      ->capture_default_str();
  cmd->add_option("--fov", args->fov, "vertical field of view, degrees")->capture_default_str();
  cmd->add_option("--size", args->size, "image width and height in pixels")->capture_default_str();
  cmd->add_option("--pass", args->pass, "color | normal | depth | mask | face")
      ->capture_default_str();
  cmd->add_flag("--ortho", args->ortho, "orthographic projection");
  cmd->add_option("--ortho-half", args->ortho_half, "orthographic half height (world units)")
      ->capture_default_str();
  cmd->add_option("--supersample", args->supersample, "samples per pixel along each axis")
      ->capture_default_str();
  cmd->add_flag("--unlit", args->unlit, "surface colour without shading");
  cmd->add_flag("--smooth", args->smooth, "interpolated vertex normals");
  cmd->add_option("--view", args->view,
                  "one of the 16 benchmark views (0-7: elevation 15, 8-15: elevation 30, "
                  "azimuth 45 * (view % 8)); overrides the camera options");
  cmd->callback([args] { run(*args); });
});

}  // namespace
