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
// Outputs in the run folder: checkpoint.safetensors, loss.csv, loss.png, latents.safetensors (the
// encoded training set, reused on resume) and model/ (the complete TripoSG-layout folder: vae/
// from the VAE folder, transformer/, image_encoder_dinov2/, feature_extractor_dinov2/,
// scheduler/, refreshed at every checkpoint).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>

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

  DitTrainOptions();
  nlohmann::json to_json() const;
  static DitTrainOptions from_json(const nlohmann::json& j);
  LrSchedule schedule() const { return {lr, warmup, steps, min_lr_ratio}; }
};

struct LatentSet {
  torch::Tensor mean;    // [S, D, T, C] float32
  torch::Tensor logvar;  // [S, D, T, C]
  torch::Tensor pixels;  // [S, 3, h, w] float32, preprocessed condition images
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
};
DitBatch make_dit_batch(const LatentSet& set, const DitTrainOptions& o, uint64_t seed);

// MSE of the velocity; `encoder` produces the condition from batch.pixels.
torch::Tensor dit_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder,
                       const DitBatch& b);

// Builds both modules (seeded) for a VAE config.
void make_dit_modules(const DitTrainOptions& o, model::TripoSGDiT* dit,
                      model::Dinov2Model* encoder);

// Trains (or resumes) on the latents of the VAE in vae_model_dir (a model folder with vae/).
TrainSummary train_dit(const std::string& run_dir, const std::string& vae_model_dir,
                       const ToyData& data, DitTrainOptions o, bool resume);

}  // namespace vecset::train
