// vecset render: ray-cast passes of a mesh with the model's camera or an explicit one
// (vecset::render_view_file).
#include <memory>
#include <string>

#include "cli.h"

namespace {
using namespace vecset;

struct RenderArgs {
  std::string mesh;
  std::string out;
  std::string model;
  RenderSettings settings;
};

}  // namespace

namespace vecset::cli {

void add_render_command(CLI::App& root) {
  auto args = std::make_shared<RenderArgs>();
  auto& s = args->settings;
  auto* cmd = root.add_subcommand(
      "render",
      "render a mesh to PNG by ray casting (default: the model's camera, placed about the object "
      "as an edit frames it; TripoSG's is the Edit3D-Bench camera; azimuth 0 = front view from "
      "+Z, azimuth 90 = from +X)");
  cmd->add_option("--mesh", args->mesh, "input mesh (.glb, .gltf, .obj, .ply)")->required();
  cmd->add_option("-o,--out", args->out, "output PNG")->required();
  auto cam = std::make_shared<cli::CameraFlags>();
  cli::add_camera_options(cmd, s.camera, *cam);
  cmd->add_option("--model", args->model,
                  "the model folder whose camera --projection model places (default: TripoSG's, "
                  "Edit3D-Bench's camera); its image size unless --size is given");
  cli::add_choice(cmd, "--frame", s.frame, parse_frame,
                  "the frame rule of the edit the view is for: auto | bench | normalize | model");
  auto* size =
      cmd->add_option("--size", s.size, "image width and height in pixels")->capture_default_str();
  cli::add_choice(cmd, "--pass", s.pass, parse_render_pass,
                  "color | normal | depth | mask | face | view");
  cmd->add_option("--supersample", s.supersample, "samples per pixel along each axis")
      ->capture_default_str();
  cmd->add_flag("--unlit", s.unlit, "surface colour without shading");
  cmd->add_flag("--smooth", s.smooth, "interpolated vertex normals");
  cmd->add_option("--view", s.benchmark_view,
                  "one of the 16 benchmark views (0-7: elevation 15, 8-15: elevation 30, "
                  "azimuth 45 * (view % 8)); overrides the camera options");
  cmd->callback([args, cam, size] {
    cli::finish_camera(args->settings.camera, *cam);
    if (!args->model.empty()) {
      args->settings.model = model_camera(args->model);
      if (!size->count()) args->settings.size = args->settings.model.image_size;
    }
    render_view_file(args->mesh, args->out, args->settings);
  });
}

}  // namespace vecset::cli
