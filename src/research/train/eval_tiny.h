// Evaluation of a small TripoSG-layout model (vecset-tiny) on held-out toy shapes, in the
// benchmark frame (model frame x 0.5, objects in [-0.45, 0.45]^3) with the benchmark's Chamfer
// recipe (geometry::bench_chamfer: 20,480 area-weighted samples per mesh, voxel downsampling at
// 0.01, 0.5 (mean NN a->b + mean NN b->a), no edit region).
//
// Per held-out shape (seeds seed_base .. seed_base + count - 1, never trained on):
//   truth       toy mesher at truth_resolution (exact surface, Newton-projected vertices)
//   vae         encode surface points (mode), decode, extract (coarse-to-fine ladder, band 0.95)
//   image_to_3d the front condition image -> image encoder -> rectified-flow sampling with CFG ->
//               decode -> extract
//   floor       the analytic truncated SDF through the same extraction (the protocol's floor)
// Figures: vae_roundtrip_chamfer, image_to_3d_chamfer, shuffled_pair_chamfer (generated i vs
// truth i+1), truth_pair_chamfer (truth i vs truth i+1), extraction_floor_chamfer, and token
// locality: for encoded latents noised at each of locality_sigmas, the share of tokens whose
// top cross-attention patch (head mean, CLS excluded) lies within one patch (Chebyshev) of the
// patch containing the projection of the token's query point; alongside the chance level (a
// uniformly random patch) and the same figure with query points shuffled among tokens, for the
// head mean (what Token Seeding reads) and for each head on its own (per_head_hit); and the
// trainer's conditioning gaps (train/dit_train.h) on the held-out shapes' encoded latents.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "geometry/mesh.h"
#include "model/vae.h"
#include "toy/world.h"

namespace vecset::train {

struct TinyEvalOptions {
  uint64_t seed_base = 1000000000;  // toy::kEvalSeedBase
  int count = 16;
  int steps = 50;  // sampler steps
  double guidance = 3.0;
  uint64_t sample_seed = 0;
  std::vector<int> ladder{64};  // extraction cells per level (one entry: dense)
  int truth_resolution = 128;
  int64_t num_tokens = 256;
  int64_t surface_points = 2048;
  double floor_truncation = 0.05;
  bool generation = true;  // false: VAE figures only
  bool sampling = true;    // false: no image-to-3D sampling (locality and gaps still measured)
  bool locality = true;
  std::vector<double> locality_sigmas{0.2, 0.5, 0.8};
  int sheet_count = 16;
  int sheet_cell = 80;
  // The held-out shapes' turn (toy::WorldOptions): v1-v2.2's front world by default; the world
  // of v3 (any side) with max_yaw_deg 180 and tilt -10..40. With a turned world the figures are
  // also given per view-azimuth bucket (azimuth_buckets of 360 / buckets degrees).
  float max_yaw_deg = 34.f;
  float min_tilt_deg = 0.f;
  float max_tilt_deg = 0.f;
  int azimuth_buckets = 8;
  // > 0: each round trip also decoded with the decoder's adaptive KV selection at this share
  // (model::AdaptiveKv), its surface compared with the full attention's (Chamfer, bench frame).
  double adaptive_kv = 0;

  nlohmann::json to_json() const;
};

// Marching-cubes mesh of a latent [1, T, C] (model frame).
geometry::Mesh decode_mesh(model::TripoSGVAEImpl& vae, const torch::Tensor& latent,
                           const std::vector<int>& ladder, const model::AdaptiveKv& kv = {});

// Runs the evaluation on the model folder; fills `sheet` (when non-null) with the first
// sheet_count shapes: input image | truth | VAE round trip | generated (front) | generated.
nlohmann::json evaluate_tiny(const std::string& model_dir, const TinyEvalOptions& options,
                             Image* sheet = nullptr);

}  // namespace vecset::train
