// Streamed attention statistics for VecSet-Edit (paper §4.2, App. B; official code: method doc §2).
//
// Both observers receive (q, k) of the conditional CFG half at each observed DiT block and reduce
// them on the fly: no N x N map is ever kept, and what is kept is O(N) per (step, block).
//
//   CrossStatsObserver(patch_mask)   per (step, block): the layer sharpness D (App. B eq. for
//                                    D^(l)), the masked attention mass a_M(i) (paper eq. a_M) and
//                                    the official mask-restricted KL score S(i) (method doc §2.3)
//   SelfMassObserver(reference)      per (step, block): a_self(i), the attention mass token i pays
//                                    to a reference token set (paper eq. a_self), as a mean over
//                                    the reference set (official code; same ranking as the sum)
//
// Conventions (as the reference): index 0 of the DiT sequence is the time token and key column 0
// of the cross-attention is the image CLS token. Probabilities are the softmax over ALL keys, then
// the time row (and time/CLS column) are dropped, so rows need not sum to 1.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <set>
#include <vector>

#include "model/attention.h"

namespace vecset::edit {

struct CrossStats {
  int step = 0;
  int block = 0;
  double layer_kl = 0;      // D_{b,s} = (1/N) sum_i sum_j A_ij (log(A_ij+eps) - log(m_j+eps))
  torch::Tensor mask_mass;  // [N] a_M(i) = sum_{j in M} A_ij
  torch::Tensor mask_kl;    // [N] S(i) = sum_{j in M} A_ij (log(A_ij+eps) - log(m_j+eps))
};

struct SelfStats {
  int step = 0;
  int block = 0;
  torch::Tensor mass;  // [N] mean_{j in R} A_self[i, j]
};

// Which blocks and steps to observe. Empty `blocks`: all blocks.
struct ObservePlan {
  std::set<int> blocks;
  bool wants(int block) const { return blocks.empty() || blocks.count(block) > 0; }
};

class CrossStatsObserver : public model::AttentionObserver {
 public:
  // patch_mask: [P] bool/float over the image patches in raster order (P = keys - 1).
  CrossStatsObserver(torch::Tensor patch_mask, ObservePlan plan = {}, double eps = 1e-7);
  void set_step(int step) { step_ = step; }
  void observe(const model::AttentionTap& tap) override;
  const std::vector<CrossStats>& stats() const { return stats_; }
  // Bytes held by the statistics (for the memory report).
  int64_t bytes() const;
  // Bytes that keeping the head-averaged fp32 probability maps [Lq, Lk] of the same observations
  // would take (what explicit-map implementations store; method doc §2.1).
  int64_t explicit_bytes() const { return explicit_bytes_; }

 private:
  torch::Tensor mask_;
  ObservePlan plan_;
  double eps_;
  int step_ = 0;
  int64_t explicit_bytes_ = 0;
  std::vector<CrossStats> stats_;
};

class SelfMassObserver : public model::AttentionObserver {
 public:
  // reference: token indices (0-based over the N latent tokens, time token excluded).
  SelfMassObserver(std::vector<int64_t> reference, ObservePlan plan = {});
  void set_step(int step) { step_ = step; }
  void observe(const model::AttentionTap& tap) override;
  const std::vector<SelfStats>& stats() const { return stats_; }
  int64_t bytes() const;
  int64_t explicit_bytes() const { return explicit_bytes_; }  // as CrossStatsObserver's

 private:
  torch::Tensor ref_cols_;  // reference + 1 (key columns including the time token)
  ObservePlan plan_;
  int step_ = 0;
  int64_t explicit_bytes_ = 0;
  std::vector<SelfStats> stats_;
};

// Several observers behind one tap (e.g. cross statistics and self mass in the same forward). The
// fan-out's own cond_batch_index decides which batch row the taps carry.
class ObserverFanout : public model::AttentionObserver {
 public:
  explicit ObserverFanout(std::vector<model::AttentionObserver*> observers);
  void observe(const model::AttentionTap& tap) override;

 private:
  std::vector<model::AttentionObserver*> observers_;
};

// Head-averaged cross-attention probabilities without the time row and CLS column, [N, P],
// computed in query chunks (shared by the observer and by tests of it).
torch::Tensor cross_probs_mean(const model::AttentionTap& tap, int64_t chunk = 1024);
// Mass towards key columns `cols` of the head-averaged self-attention, rows 1.., [N]; streamed
// over heads and query chunks so that at most chunk x L scores exist at once.
torch::Tensor self_mass_mean(const model::AttentionTap& tap, const torch::Tensor& cols,
                             int64_t chunk = 512);

}  // namespace vecset::edit
