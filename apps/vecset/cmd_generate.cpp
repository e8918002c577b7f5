// vecset generate: image-to-3D with a TripoSG model folder (DINOv2 condition, rectified-flow
// sampling with classifier-free guidance, coarse-to-fine extraction). The mesh is written in the
// model frame (+Y up, front +Z, inside [-1.005, 1.005]^3).
#include <chrono>
#include <memory>
#include <string>

#include "cli.h"
#include "core/error.h"
#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "io/mesh_io.h"
#include "io/safetensors.h"
#include "sampling/pipeline.h"

namespace {

struct GenerateArgs {
  std::string model;
  std::string image;
  std::string out;
  std::string latents;
  std::string report;
  int steps = 50;
  double guidance = 7.0;
  uint64_t seed = 42;
  int64_t tokens = 0;
  int resolution = 0;
  int octree_depth = 9;
  bool dense = false;
  std::string device = "cpu";
  std::string dtype = "fp32";
};

bool is_mesh_output(const std::string& path) {
  const std::string ext = vecset::fs::extension_lower(path);
  return ext == ".glb" || ext == ".ply" || ext == ".obj";
}

void run(const GenerateArgs& a) {
  using namespace vecset;
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  fs::require_dir(a.model, "--model");
  fs::require_file(a.image, "--image");
  fs::check_not_input(a.out, {a.image});
  if (!a.latents.empty()) fs::check_not_input(a.latents, {a.image, a.out});
  if (!a.report.empty()) fs::check_not_input(a.report, {a.image, a.out, a.latents});
  VECSET_CHECK(is_mesh_output(a.out), ErrorCode::kUsage, "-o ", a.out,
               ": expected a .glb, .ply or .obj output");
  VECSET_CHECK(a.latents.empty() || fs::extension_lower(a.latents) == ".safetensors",
               ErrorCode::kUsage, "--latents ", a.latents, ": expected a .safetensors file");
  VECSET_CHECK(a.steps >= 1 && a.steps <= 1000, ErrorCode::kUsage, "--steps ", a.steps,
               " must be in 1..1000");
  VECSET_CHECK(a.tokens >= 0, ErrorCode::kUsage, "--tokens must be positive (0: the model's)");

  sampling::GenerateOptions go;
  go.steps = a.steps;
  go.guidance = a.guidance;
  go.seed = a.seed;
  go.tokens = a.tokens;
  if (a.resolution > 0) {
    go.extract.resolutions =
        a.dense ? std::vector<int>{a.resolution} : sampling::resolution_ladder(a.resolution);
  } else {
    go.extract.resolutions = geometry::flash_ladder(a.octree_depth);
    if (a.dense) go.extract.resolutions = {go.extract.resolutions.back()};
  }

  sampling::PipelineOptions po;
  po.device = sampling::parse_device(a.device);
  po.dtype = sampling::parse_dtype(a.dtype);
  sampling::Pipeline pipe(a.model, po);

  const Image image = read_image(a.image, "--image");
  const sampling::GenerateResult r = pipe.generate(image, go);
  if (!a.latents.empty()) {
    io::save_safetensors(a.latents, {{"latents", r.latents.to(torch::kCPU)}},
                         {{"seed", std::to_string(a.seed)},
                          {"steps", std::to_string(a.steps)},
                          {"guidance", std::to_string(a.guidance)},
                          {"image", a.image}});
    log::info("generate: latents ", r.latents.sizes(), " -> ", a.latents);
  }
  VECSET_CHECK(!r.decoded.mesh.empty(), ErrorCode::kInvalidInput,
               "the generated field has no surface inside the decode box (", r.decoded.queries,
               " queries); nothing written to ", a.out);
  io::write_mesh(a.out, r.decoded.mesh);
  const double total = std::chrono::duration<double>(Clock::now() - t_start).count();
  log::info("generate: wrote ", a.out, " (", r.decoded.mesh.vertices.size(), " vertices, ",
            r.decoded.mesh.faces.size(), " faces) in ", total, " s");

  if (!a.report.empty()) {
    nlohmann::json j;
    j["command"] = "generate";
    j["model"] = a.model;
    j["image"] = a.image;
    j["output"] = a.out;
    j["device"] = pipe.options().device.str();
    j["dtype"] = sampling::dtype_label(pipe.options().dtype);
    j["steps"] = a.steps;
    j["guidance"] = a.guidance;
    j["seed"] = a.seed;
    j["tokens"] = r.latents.size(1);
    j["condition_tokens"] = r.cond.size(1);
    j["encode_image_seconds"] = r.encode_image_seconds;
    j["sample_seconds"] = r.sample_seconds;
    j["decode"] = r.decoded.to_json();
    j["seconds"] = total;
    fs::write_json_atomic(a.report, j);
  }
}

vecset::cli::Registrar reg("generate", [](CLI::App& root) {
  auto args = std::make_shared<GenerateArgs>();
  auto* cmd = root.add_subcommand(
      "generate",
      "image-to-3D: condition on an image (RGBA composited over white), sample latents with "
      "classifier-free guidance and extract a mesh (model frame: +Y up, front +Z)");
  cmd->add_option("--model", args->model, "TripoSG model folder")->required();
  cmd->add_option("--image", args->image, "condition image (PNG/JPEG; RGBA over white)")
      ->required();
  cmd->add_option("-o,--out", args->out, "output mesh (.glb, .ply or .obj)")->required();
  cmd->add_option("--steps", args->steps, "sampling steps")->capture_default_str();
  cmd->add_option("--guidance", args->guidance, "classifier-free guidance scale (<= 1: off)")
      ->capture_default_str();
  cmd->add_option("--seed", args->seed, "seed of the initial noise")->capture_default_str();
  cmd->add_option("--tokens", args->tokens, "latent tokens (0: vae config or 2048)")
      ->capture_default_str();
  cmd->add_option("--resolution", args->resolution,
                  "finest extraction cells per axis (0: from --octree-depth)")
      ->capture_default_str();
  cmd->add_option("--octree-depth", args->octree_depth, "TripoSG ladder depth (9: 63 -> 504)")
      ->capture_default_str();
  cmd->add_flag("--dense", args->dense, "one dense grid at the finest resolution");
  cmd->add_option("--device", args->device, "cpu | cuda | cuda:N")->capture_default_str();
  cmd->add_option("--dtype", args->dtype, "fp32 | fp16 (CUDA) | bf16")->capture_default_str();
  cmd->add_option("--latents", args->latents, "also save the latents [1, T, C] (.safetensors)");
  cmd->add_option("--report", args->report, "write a JSON report (timings, queries)");
  cmd->callback([args] { run(*args); });
});

}  // namespace
