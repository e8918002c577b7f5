// The TripoSG diffusion transformer (TripoSGDiTModel) and the block it shares with the VAE.
//
// Notation: B batch, N latent tokens, C latent channels, W width, M condition tokens, D condition
// width, H heads.
//
//   DiTBlock(DiTBlockOptions)  keys norm1, attn1, norm2, attn2, norm3, ff, [skip_norm, skip_linear]
//     forward(x [B, L, W], context, skip, tap): [skip merge: skip_norm(skip_linear([skip | x]))]
//       -> x += attn1(norm1 x) -> x += attn2(norm2 x, context) -> x += ff(norm3 x)
//     forward_kv(x, kv, skip, tap): the same with attn2's keys and values given (attn2->project_kv)
//   TripoSGDiTConfig           transformer/config.json
//   TripoSGDiT(config)         keys time_proj.*, proj_in, blocks.{i}, norm_out, proj_out
//     forward(x [B, N, C], t [B] float on 0..1000, cond [B, M, D], observer*, trace*) -> [B, N, C]
//       the velocity (points from noise to data). The time token is prepended, runs through every
//       block and is dropped after norm_out. Blocks i < L/2 push their output; blocks i > L/2 pop
//       (LIFO long skips). Observer taps carry site kTransformer and the block index; under CFG
//       set cond_batch_index = 1 to see only the conditional row.
//     observe(x, t, cond, observer, last_block): the blocks up to last_block only, for the taps
//     set_context_cache(entries): reuse each block's cross-attention keys and values of a condition
//       equal to one seen before (inference only; exact, since they are the same products)
//
// The modules do not disable autograd: wrap inference in torch::NoGradGuard.
#pragma once

#include <torch/torch.h>

#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/attention.h"
#include "model/config.h"
#include "model/layers.h"

namespace vecset::model {

// Named intermediate tensors of one forward ("temb", "block3.out", ...), for parity checks.
using TensorTrace = std::map<std::string, torch::Tensor>;

// Keys and values [B, H, M, d] of a cross-attention (AttentionImpl::project_kv).
using KeyValue = std::pair<torch::Tensor, torch::Tensor>;

struct DiTBlockOptions {
  int64_t dim = 0;
  int64_t heads = 1;
  bool self_attention = true;
  bool cross_attention = true;
  int64_t cross_attention_dim = 0;  // context width (0: dim)
  bool norm_cross = false;          // LayerNorm on the context (VAE cross blocks)
  bool qk_norm = false;             // RMS QK-norm (DiT)
  bool skip = false;                // long-skip input (skip_linear, skip_norm)
  bool zero_rows = false;           // attn2 leaves out batch rows of all-zero values (the DiT)
};

class DiTBlockImpl : public torch::nn::Module {
 public:
  DiTBlockImpl(const DiTBlockOptions& opts, const torch::TensorOptions& options = {});
  torch::Tensor forward(torch::Tensor x, const torch::Tensor& context = {},
                        const torch::Tensor& skip = {}, const TapPoint& tap = {});
  // Cross-attention against keys/values from attn2->project_kv (the VAE decoder's cached context,
  // the DiT's cached condition), optionally over each head's best keys (KeySelection).
  torch::Tensor forward_kv(torch::Tensor x, const KeyValue& kv, const torch::Tensor& skip = {},
                           const TapPoint& tap = {}, const KeySelection& select = {});
  const DiTBlockOptions& options() const { return opts_; }
  void set_zero_rows(bool on) { opts_.zero_rows = on; }
  int64_t zero_rows_left_out() const { return zero_rows_left_out_; }

  FP32LayerNorm norm1{nullptr};      // [W]
  Attention attn1{nullptr};          // self
  FP32LayerNorm norm2{nullptr};      // [W]
  Attention attn2{nullptr};          // cross
  FP32LayerNorm norm3{nullptr};      // [W]
  FeedForward ff{nullptr};           // 4W inner
  FP32LayerNorm skip_norm{nullptr};  // [W]
  Linear skip_linear{nullptr};       // [W, 2W]

 private:
  // attn2 over the rows whose values are not all zero; the others get to_out.0's bias.
  torch::Tensor cross(const torch::Tensor& x, const KeyValue& kv, const TapPoint& tap,
                      const KeySelection& select);
  DiTBlockOptions opts_;
  int64_t zero_rows_left_out_ = 0;
};
TORCH_MODULE(DiTBlock);

class TripoSGDiTImpl : public torch::nn::Module {
 public:
  explicit TripoSGDiTImpl(const TripoSGDiTConfig& config, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& cond,
                        AttentionObserver* observer = nullptr, TensorTrace* trace = nullptr);
  // A forward for the observer's taps alone: stops after block `last_block` (all blocks when
  // negative), whose output nobody reads; the taps see what forward() would show them.
  void observe(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& cond,
               AttentionObserver* observer, int64_t last_block);
  const TripoSGDiTConfig& config() const { return config_; }

  // The condition is the same over a sampling loop, so each forward would project it again into
  // every block's cross-attention keys and values (4 M D W FLOP per block and batch row, 0.7% of a
  // released-size forward with DINOv2's 257 tokens). With entries > 0 the last `entries`
  // conditions' keys and values are kept (each 2 x L x B x M x W values: 177 MB for a CFG batch at
  // the released size in fp32) and reused for a condition equal to one of them (same shape, dtype
  // and values) while the weights are unchanged (their version counters); only where autograd is
  // off. Off (0) by default; the pipeline turns it on for inference.
  void set_context_cache(int entries);
  // Leaving out the cross-attention of batch rows with an all-zero condition in bf16 / fp16 (on by
  // default; fp32 always attends every row: DiTBlockImpl::cross). Off: every row is attended.
  void set_zero_row_shortcut(bool on) {
    for (auto& b : blocks) b->set_zero_rows(on);
  }
  // Rows left out so far, over all blocks.
  int64_t zero_rows_left_out() const {
    int64_t n = 0;
    for (const auto& b : blocks) n += b->zero_rows_left_out();
    return n;
  }
  int64_t context_cache_hits() const { return context_hits_; }
  int64_t context_cache_misses() const { return context_misses_; }

  // time_embed is the parameter-free sinusoid (timestep_sinusoid).
  TimestepEmbedding time_proj{nullptr};  // linear_1 [4W, W], linear_2 [W, 4W]
  Linear proj_in{nullptr};               // [W, C]
  std::vector<DiTBlock> blocks;          // "blocks.{i}"
  LayerNorm norm_out{nullptr};           // [W]
  Linear proj_out{nullptr};              // [C, W]

 private:
  torch::Tensor run(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& cond,
                    AttentionObserver* observer, TensorTrace* trace, int64_t last_block);
  // The cached keys and values for `cond`, computing them on a miss; null when the cache is off.
  const std::vector<KeyValue>* context_kv(const torch::Tensor& cond);
  int64_t kv_weights_version() const;

  struct ContextEntry {
    torch::Tensor cond;  // a private copy of the condition
    int64_t weights_version = 0;
    std::vector<KeyValue> kv;  // per block
  };
  TripoSGDiTConfig config_;
  std::vector<ContextEntry> context_cache_;  // most recently used last
  int context_entries_ = 0;
  int64_t context_hits_ = 0, context_misses_ = 0;
};
TORCH_MODULE(TripoSGDiT);

}  // namespace vecset::model
