// vecset roundtrip: encode a mesh through the VAE and decode it again, in the input's frame (the
// mesh is mapped into the model frame and the result mapped back exactly).
#include <memory>

#include "cli.h"

namespace vecset::cli {

void add_roundtrip_command(CLI::App& root) {
  auto a = std::make_shared<cli::ModelJob<RoundtripFiles>>();
  auto& f = a->files;
  auto& s = f.settings;
  auto* cmd = root.add_subcommand(
      "roundtrip",
      "encode a mesh into VAE latents and decode it back to a mesh in the input's frame (meshes "
      "inside [-0.5, 0.5]^3 are scaled x2 as in Edit3D-Bench, others normalised to the decode "
      "box)");
  cli::add_model_options(cmd, a->engine);
  cmd->add_option("--mesh", f.mesh, "input mesh (.glb, .gltf, .obj, .ply, .stl, .off)")->required();
  cmd->add_option("-o,--out", f.output, "output mesh (.glb, .ply or .obj)")->required();
  cmd->add_option("--seed", s.seed, "seed of surface sampling, FPS subset and posterior sample")
      ->capture_default_str();
  cli::add_choice(cmd, "--frame", s.frame, parse_frame,
                  "auto | bench (x2) | normalize | model (identity)");
  cli::add_encode_options(cmd, s.encode);
  cli::add_extract_options(cmd, s.extract);
  cmd->add_option("--report", f.report, "write a JSON report (timings, queries, chamfer)");
  cmd->callback([a] {
    Engine engine(a->engine);
    engine.roundtrip(a->files);
  });
}

}  // namespace vecset::cli
