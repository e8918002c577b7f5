// The TripoSG diffusion transformer (TripoSGDiTModel) and the block it shares with the VAE.
//
// Notation: B batch, N latent tokens, C latent channels, W width, M condition tokens, D condition
// width, H heads.
//
//   DiTBlock(DiTBlockOptions)  keys norm1, attn1, norm2, attn2, norm3, ff, [skip_norm, skip_linear]
//     forward(x [B, L, W], context, skip, tap): [skip merge: skip_norm(skip_linear([skip | x]))]
//       -> x += attn1(norm1 x) -> x += attn2(norm2 x, context) -> x += ff(norm3 x)
//   TripoSGDiTConfig           transformer/config.json
//   TripoSGDiT(config)         keys time_proj.*, proj_in, blocks.{i}, norm_out, proj_out
//     forward(x [B, N, C], t [B] float on 0..1000, cond [B, M, D], observer*, trace*) -> [B, N, C]
//       the velocity (points from noise to data). The time token is prepended, runs through every
//       block and is dropped after norm_out. Blocks i < L/2 push their output; blocks i > L/2 pop
//       (LIFO long skips). Observer taps carry site kTransformer and the block index; under CFG
//       set cond_batch_index = 1 to see only the conditional row.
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

struct DiTBlockOptions {
  int64_t dim = 0;
  int64_t heads = 1;
  bool self_attention = true;
  bool cross_attention = true;
  int64_t cross_attention_dim = 0;  // context width (0: dim)
  bool norm_cross = false;          // LayerNorm on the context (VAE cross blocks)
  bool qk_norm = false;             // RMS QK-norm (DiT)
  bool skip = false;                // long-skip input (skip_linear, skip_norm)
};

class DiTBlockImpl : public torch::nn::Module {
 public:
  DiTBlockImpl(const DiTBlockOptions& opts, const torch::TensorOptions& options = {});
  torch::Tensor forward(torch::Tensor x, const torch::Tensor& context = {},
                        const torch::Tensor& skip = {}, const TapPoint& tap = {});
  // Cross-attention against keys/values from attn2->project_kv (the VAE decoder's cached context).
  torch::Tensor forward_kv(torch::Tensor x, const std::pair<torch::Tensor, torch::Tensor>& kv,
                           const TapPoint& tap = {});
  const DiTBlockOptions& options() const { return opts_; }

  FP32LayerNorm norm1{nullptr};      // [W]
  Attention attn1{nullptr};          // self
  FP32LayerNorm norm2{nullptr};      // [W]
  Attention attn2{nullptr};          // cross
  FP32LayerNorm norm3{nullptr};      // [W]
  FeedForward ff{nullptr};           // 4W inner
  FP32LayerNorm skip_norm{nullptr};  // [W]
  Linear skip_linear{nullptr};       // [W, 2W]

 private:
  DiTBlockOptions opts_;
};
TORCH_MODULE(DiTBlock);

class TripoSGDiTImpl : public torch::nn::Module {
 public:
  explicit TripoSGDiTImpl(const TripoSGDiTConfig& config, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& cond,
                        AttentionObserver* observer = nullptr, TensorTrace* trace = nullptr);
  const TripoSGDiTConfig& config() const { return config_; }

  // time_embed is the parameter-free sinusoid (timestep_sinusoid).
  TimestepEmbedding time_proj{nullptr};  // linear_1 [4W, W], linear_2 [W, 4W]
  Linear proj_in{nullptr};               // [W, C]
  std::vector<DiTBlock> blocks;          // "blocks.{i}"
  LayerNorm norm_out{nullptr};           // [W]
  Linear proj_out{nullptr};              // [C, W]

 private:
  TripoSGDiTConfig config_;
};
TORCH_MODULE(TripoSGDiT);

}  // namespace vecset::model
