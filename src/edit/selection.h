// Token selection for VecSet-Edit: Mask-guided Token Seeding (paper §4.2.1, App. B) and
// Attention-aligned Token Gating (§4.2.2), in the paper's reading and in the official code's.
// Inputs are the streamed statistics of edit/attention_stats.h; outputs are sorted token indices.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <vector>

#include "edit/attention_stats.h"

namespace vecset::edit {

using TokenSet = std::vector<int64_t>;  // sorted, unique

enum class SelectionRule {
  kPaper,     // the paper's equations (masked mass, global top-K layers, Top-10% threshold)
  kOfficial,  // the authors' code (mask-restricted KL, per-step top-K, bottom-p gating threshold)
};

struct SeedingParams {
  SelectionRule rule = SelectionRule::kOfficial;
  int top_k_layers = 8;       // K informative blocks
  double top_fraction = 0.2;  // official: mean of the top 20% scores; paper: 10%
  double beta = 0.2;          // official threshold multiplier (0.2 seeding, 0.1 pruning)
  double alpha = 0.7;         // paper alpha_I; threshold = alpha_scale * alpha * mean(Top10%)
  double alpha_scale = 1.0;   // 1: alpha read as a fraction; 0.01: the literal alpha/100
  // epsilon inside the logs of the KL terms (layer sharpness, official score): the authors use
  // 1e-7 in the initial seeding (attend_2d) and 1e-9 at the pruning step (attention2d)
  double kl_eps = 1e-7;
};

struct GatingParams {
  SelectionRule rule = SelectionRule::kOfficial;
  double cut_off_p = 0.5;  // official: mean of the bottom p-fraction of reference scores
  double alpha = 0.5;      // paper alpha_A
  double alpha_scale = 1.0;
  double top_fraction = 0.1;  // paper Top-10%
};

struct SeedingResult {
  TokenSet tokens;
  torch::Tensor score;  // [N]
  double threshold = 0;
  std::vector<std::vector<int>> layers_per_step;  // chosen blocks (one entry per step; paper: 1)
};

struct GatingResult {
  TokenSet tokens;
  torch::Tensor score;  // [N]
  double threshold = 0;
};

// App. B: D^(l) summed over steps, then TopK_l (paper); or per-step TopK (official).
std::vector<int> top_k_blocks(const std::vector<CrossStats>& stats, int step, int k);
std::vector<int> top_k_blocks_global(const std::vector<CrossStats>& stats, int k);

// eq. (threshold): tau = scale * mean(Top_fraction(score)).
double top_fraction_threshold(const torch::Tensor& score, double fraction, double scale);
// Official gating threshold: mean of the floor(p |R|) smallest reference scores (at least one).
double bottom_p_threshold(const torch::Tensor& score, const TokenSet& reference, double p);

// eq. (V_I): Mask-guided Token Seeding from cross statistics of all observed steps.
SeedingResult token_seeding(const std::vector<CrossStats>& stats, const SeedingParams& params);
// eq. (V_A): Attention-aligned Token Gating from self-attention mass towards `reference`.
GatingResult token_gating(const std::vector<SelfStats>& stats, const TokenSet& reference,
                          const GatingParams& params);

// Set algebra on sorted token sets.
TokenSet set_difference(const TokenSet& a, const TokenSet& b);
TokenSet set_union(const TokenSet& a, const TokenSet& b);
TokenSet set_intersection(const TokenSet& a, const TokenSet& b);
TokenSet complement(const TokenSet& a, int64_t n);
TokenSet to_token_set(const torch::Tensor& mask_or_indices);

}  // namespace vecset::edit
