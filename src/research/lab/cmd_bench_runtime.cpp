// vecset bench runtime [--json FILE] [--tokens N] [--quick]: SGEMM yardstick, released-size DiT
// forward, VAE encoder/decoder throughput and peak memory on this machine.
#include <cstdio>
#include <string>

#include "core/fs.h"
#include "lab/lab_cli.h"
#include "sampling/runtime_bench.h"

namespace {

vecset::lab::Registrar registered_bench_runtime("bench_runtime", [](CLI::App& root) {
  auto* cmd =
      vecset::lab::group(root, "bench", "measure performance on this machine")
          ->add_subcommand(
              "runtime",
              "SGEMM GFLOP/s, one released-size DiT forward, VAE encoder/decoder speed, peak RSS");
  struct Args {
    std::string json;
    vecset::sampling::RuntimeBenchOptions opts;
  };
  auto args = std::make_shared<Args>();
  cmd->add_option("--json", args->json, "write the results to this JSON file");
  cmd->add_flag("--cfg", args->opts.cfg_uncond,
                "the first batch row conditioned on zeros, as a guided step's unconditional row");
  cmd->add_option("--tokens", args->opts.tokens, "DiT latent tokens (default 2048)")
      ->check(CLI::Range(int64_t(1), int64_t(1) << 20));
  cmd->add_flag("--quick", args->opts.quick, "reduced model sizes (seconds, not minutes)");
  cmd->add_option("--vae-points", args->opts.vae_points, "VAE encoder surface points")
      ->check(CLI::Range(int64_t(1), int64_t(1) << 26));
  cmd->add_option("--vae-queries", args->opts.vae_queries, "VAE decoder query points timed")
      ->check(CLI::Range(int64_t(1), int64_t(1) << 26));
  cmd->add_flag("--skip-dit", args->opts.skip_dit, "leave out the DiT forward");
  cmd->add_flag("--skip-vae", args->opts.skip_vae, "leave out the VAE");
  cmd->add_flag("--skip-vae-encoder", args->opts.skip_vae_encoder,
                "time the VAE decoder only (on a random latent)");
  cmd->add_option("--vae-dtype", args->opts.vae_dtype,
                  "the VAE's dtype (fp32 or bf16; default fp32)")
      ->check(CLI::IsMember({"fp32", "bf16"}));
  cmd->add_option("--dtypes", args->opts.dtypes,
                  "DiT forwards in these dtypes, one after the other (fp32, bf16; default fp32)")
      ->delimiter(',');
  cmd->callback([args] {
    const auto j = vecset::sampling::run_runtime_bench(args->opts);
    if (!args->json.empty()) vecset::fs::write_json_atomic(args->json, j);
    std::printf("%s\n", j.dump(2).c_str());
  });
});

}  // namespace
