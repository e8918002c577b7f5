// Training of the diffusion transformer (model/dit.h) jointly with a small DINOv2-architecture
// image encoder (model/dinov2.h) trained from scratch, on latents of a trained, normalised VAE.
//
// Rectified flow as the sampler expects (sampling/scheduler.h): x_sigma = (1 - sigma) x0 +
// sigma eps, the model predicts v = x0 - eps at t = 1000 sigma; sigma ~ logit-normal
// (sigmoid(N(logit_mean, logit_std))); loss MSE(v_pred, v). The condition is the encoder's
// last_hidden_state of the preprocessed front image, replaced by all zeros with probability
// cond_drop (the unconditional branch of CFG is the all-zero embedding).
//
// Latents: each training shape is encoded `latent_draws` times (different surface subsets and
// tokens); an update draws one posterior sample x0 = mean + std * eps of one draw per item.
//
// Training aids, each off by default (the recipe of the first vecset-tiny) and switchable:
//   pos_init "sincos"   the encoder's position table starts as a 2-D sin-cos table (CLS row 0)
//                       instead of N(0, 0.02); it stays trainable
//   ema_decay > 0       an EMA of the DiT and encoder weights is kept (checkpoint keys
//                       "ema.transformer.*", "ema.image_encoder.*") and is what model/ exports;
//                       validation figures are those of the exported weights
//   schedule "constant" lr constant after warm-up, the last `cooldown` updates decay linearly
//   align_weight > 0    an auxiliary loss on one cross-attention head per DiT block
//                       (align_head): cross-entropy between that head's attention over the image
//                       patches and a Gaussian (align_std patches) around the front projection of
//                       each latent token's VAE query point, on conditioned rows whose sigma lies
//                       in [align_sigma_min, align_sigma_max]. This trains locality; it is not
//                       emergent, and evaluation reports the other heads separately.
//   init_from DIR       the DiT and encoder start from a model folder's transformer/ and
//                       image_encoder_dinov2/ (fresh optimizer moments; use a warm-up)
//   encoder_pretrain_steps > 0
//                       before the first update of a fresh run, the encoder is pre-trained on the
//                       per-patch occupancy of the training shapes' analytic SDF
//                       (train/encoder_pretrain.h; figures in <run>/encoder_pretrain.json)
//   freeze_encoder      the encoder's weights stay as they start (pre-trained or loaded)
//
// Conditioning gaps (every checkpoint, on the validation shapes, at sigma 0.5 and 0.7): the
// velocity MSE with (i) the true image, (ii) the true image with its patch tiles permuted, (iii)
// another shape's image, (iv) the all-zero condition. cond_gap = (iii) - (i) says how much the
// image is used; pos_gap = (ii) - (i) how much its layout is.
//
// Outputs in the run folder: checkpoint.safetensors, loss.csv, loss.png, latents.safetensors (the
// encoded training set, reused on resume) and model/ (the complete TripoSG-layout folder: vae/
// from the VAE folder, transformer/, image_encoder_dinov2/, feature_extractor_dinov2/,
// scheduler/, refreshed at every checkpoint).
#pragma once

#include <torch/torch.h>

#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/dinov2.h"
#include "model/dit.h"
#include "model/image_processor.h"
#include "model/vae.h"
#include "train/optim.h"
#include "train/toy_data.h"
#include "train/vae_train.h"

namespace vecset::train {

struct DitTrainOptions {
  model::TripoSGDiTConfig dit;  // in_channels / cross_attention_dim follow the VAE / encoder
  model::Dinov2Config encoder;
  int image_size = 64;
  int64_t num_tokens = 256;       // latent tokens per shape (as the VAE was trained)
  int64_t surface_points = 2048;  // encoder input points per shape
  int64_t latent_draws = 2;
  int64_t batch = 16;
  double lr = 3e-4;
  int64_t warmup = 200;
  double min_lr_ratio = 0.05;
  double weight_decay = 0.01;
  double grad_clip = 1.0;
  double cond_drop = 0.1;
  double logit_mean = 0.0;
  double logit_std = 1.0;
  uint64_t seed = 0;
  int64_t steps = 10000;
  int64_t checkpoint_every = 250;
  int64_t log_every = 10;
  int64_t val_shapes = 16;
  std::string export_dtype = "f16";
  // Training aids (see the header comment); the defaults are the original recipe.
  std::string pos_init = "normal";       // "normal" | "sincos"
  double ema_decay = 0.0;                // 0: off
  std::string schedule_kind = "cosine";  // "cosine" | "constant"
  int64_t cooldown = 0;                  // constant schedule: updates of linear decay at the end
  double align_weight = 0.0;             // 0: off
  int64_t align_head = 0;                // the first trained head
  int64_t align_heads = 1;               // how many heads from align_head on
  // The gate covers where the edit reads cross-attention: Token Seeding at sigma 0.02-0.5 and
  // pruning near 0.8 (strengths 0.5 and 0.9 in docs/edit-presets.md).
  double align_sigma_min = 0.0;
  double align_sigma_max = 0.85;
  double align_std = 0.75;  // patches
  std::string init_from;    // model folder; empty: random initialisation
  int64_t encoder_pretrain_steps =
      0;                        // > 0: pre-train the encoder first (train/encoder_pretrain.h)
  bool freeze_encoder = false;  // the encoder is not trained with the DiT

  DitTrainOptions();
  void check() const;  // kUsage naming the field
  nlohmann::json to_json() const;
  static DitTrainOptions from_json(const nlohmann::json& j);
  LrSchedule schedule() const {
    return {lr, warmup, steps, min_lr_ratio, schedule_kind == "constant", cooldown};
  }
};

struct LatentSet {
  torch::Tensor mean;    // [S, D, T, C] float32
  torch::Tensor logvar;  // [S, D, T, C]
  torch::Tensor pixels;  // [S, 3, h, w] float32, preprocessed condition images
  torch::Tensor points;  // [S, D, T, 3] float32, the VAE query point of every token
};

// Encodes every shape of `data` (NoGrad) and preprocesses its image.
LatentSet encode_latent_set(model::TripoSGVAEImpl& vae, const ToyData& data,
                            const model::BitImageProcessor& processor, int64_t draws,
                            int64_t surface_points, int64_t num_tokens, uint64_t seed);
torch::Tensor preprocess_images(const torch::Tensor& images_u8,
                                const model::BitImageProcessor& processor);  // [S,H,W,3] u8

struct DitBatch {
  torch::Tensor x_t;     // [B, T, C]
  torch::Tensor t;       // [B] model timesteps 1000 sigma
  torch::Tensor target;  // [B, T, C] x0 - eps
  torch::Tensor pixels;  // [B, 3, h, w]
  torch::Tensor keep;    // [B] float 1 (conditional) / 0 (dropped)
  torch::Tensor sigma;   // [B]
  torch::Tensor points;  // [B, T, 3] the tokens' query points
};
DitBatch make_dit_batch(const LatentSet& set, const DitTrainOptions& o, uint64_t seed);

struct DitLoss {
  torch::Tensor total;  // flow + align_weight * align
  double flow = 0;      // velocity MSE
  double align = NAN;   // alignment cross-entropy (NaN when off or no row in the gate)
};
// MSE of the velocity; `encoder` produces the condition from batch.pixels. With
// o.align_weight > 0 the alignment term is added (see the header comment).
DitLoss dit_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder, const DitBatch& b,
                 const DitTrainOptions& o);

// Token targets of the alignment loss: [B, T, P] over the encoder's patch grid.
torch::Tensor alignment_targets(const torch::Tensor& points, const DitTrainOptions& o);

struct ConditionGaps {
  double mse_true = NAN, mse_permuted = NAN, mse_other = NAN, mse_zero = NAN;
  double cond_gap() const { return mse_other - mse_true; }
  double pos_gap() const { return mse_permuted - mse_true; }
  nlohmann::json to_json() const;
};
// The four velocity MSEs on encoded latents x0 [B, T, C] with their images pixels [B, 3, h, w]
// (B >= 2; "other" pairs item i with image i + 1), averaged over `sigmas`.
ConditionGaps condition_gaps(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder,
                             const torch::Tensor& x0, const torch::Tensor& pixels,
                             const std::vector<double>& sigmas, uint64_t seed);

// Builds both modules (seeded) for a VAE config.
void make_dit_modules(const DitTrainOptions& o, model::TripoSGDiT* dit,
                      model::Dinov2Model* encoder);

// Trains (or resumes) on the latents of the VAE in vae_model_dir (a model folder with vae/).
TrainSummary train_dit(const std::string& run_dir, const std::string& vae_model_dir,
                       const ToyData& data, DitTrainOptions o, bool resume);

}  // namespace vecset::train
