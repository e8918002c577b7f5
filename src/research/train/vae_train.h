// Training of the shape VAE (model/vae.h, TripoSG layout) on toy-world data.
//
// One update: B shapes drawn uniformly; per shape a random subset of `surface_points` surface
// points (encoder input; tokens picked by the VAE's own select_queries: FPS over 4T random
// candidates) and `queries` SDF samples (a `near_fraction` share near the surface, the rest
// uniform in [-1, 1]^3). Target: the truncated, scaled field clamp(-sdf / truncation, -1, 1)
// (positive inside, like the decoder's output), so that the extraction band |v| < 0.95 means
// "within 0.95 truncation of the surface". Loss: L1(decoded, target) + kl_weight * KL(posterior ||
// N(0, I)) (mean over elements); the latent fed to the decoder is a posterior sample.
//
// Latent normalisation: there is no scale factor in the TripoSG format, so after training the
// per-channel mean m and std s of the posterior means (over `stats_shapes` training shapes) are
// folded into the weights (fold_latent_normalisation): z' = (z - m) / s exactly, decoder output
// unchanged. The exported vae/ therefore produces ~unit-variance latents for the DiT.
//
// Outputs in the run folder: checkpoint.safetensors (resumable), loss.csv, loss.png,
// latent_stats.json and model/vae/ (normalised, refreshed at every checkpoint).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/vae.h"
#include "train/optim.h"
#include "train/toy_data.h"

namespace vecset::train {

struct VaeTrainOptions {
  model::TripoSGVAEConfig config;  // default: tiny_vae_config()
  int64_t num_tokens = 256;
  int64_t surface_points = 2048;
  int64_t queries = 1024;
  double near_fraction = 0.75;
  double truncation = 0.05;
  double kl_weight = 1e-6;
  double logvar_bias_init = -6.0;
  int64_t batch = 8;
  double lr = 1e-3;
  int64_t warmup = 200;
  double min_lr_ratio = 0.05;
  double weight_decay = 0.01;
  double grad_clip = 1.0;
  uint64_t seed = 0;
  int64_t steps = 10000;
  int64_t checkpoint_every = 250;
  int64_t log_every = 10;
  int64_t val_shapes = 16;  // held-out shapes (seeds kEvalSeedBase + 900000 ...) for val loss
  int64_t stats_shapes = 256;
  std::string export_dtype = "f32";
  std::string init_from;  // model folder whose vae/ the run starts from (fresh optimizer)

  VaeTrainOptions();
  nlohmann::json to_json() const;
  static VaeTrainOptions from_json(const nlohmann::json& j);
  LrSchedule schedule() const { return {lr, warmup, steps, min_lr_ratio}; }
};

struct VaeBatch {
  torch::Tensor surface;    // [B, Np, 6]
  torch::Tensor query_idx;  // [B, T]
  torch::Tensor points;     // [B, Q, 3]
  torch::Tensor target;     // [B, Q, 1] truncated field, positive inside
  torch::Tensor near;       // [B, Q] bool: near-surface sample
};

// `shapes` (optional): the shape indices to use (one per batch item) instead of random draws.
VaeBatch make_vae_batch(const ToyData& data, const VaeTrainOptions& o, uint64_t seed,
                        const std::vector<int64_t>* shapes = nullptr);

struct VaeLoss {
  torch::Tensor loss;  // scalar with grad
  double l1 = 0, kl = 0, sign_acc = 0, near_sign_acc = 0;
};
// sample: decode a posterior sample (training) or the mode (validation).
VaeLoss vae_loss(model::TripoSGVAEImpl& vae, const VaeBatch& b, const VaeTrainOptions& o,
                 torch::Generator gen, bool sample);

// A freshly initialised VAE (torch::manual_seed(seed)), the logvar half of quant's bias set to
// logvar_bias_init.
model::TripoSGVAE make_vae(const VaeTrainOptions& o);

struct LatentStats {
  torch::Tensor mean;  // [C]
  torch::Tensor std;   // [C]
  nlohmann::json to_json() const;
};
LatentStats latent_stats(model::TripoSGVAEImpl& vae, const ToyData& data, const VaeTrainOptions& o,
                         int64_t shapes);
// z' = (z - mean) / std folded into quant (mean rows and bias, logvar bias - 2 log std) and
// post_quant (columns * std, bias + W mean). Exact up to float rounding.
void fold_latent_normalisation(model::TripoSGVAEImpl& vae, const LatentStats& stats);

// A deep copy (same config, copied weights).
model::TripoSGVAE clone_vae(model::TripoSGVAEImpl& vae);

struct TrainSummary {
  int64_t start_step = 0;
  int64_t steps = 0;   // updates done in total
  double seconds = 0;  // wall time of this invocation
  double last_loss = 0;
};

// Trains (or, with resume and an existing checkpoint, continues) until o.steps updates.
TrainSummary train_vae(const std::string& run_dir, const ToyData& data, const VaeTrainOptions& o,
                       bool resume);

}  // namespace vecset::train

namespace vecset::train {
// Posteriors of data shapes `idx`: per shape a random subset of np surface points (generator
// seeded with mix(seed, shape index)) and T tokens from vae.select_queries (seed likewise).
// query_points (optional): [n, T, 3] xyz of the tokens' query points.
model::Posterior encode_shapes(model::TripoSGVAEImpl& vae, const ToyData& data,
                               const std::vector<int64_t>& idx, int64_t np, int64_t num_tokens,
                               uint64_t seed, torch::Tensor* query_points = nullptr);
}  // namespace vecset::train
