// vecset generate: image-to-3D with a model folder (DINOv2 condition, rectified-flow sampling with
// classifier-free guidance, coarse-to-fine extraction). The mesh is written in the model frame
// (+Y up, front +Z, inside [-1.005, 1.005]^3).
#include <memory>

#include "cli.h"

namespace vecset::cli {

void add_generate_command(CLI::App& root) {
  auto a = std::make_shared<cli::ModelJob<GenerateFiles>>();
  auto& f = a->files;
  auto& s = f.settings;
  auto* cmd = root.add_subcommand(
      "generate",
      "image-to-3D: condition on an image (RGBA composited over white), sample latents with "
      "classifier-free guidance and extract a mesh (model frame: +Y up, front +Z)");
  cli::add_model_options(cmd, a->engine);
  cmd->add_option("--image", f.image, "condition image (PNG/JPEG; RGBA over white)")->required();
  cmd->add_option("-o,--out", f.output, "output mesh (.glb, .ply or .obj)")->required();
  cmd->add_option("--steps", s.steps, "sampling steps")->capture_default_str();
  cmd->add_option("--guidance", s.guidance, "classifier-free guidance scale (<= 1: off)")
      ->capture_default_str();
  cmd->add_option("--seed", s.seed, "seed of the initial noise")->capture_default_str();
  cmd->add_option("--tokens", s.tokens, "latent tokens (0: the model's)")->capture_default_str();
  cli::add_extract_options(cmd, s.extract);
  cmd->add_option("--latents", f.latents, "also save the latents [1, T, C] (.safetensors)");
  cmd->add_option("--report", f.report, "write a JSON report (timings, queries)");
  cmd->callback([a] {
    Engine engine(a->engine);
    engine.generate(a->files);
  });
}

}  // namespace vecset::cli
