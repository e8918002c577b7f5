// TripoSG attention (diffusers `Attention` driven by TripoSGAttnProcessor2_0) and its observation
// point.
//
//   Attention(AttentionOptions, options)  keys: [norm_q, norm_k (RMS, [head_dim])], [norm_cross
//       (LayerNorm, [context_dim])], to_q [C, C], to_k/to_v [C, context_dim] (no bias),
//       to_out.0 [C, C] + bias.
//   forward(x [B, L, C], context [B, M, Cc] or undefined for self-attention, tap) -> [B, L, C]
//   project_kv(context) -> per-head {k, v} [B, H, M, d] for reuse across query chunks
//   attend(x, kv, tap, select)  cross-attention against precomputed keys/values, optionally over
//       each head's best keys only (KeySelection: FlashVDM's adaptive KV selection)
//
// THE HEAD SPLIT IS INTERLEAVED (the checkpoint was trained with it):
//   self:  cat(to_q x, to_k x, to_v x) viewed [B, L, H, 3d]; per head q | k | v.
//   cross: q = to_q x viewed [B, L, H, d]; cat(to_k c, to_v c) viewed [B, M, H, 2d]; per head k |
//   v.
// Optional RMS QK-norm acts on the per-head q and k after the split. Scale 1/sqrt(d), no mask.
//
// Observation: an AttentionObserver, when one is given, receives an AttentionTap per attention
// call (block index, self/cross, per-head q and k after split and QK-norm [B, H, L, d], v, scale).
// Nothing is computed or stored for it otherwise. With `cond_batch_index >= 0` the tap carries
// only that batch row (CFG batch [uncond; cond] -> 1). attention_probs / attention_probs_mean
// turn a tap into explicit softmax probabilities for probes, tests and debugging.
//
// The output path never materialises full probability maps: scaled_dot_product_attention on
// LibTorch 2.x, chunked bmm/softmax (scale folded into q) on 1.x.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <utility>

#include "model/layers.h"

namespace vecset::model {

enum class AttentionKind { kSelf, kCross };
enum class AttentionSite { kTransformer, kVaeEncoder, kVaeDecoder };

const char* attention_kind_name(AttentionKind kind);  // "self" / "cross"
const char* attention_site_name(AttentionSite site);  // "transformer" / "vae.encoder" / ...

struct AttentionTap {
  AttentionSite site = AttentionSite::kTransformer;
  int block = 0;  // index in the module's `blocks`
  AttentionKind kind = AttentionKind::kSelf;
  torch::Tensor q;  // [B', H, Lq, d] after the interleaved split and QK-norm
  torch::Tensor k;  // [B', H, Lk, d]
  torch::Tensor v;  // [B', H, Lk, d]
  double scale = 1.0;
};

class AttentionObserver {
 public:
  virtual ~AttentionObserver() = default;
  virtual void observe(const AttentionTap& tap) = 0;
  // >= 0: taps carry only this batch row (and it must exist); -1: the whole batch.
  int64_t cond_batch_index = -1;
};

// Where an attention module sits, for its taps. observer == nullptr: no observation.
struct TapPoint {
  AttentionObserver* observer = nullptr;
  AttentionSite site = AttentionSite::kTransformer;
  int block = 0;
};

// softmax(q k^T * scale) per head: [B', H, Lq, Lk] (float32).
torch::Tensor attention_probs(const AttentionTap& tap);
// Mean over heads: [B', Lq, Lk] (float32); never holds more than one head's map at a time.
torch::Tensor attention_probs_mean(const AttentionTap& tap);

// The core softmax(q k^T * scale) v on per-head tensors [B, H, L, d]; chunked over queries so that
// at most ~`max_scores` scores exist at once (1.x path).
torch::Tensor scaled_dot_product(const torch::Tensor& q, const torch::Tensor& k,
                                 const torch::Tensor& v, double scale,
                                 int64_t max_scores = int64_t(1) << 25);

// FlashVDM's adaptive KV selection (Lai et al. 2025, "Unleashing Vecset Diffusion Model for Fast
// Shape Generation"): the scores of every `probe_stride`-th query against all keys, averaged over
// those queries per head, pick each head's `keep` best keys, and every query of the call attends
// over those only. The queries of one call should be one sub-volume (TripoSGVAE::query_adaptive).
// keep 0, or at least the number of keys: full attention.
struct KeySelection {
  int64_t keep = 0;
  int64_t probe_stride = 100;
};

struct AttentionOptions {
  int64_t query_dim = 0;
  int64_t heads = 1;
  int64_t context_dim = 0;  // 0: self-attention (keys from x)
  bool qk_norm = false;     // RMSNorm on per-head q and k (eps 1e-6)
  bool norm_cross = false;  // LayerNorm on the context (eps 1e-5)
};

class AttentionImpl : public torch::nn::Module {
 public:
  AttentionImpl(const AttentionOptions& opts, const torch::TensorOptions& options = {});

  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& context = {},
                        const TapPoint& tap = {});
  // Keys and values of a context for cross-attention: {k, v}, each [B, H, M, d].
  std::pair<torch::Tensor, torch::Tensor> project_kv(const torch::Tensor& context);
  torch::Tensor attend(const torch::Tensor& x, const std::pair<torch::Tensor, torch::Tensor>& kv,
                       const TapPoint& tap = {}, const KeySelection& select = {});

  bool is_cross() const { return cross_; }
  int64_t heads() const { return opts_.heads; }
  int64_t head_dim() const { return head_dim_; }

  RMSNorm norm_q{nullptr};        // [head_dim]
  RMSNorm norm_k{nullptr};        // [head_dim]
  LayerNorm norm_cross{nullptr};  // [context_dim]
  Linear to_q{nullptr};           // [C, C]
  Linear to_k{nullptr};           // [C, context_dim]
  Linear to_v{nullptr};           // [C, context_dim]
  Linear to_out0{nullptr};        // to_out.0: [C, C] + bias (to_out.1 is Dropout, no weights)

 private:
  torch::Tensor finish(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                       AttentionKind kind, const TapPoint& tap, int64_t B, int64_t L);
  AttentionOptions opts_;
  bool cross_;
  int64_t head_dim_;
  double scale_;
};
TORCH_MODULE(Attention);

}  // namespace vecset::model
