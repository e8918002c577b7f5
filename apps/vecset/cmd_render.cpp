// vecset render: ray-cast passes of a mesh with Edit3D-Bench's camera (vecset::render_file).
#include <memory>
#include <string>

#include "cli.h"

namespace {
using namespace vecset;

struct RenderArgs {
  std::string mesh;
  std::string out;
  RenderSettings settings;
};

}  // namespace

namespace vecset::cli {

void add_render_command(CLI::App& root) {
  auto args = std::make_shared<RenderArgs>();
  auto& s = args->settings;
  auto* cmd = root.add_subcommand(
      "render",
      "render a mesh to PNG by ray casting (default: the Edit3D-Bench camera, azimuth 0 = front "
      "view from +Z, azimuth 90 = from +X)");
  cmd->add_option("--mesh", args->mesh, "input mesh (.glb, .gltf, .obj, .ply)")->required();
  cmd->add_option("-o,--out", args->out, "output PNG")->required();
  cmd->add_option("--azimuth", s.camera.azimuth_deg, "degrees; 0 = camera on +Z, 90 = on +X");
  cmd->add_option("--elevation", s.camera.elevation_deg, "degrees above the XZ plane")
      ->capture_default_str();
  cmd->add_option("--distance", s.camera.distance, "camera distance from the origin")
      ->capture_default_str();
  cmd->add_option("--fov", s.camera.fov_deg, "vertical field of view, degrees")
      ->capture_default_str();
  cmd->add_option("--size", s.size, "image width and height in pixels")->capture_default_str();
  cmd->add_option("--pass", s.pass, "color | normal | depth | mask | face")->capture_default_str();
  cmd->add_flag("--ortho", s.camera.orthographic, "orthographic projection");
  cmd->add_option("--ortho-half", s.camera.ortho_half, "orthographic half height (world units)")
      ->capture_default_str();
  cmd->add_option("--supersample", s.supersample, "samples per pixel along each axis")
      ->capture_default_str();
  cmd->add_flag("--unlit", s.unlit, "surface colour without shading");
  cmd->add_flag("--smooth", s.smooth, "interpolated vertex normals");
  cmd->add_option("--view", s.benchmark_view,
                  "one of the 16 benchmark views (0-7: elevation 15, 8-15: elevation 30, "
                  "azimuth 45 * (view % 8)); overrides the camera options");
  cmd->callback([args] { render_view_file(args->mesh, args->out, args->settings); });
}

}  // namespace vecset::cli
