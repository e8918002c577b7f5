#include "sampling/runtime_bench.h"

#include <sys/resource.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>
#include <thread>

#include <dlfcn.h>

#include "core/allocator.h"
#include "core/clock.h"
#include "core/cpu_features.h"
#include "core/error.h"
#include "core/log.h"
#include "core/threads.h"
#include "model/attention.h"
#include "model/dit.h"
#include "model/vae.h"
#include "sampling/pipeline.h"

namespace vecset::sampling {

namespace {

double status_field_mb(const char* field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  const std::string key = std::string(field) + ":";
  while (std::getline(in, line)) {
    if (line.rfind(key, 0) == 0) {
      long kb = 0;
      std::sscanf(line.c_str() + key.size(), "%ld", &kb);
      return kb / 1024.0;
    }
  }
  return 0.0;
}

// CPU time of this process (all threads, user + system), in seconds.
double process_cpu_seconds() {
  rusage ru{};
  getrusage(RUSAGE_SELF, &ru);
  return double(ru.ru_utime.tv_sec + ru.ru_stime.tv_sec) +
         1e-6 * double(ru.ru_utime.tv_usec + ru.ru_stime.tv_usec);
}

// Wall and process CPU seconds of the fastest (by wall time) of `reps` runs of f, after one
// warm-up when `warm`. CPU time tells the work done when other processes share the cores.
struct Timing {
  double wall = 1e300;
  double cpu = 0.0;
};

template <typename F>
Timing best_time(int reps, bool warm, F&& f) {
  if (warm) f();
  Timing best;
  for (int i = 0; i < reps; ++i) {
    const auto t0 = Clock::now();
    const double c0 = process_cpu_seconds();
    f();
    const double wall = seconds_since(t0);
    if (wall < best.wall) best = {wall, process_cpu_seconds() - c0};
  }
  return best;
}

Timing gemm_time(int64_t n, int reps, torch::ScalarType dtype = torch::kFloat32) {
  torch::NoGradGuard ng;
  auto a = torch::randn({n, n}).to(dtype);
  auto b = torch::randn({n, n}).to(dtype);
  auto c = torch::empty({n, n}, a.options());
  return best_time(reps, true, [&] { torch::mm_out(c, a, b); });
}

// While alive, the CPU thread policy of the pipeline for `dtype` (prefer_intra_op_threads for
// bf16); the previous one after.
struct ThreadsFor {
  int torch_threads = torch::get_num_threads(), blas_threads = blas_pool_threads();
  explicit ThreadsFor(torch::ScalarType dtype) {
    if (dtype == torch::kBFloat16) prefer_intra_op_threads();
  }
  ~ThreadsFor() {
    torch::set_num_threads(torch_threads);
    if (blas_threads > 0) set_blas_pool_threads(blas_threads);
  }
};

// The oneDNN that LibTorch loaded (its dnnl_version(), found at run time: LibTorch does not
// install oneDNN's headers), or "" when there is none.
std::string onednn_version() {
  struct Version {  // dnnl_version_t
    int major, minor, patch;
    const char* hash;
    unsigned cpu_runtime, gpu_runtime;
  };
  using Fn = const Version* (*)();
  auto fn = reinterpret_cast<Fn>(::dlsym(RTLD_DEFAULT, "dnnl_version"));
  if (!fn) return "";
  const Version* v = fn();
  return std::to_string(v->major) + "." + std::to_string(v->minor) + "." + std::to_string(v->patch);
}

}  // namespace

double peak_rss_mb() {
  return status_field_mb("VmHWM");
}
double current_rss_mb() {
  return status_field_mb("VmRSS");
}

bool reset_peak_rss() {
  std::ofstream out("/proc/self/clear_refs");
  if (!out) return false;
  out << "5";
  out.flush();
  return static_cast<bool>(out);
}

model::TripoSGVAEConfig quick_vae_config() {
  model::TripoSGVAEConfig vc;
  vc.width_encoder = 128;
  vc.width_decoder = 256;
  vc.num_layers_encoder = 2;
  vc.num_layers_decoder = 4;
  vc.num_attention_heads = 4;
  return vc;
}

double dit_forward_flops(int64_t batch, int64_t tokens, int64_t cond_tokens, int64_t width,
                         int64_t layers, int64_t in_channels, int64_t cond_dim) {
  const double L = double(tokens) + 1.0, D = double(width), M = double(cond_tokens);
  const double Dc = double(cond_dim), N = double(tokens), C = double(in_channels);
  const double per_block = 8 * L * D * D      // self-attention q, k, v, out projections
                           + 4 * L * L * D    // self-attention q k^T and p v
                           + 4 * L * D * D    // cross-attention q and out
                           + 4 * M * Dc * D   // cross-attention k and v from the condition
                           + 4 * L * M * D    // cross-attention core
                           + 16 * L * D * D;  // feed-forward (4x inner)
  const double skips = double(layers / 2) * 2 * L * (2 * D) * D;
  const double io = 2 * N * C * D + 2 * N * D * C + 2 * (D * 4 * D + 4 * D * D);
  return double(batch) * (double(layers) * per_block + skips + io);
}

namespace {

// One DiT forward (and block 0's pieces) in `dtype`, on random weights built in that dtype.
nlohmann::json dit_forward_bench(const RuntimeBenchOptions& o, torch::ScalarType dtype,
                                 double sgemm_gflops, double sgemm_gflops_per_cpu_second) {
  nlohmann::json j;
  const auto opts = torch::TensorOptions().dtype(dtype);
  // bf16 products run in oneDNN on LibTorch's pool: the thread policy the pipeline uses for it.
  const ThreadsFor policy(dtype);
  j["threads"] = torch::get_num_threads();
  j["blas_pool_threads"] = blas_pool_threads();
  reset_peak_rss();
  model::TripoSGDiTConfig dc;  // released: 16 heads, width 2048, 64 ch, 21 layers, cond 1024
  int64_t tokens = o.tokens;
  int64_t cond_tokens = o.cond_tokens;
  if (o.quick) {
    dc.num_attention_heads = 8;
    dc.width = 512;
    dc.num_layers = 5;
    dc.cross_attention_dim = 256;
    tokens = std::min<int64_t>(tokens, 512);
  }
  auto t0 = Clock::now();
  torch::manual_seed(0);
  model::TripoSGDiT dit(dc, opts);
  dit->eval();
  j["dit_build_seconds"] = seconds_since(t0);
  j["dit_config"] = dc.to_json();
  j["dit_tokens"] = tokens;
  j["dit_batch"] = o.batch;
  j["dit_cond_tokens"] = cond_tokens;
  int64_t params = 0;
  for (const auto& p : dit->parameters()) params += p.numel();
  j["dit_parameters"] = params;
  auto x = torch::randn({o.batch, tokens, dc.in_channels}).to(dtype);
  auto t = torch::full({o.batch}, 980.f);
  auto cond = torch::randn({o.batch, cond_tokens, dc.cross_attention_dim}).to(dtype);
  if (o.cfg_uncond && o.batch >= 2) cond[0].zero_();
  j["dit_cfg_uncond"] = o.cfg_uncond && o.batch >= 2;
  j["dtype"] = dtype_label(dtype);
  const double flops = dit_forward_flops(o.batch, tokens, cond_tokens, dc.width, dc.num_layers,
                                         dc.in_channels, dc.cross_attention_dim);
  log::info("bench: DiT forward (", dtype_label(dtype), "), ", params, " parameters, batch ",
            o.batch, " x ", tokens, " tokens, ", flops / 1e12, " TFLOP");
  const Timing td = best_time(o.quick ? 3 : 1, o.quick, [&] { dit->forward(x, t, cond); });
  const double secs = td.wall;
  j["dit_forward_flops"] = flops;
  j["dit_forward_seconds"] = secs;
  j["dit_forward_cpu_seconds"] = td.cpu;
  j["dit_gflops"] = flops / secs / 1e9;
  j["dit_gflops_per_cpu_second"] = flops / td.cpu / 1e9;
  j["dit_fraction_of_sgemm"] = j["dit_gflops"].get<double>() / sgemm_gflops;
  j["dit_fraction_of_sgemm_cpu"] =
      j["dit_gflops_per_cpu_second"].get<double>() / sgemm_gflops_per_cpu_second;
  log::info("bench: DiT forward ", secs, " s, ", j["dit_gflops"].get<double>(), " GFLOP/s");

  // Where the time goes: the pieces of block 0 at the same sizes (GFLOP per CPU second, so
  // that other load on the machine does not distort the comparison).
  {
    auto& blk = dit->blocks[0];
    const int64_t L = tokens + 1, D = dc.width, H = dc.num_attention_heads, d = D / H;
    const double B = double(o.batch), M = double(cond_tokens), Dc = double(dc.cross_attention_dim);
    auto h = torch::randn({o.batch, L, D}).to(dtype);
    auto q = torch::randn({o.batch, H, L, d}).to(dtype);
    auto k = torch::randn({o.batch, H, L, d}).to(dtype);
    auto v = torch::randn({o.batch, H, L, d}).to(dtype);
    auto w = torch::randn({D, D}).to(dtype);
    const int reps = o.quick ? 3 : 1;
    nlohmann::json bd;
    auto record = [&](const char* name, double part_flops, const Timing& tm) {
      bd[std::string(name) + "_seconds"] = tm.wall;
      bd[std::string(name) + "_gflops_per_cpu_second"] = part_flops / tm.cpu / 1e9;
    };
    record("self_attention", B * (8.0 * L * D * D + 4.0 * L * L * D),
           best_time(reps, o.quick, [&] { blk->attn1->forward(blk->norm1(h)); }));
    record("cross_attention", B * (4.0 * L * D * D + 4.0 * M * Dc * D + 4.0 * L * M * D),
           best_time(reps, o.quick, [&] { blk->attn2->forward(blk->norm2(h), cond); }));
    record("feed_forward", B * 16.0 * L * D * D,
           best_time(reps, o.quick, [&] { blk->ff(blk->norm3(h)); }));
    record("attention_core", B * 4.0 * L * L * D, best_time(reps, o.quick, [&] {
             model::scaled_dot_product(q, k, v, 1.0 / std::sqrt(double(d)));
           }));
    record("linear_DxD", B * 2.0 * L * D * D,
           best_time(reps, o.quick, [&] { torch::linear(h, w); }));
    j["dit_block0_breakdown"] = bd;
  }
  j["dit_peak_rss_mb"] = peak_rss_mb();
  return j;
}

}  // namespace

nlohmann::json run_runtime_bench(const RuntimeBenchOptions& o) {
  torch::NoGradGuard ng;
  nlohmann::json j;
  const bool reset_ok = reset_peak_rss();
  j["threads"] = torch::get_num_threads();
  j["interop_threads"] = torch::get_num_interop_threads();
  j["blas_pool_threads"] = blas_pool_threads();
  j["hardware_concurrency"] = static_cast<int>(std::thread::hardware_concurrency());
  j["torch_version"] = TORCH_VERSION;
  j["onednn_version"] = onednn_version();
  j["cpu_features"] = cpu_features().names();
  j["allocator"] = allocator_policy_in_force();
  j["cpu_native_bf16"] = cpu_features().native_bf16();
  j["quick"] = o.quick;
  j["peak_rss_per_stage"] = reset_ok;

  // --- SGEMM yardstick -------------------------------------------------------------------------
  const int64_t n = o.quick ? std::min<int64_t>(o.sgemm_n, 1024) : o.sgemm_n;
  log::info("bench: SGEMM ", n, "x", n, " (", torch::get_num_threads(), " LibTorch threads, ",
            blas_pool_threads(), " OpenBLAS pool threads)");
  j["sgemm_n"] = n;
  const Timing ts = gemm_time(n, 3);
  const double sgemm_flops = 2.0 * double(n) * n * n;
  j["sgemm_gflops"] = sgemm_flops / ts.wall / 1e9;
  j["sgemm_gflops_per_cpu_second"] = sgemm_flops / ts.cpu / 1e9;
  log::info("bench: SGEMM ", j["sgemm_gflops"].get<double>(), " GFLOP/s");
  if (std::find(o.dtypes.begin(), o.dtypes.end(), "bf16") != o.dtypes.end()) {
    const ThreadsFor policy(torch::kBFloat16);
    const Timing tb = gemm_time(n, 3, torch::kBFloat16);
    j["bf16_gemm_gflops"] = sgemm_flops / tb.wall / 1e9;
    j["bf16_gemm_gflops_per_cpu_second"] = sgemm_flops / tb.cpu / 1e9;
    log::info("bench: bf16 GEMM ", j["bf16_gemm_gflops"].get<double>(), " GFLOP/s");
  }

  // --- DiT forward, per dtype ---------------------------------------------------------------
  if (!o.skip_dit) {
    nlohmann::json by;
    for (const auto& name : o.dtypes) {
      const torch::ScalarType dt = parse_dtype(name);
      VECSET_CHECK(dt != torch::kFloat16, ErrorCode::kUnsupported,
                   "bench runtime: fp16 does not run on a CPU; choose fp32 or bf16");
      by[dtype_label(dt)] = dit_forward_bench(o, dt, j["sgemm_gflops"].get<double>(),
                                              j["sgemm_gflops_per_cpu_second"].get<double>());
    }
    // The first dtype's figures also at the top level (the keys of earlier reports).
    for (const auto& [k, v] : by[dtype_label(parse_dtype(o.dtypes.front()))].items()) j[k] = v;
    j["dit_by_dtype"] = by;
    if (by.contains("fp32") && by.contains("bf16"))
      j["dit_bf16_speedup"] = by["fp32"]["dit_forward_seconds"].get<double>() /
                              by["bf16"]["dit_forward_seconds"].get<double>();
  }

  // --- VAE ------------------------------------------------------------------------------------
  if (!o.skip_vae) {
    reset_peak_rss();
    model::TripoSGVAEConfig vc;  // released: 8 heads, 512/1024 wide, 8/16 layers, 64 ch
    int64_t points = o.vae_points, queries = o.vae_queries, num_tokens = 2048;
    if (o.quick) {
      vc = quick_vae_config();
      points = std::min<int64_t>(points, 20000);
      queries = std::min<int64_t>(queries, 8192);
      num_tokens = 512;
    }
    auto t0 = Clock::now();
    torch::manual_seed(1);
    const auto vae_dtype = parse_dtype(o.vae_dtype);
    check_device_dtype(torch::kCPU, vae_dtype);
    const ThreadsFor threads(vae_dtype);
    j["vae_threads"] = torch::get_num_threads();
    model::TripoSGVAE vae(vc, torch::TensorOptions().dtype(vae_dtype));
    vae->eval();
    j["vae_build_seconds"] = seconds_since(t0);
    j["vae_config"] = vc.to_json();
    j["vae_dtype"] = dtype_label(vae_dtype);
    j["vae_tokens"] = num_tokens;
    j["vae_points"] = points;
    j["vae_queries"] = queries;
    torch::Tensor latent;
    if (o.skip_vae_encoder) {
      latent = torch::randn({1, num_tokens, vc.latent_channels}).to(vae_dtype);
    } else {
      // A unit sphere's surface with its normals.
      auto xyz = torch::randn({1, points, 3});
      xyz = xyz / xyz.norm(2, -1, true);
      auto surface = torch::cat({xyz, xyz}, -1);
      torch::Tensor idx;
      j["vae_select_queries_seconds"] =
          best_time(1, false, [&] { idx = vae->select_queries(surface, num_tokens, 42); }).wall;
      model::Posterior post;
      const Timing te =
          best_time(1, false, [&] { post = vae->encode(surface.to(vae_dtype), idx); });
      j["vae_encoder_seconds"] = te.wall;
      j["vae_encoder_cpu_seconds"] = te.cpu;
      log::info("bench: VAE encoder ", j["vae_encoder_seconds"].get<double>(), " s for ", points,
                " points");
      latent = post.mode();
    }
    model::DecoderCache cache;
    j["vae_decoder_prepare_seconds"] =
        best_time(1, false, [&] { cache = vae->prepare(latent); }).wall;
    auto pts = torch::rand({1, queries, 3}) * 2.01f - 1.005f;
    const Timing tq =
        best_time(1, o.quick, [&] { vae->query(cache, pts, PipelineOptions{}.decode_chunk); });
    j["vae_decoder_query_seconds"] = tq.wall;
    j["vae_decoder_queries_per_second"] = double(queries) / tq.wall;
    j["vae_decoder_queries_per_cpu_second"] = double(queries) / tq.cpu;
    log::info("bench: VAE decoder ", j["vae_decoder_queries_per_second"].get<double>(),
              " queries/s (KV cached)");
    j["vae_peak_rss_mb"] = peak_rss_mb();
  }
  j["peak_rss_mb"] = peak_rss_mb();
  j["current_rss_mb"] = current_rss_mb();
  return j;
}

}  // namespace vecset::sampling
