// Runtime measurement of the engine on this machine (`vecset bench runtime`): SGEMM throughput as
// the yardstick, one DiT forward at the released size per dtype (random weights, CFG batch 2), the
// VAE decoder's query throughput with the latent's KV cached, the VAE encoder on 204,800 points,
// and the peak resident memory of each stage.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/config.h"

namespace vecset::sampling {

struct RuntimeBenchOptions {
  bool quick = false;           // reduced model sizes (seconds instead of minutes)
  int64_t tokens = 2048;        // DiT latent tokens
  int64_t batch = 2;            // DiT batch (2 = one CFG step)
  int64_t cond_tokens = 257;    // DINOv2 tokens at 224 px
  int64_t vae_points = 204800;  // encoder surface points
  int64_t vae_queries = 32768;  // decoder query points timed (in the edit's decode chunks)
  int64_t sgemm_n = 4096;       // square matrix side of the SGEMM yardstick
  // The batch's first row conditioned on zeros, as a guided step's unconditional row is (bf16
  // leaves its cross-attention out: model/dit.h); off: every row a random condition.
  bool cfg_uncond = false;
  bool skip_dit = false;
  bool skip_vae = false;
  bool skip_vae_encoder = false;   // time the decoder only (its latent: random tokens)
  std::string vae_dtype = "fp32";  // the VAE's dtype (fp32, bf16; the edit's decode runs in bf16
                                   // where --dtype auto picks it)
  // DiT forwards, one per dtype ("fp32", "bf16"), on the same random weights; the first one's
  // figures are also the report's top-level dit_* keys.
  std::vector<std::string> dtypes = {"fp32"};
};

// The small VAE of the --quick runs (128/256 wide, 2/4 layers, 4 heads; the released one's latent
// channels), shared by `bench runtime --quick` and `bench edit-time --quick`.
model::TripoSGVAEConfig quick_vae_config();

// DiT FLOPs of one forward as in docs (2 FLOPs per multiply-accumulate): per block self-attention
// projections 8 L D^2 and core 4 L^2 D, cross-attention Q/O 4 L D^2, K/V 4 M Dc D and core
// 4 L M D, FFN 16 L D^2; long-skip linears 4 L D^2 each; proj_in/out and the time MLP. L = N + 1.
double dit_forward_flops(int64_t batch, int64_t tokens, int64_t cond_tokens, int64_t width,
                         int64_t layers, int64_t in_channels, int64_t cond_dim);

// Peak resident set size of this process in MiB (VmHWM), and a best-effort reset of that peak
// (/proc/self/clear_refs) so that each stage reports its own; returns false when it cannot reset.
double peak_rss_mb();
double current_rss_mb();
bool reset_peak_rss();

// Runs the measurements and returns them as JSON (keys: sgemm_gflops, dit_forward_seconds,
// dit_gflops, dit_fraction_of_sgemm, vae_decoder_queries_per_second, vae_decoder_prepare_seconds,
// vae_encoder_seconds, vae_select_queries_seconds, *_peak_rss_mb, peak_rss_mb, threads, sizes,
// dit_block0_breakdown, dit_by_dtype, dit_bf16_speedup, cpu_features, onednn_version). Throughputs
// are also given per CPU second of this process
// (*_per_cpu_second, dit_fraction_of_sgemm_cpu): on a shared machine wall time includes waiting
// for a core, CPU time does not.
nlohmann::json run_runtime_bench(const RuntimeBenchOptions& options);

}  // namespace vecset::sampling
