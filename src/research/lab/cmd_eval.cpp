// vecset eval tiny: held-out figures of a small TripoSG-layout model
// (src/research/train/eval_tiny.h).
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include <vecset/vecset.h>

#include "core/fs.h"
#include "core/image.h"
#include "core/log.h"
#include "core/threads.h"
#include "lab/lab_cli.h"
#include "train/eval_tiny.h"

namespace {

using namespace vecset;

double num(const nlohmann::json& j, const char* key) {
  auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : NAN;
}

struct EvalArgs {
  std::string model, json, sheet;
  train::TinyEvalOptions o;
  bool no_generation = false, no_sampling = false, no_locality = false;
};

vecset::lab::Registrar registered_eval("eval", [](CLI::App& root) {
  auto* ev = root.add_subcommand("eval", "evaluation of trained models");
  ev->require_subcommand(1);
  auto a = std::make_shared<EvalArgs>();
  auto* t = ev->add_subcommand("tiny", "Chamfer figures and token locality on held-out toy shapes");
  t->add_option("--model", a->model, "model folder (TripoSG layout)")->required();
  t->add_option("--seed-base", a->o.seed_base, "first held-out seed (>= 1000000000)");
  t->add_option("--count", a->o.count, "held-out shapes")->check(CLI::Range(2, 100000));
  t->add_option("--json", a->json, "output JSON")->required();
  t->add_option("--sheet", a->sheet, "picture sheet PNG (input | truth | VAE | generated x2)");
  t->add_option("--steps", a->o.steps, "sampler steps");
  t->add_option("--guidance", a->o.guidance, "CFG scale");
  t->add_option("--sample-seed", a->o.sample_seed, "seed of the sampler noise");
  t->add_option("--adaptive-kv", a->o.adaptive_kv,
                "also decode each round trip with the decoder's adaptive KV selection at this "
                "share of the tokens, compared with the full attention")
      ->check(CLI::Range(0.0, 1.0));
  t->add_option("--ladder", a->o.ladder, "extraction cells per level (each twice the previous)")
      ->delimiter(',');
  t->add_option("--truth-resolution", a->o.truth_resolution, "mesher grid of the truth meshes");
  t->add_option("--tokens", a->o.num_tokens, "latent tokens (as trained)");
  t->add_option("--surface-points", a->o.surface_points, "VAE encoder input points (as trained)");
  t->add_option("--max-yaw", a->o.max_yaw_deg,
                "held-out shapes turned about +Y by up to +-this (degrees; 180: any side, with "
                "figures per azimuth bucket)")
      ->check(CLI::Range(0.f, 180.f));
  t->add_option("--min-tilt", a->o.min_tilt_deg, "tilt about +X from (degrees)")
      ->check(CLI::Range(-89.f, 89.f));
  t->add_option("--max-tilt", a->o.max_tilt_deg, "tilt about +X up to (degrees)")
      ->check(CLI::Range(-89.f, 89.f));
  t->add_flag("--no-generation", a->no_generation, "VAE figures only");
  t->add_flag("--no-sampling", a->no_sampling,
              "no image-to-3D sampling: VAE, token locality and conditioning gaps only (fast)");
  t->add_flag("--no-locality", a->no_locality, "skip the token locality figure");
  t->callback([a] {
    if (vecset::threads() <= 0) set_cpu_threads(2);
    fs::check_not_input(a->json, {a->model});
    train::TinyEvalOptions o = a->o;
    o.generation = !a->no_generation;
    o.sampling = !a->no_sampling;
    o.locality = !a->no_locality;
    Image sheet;
    auto j = train::evaluate_tiny(a->model, o, a->sheet.empty() ? nullptr : &sheet);
    fs::write_json_atomic(a->json, j);
    if (!a->sheet.empty() && !sheet.empty()) write_png(a->sheet, sheet);
    std::printf("vae_roundtrip_chamfer %.5f", num(j, "vae_roundtrip_chamfer"));
    if (j.contains("image_to_3d_chamfer"))
      std::printf("  image_to_3d_chamfer %.5f  shuffled_pair_chamfer %.5f",
                  num(j, "image_to_3d_chamfer"), num(j, "shuffled_pair_chamfer"));
    if (j.contains("token_locality"))
      std::printf("  token_locality %.3f (shuffled %.3f, chance %.3f)",
                  num(j["token_locality"], "mean_hit"), num(j["token_locality"], "mean_shuffled"),
                  num(j["token_locality"], "chance"));
    if (j.contains("condition_gaps"))
      std::printf("  cond_gap %.4f  pos_gap %.4f", num(j["condition_gaps"], "cond_gap"),
                  num(j["condition_gaps"], "pos_gap"));
    std::printf("\nwrote %s\n", a->json.c_str());
  });
});

}  // namespace
