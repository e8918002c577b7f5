// The TripoSG shape VAE (TripoSGVAEModel): surface points -> latent set -> signed field.
//
// Notation: B batch, Np surface points, T latent tokens, C latent channels, We/Wd encoder/decoder
// width, Q query points.
//
//   TripoSGVAEConfig               vae/config.json
//   TripoSGVAE(config)             keys encoder.*, decoder.*, quant, post_quant (state_dict order)
//     embed(xyz [..., 3])          Fourier features [..., 3 (2F + 1)]
//     select_queries(surface, T, seed)   [B, T] indices into Np: a seeded random subset of 4T
//                                  candidates (without replacement when Np >= 4T), then FPS on
//                                  their xyz starting at the first candidate (per batch item)
//     encode(surface [B, Np, 6], query_idx [B, T], ...) -> Posterior (mean/logvar/std [B, T, C])
//     prepare(latent [B, T, C])    -> DecoderCache: post_quant and the decoder's self-attention
//                                  stack, computed once per latent, plus the keys/values of the
//                                  final cross block
//     query(cache, points [B, Q, 3], chunk)  -> [B, Q, 1], NEGATED proj_out: positive inside
//     decode(latent, points, chunk)          prepare + query
//     query_adaptive(cache, points, AdaptiveKv)  query with FlashVDM's adaptive KV selection: the
//                                  points grouped by sub-volume, each group attending over each
//                                  head's best share of the tokens (an approximation; off when
//                                  keep is 0 or 1)
//   Posterior::sample(seed) / sample_with(eps) / mode()   logvar clamped to [-30, 20]
//
// Observer taps carry site kVaeEncoder / kVaeDecoder and the index in that module's `blocks`
// (the decoder's cross block is blocks.{num_layers_decoder}). The modules do not disable
// autograd: wrap inference in torch::NoGradGuard.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/attention.h"
#include "model/config.h"
#include "model/dit.h"
#include "model/layers.h"

namespace vecset::model {

struct Posterior {
  torch::Tensor mean;    // [B, T, C]
  torch::Tensor logvar;  // [B, T, C], clamped to [-30, 20]
  torch::Tensor std;     // [B, T, C] = exp(logvar / 2)

  static Posterior from_moments(const torch::Tensor& moments);  // [B, T, 2C] = [mean | logvar]
  torch::Tensor mode() const { return mean; }
  torch::Tensor sample_with(const torch::Tensor& eps) const { return mean + std * eps; }
  // eps ~ N(0, 1) drawn on the CPU from a generator seeded with `seed`, then moved to the device.
  torch::Tensor sample(uint64_t seed) const;
};

class TripoSGEncoderImpl : public torch::nn::Module {
 public:
  TripoSGEncoderImpl(const TripoSGVAEConfig& c, int64_t in_features,
                     const torch::TensorOptions& options = {});
  // x_q [B, T, F], x_kv [B, Np, F] -> [B, T, We] (after norm_out)
  torch::Tensor forward(const torch::Tensor& x_q, const torch::Tensor& x_kv,
                        AttentionObserver* observer = nullptr, TensorTrace* trace = nullptr);
  Linear proj_in{nullptr};       // [We, F], shared by queries and keys/values
  std::vector<DiTBlock> blocks;  // blocks.0 cross (norm_cross), blocks.1.. self
  LayerNorm norm_out{nullptr};   // [We]
};
TORCH_MODULE(TripoSGEncoder);

class TripoSGDecoderImpl : public torch::nn::Module {
 public:
  TripoSGDecoderImpl(const TripoSGVAEConfig& c, int64_t in_features,
                     const torch::TensorOptions& options = {});
  std::vector<DiTBlock> blocks;  // blocks.0..L-1 self, blocks.L cross (norm_cross)
  Linear proj_query{nullptr};    // [Wd, F]
  LayerNorm norm_out{nullptr};   // [Wd]
  Linear proj_out{nullptr};      // [1, Wd]
};
TORCH_MODULE(TripoSGDecoder);

// The decoder state that depends on the latent only.
struct DecoderCache {
  torch::Tensor kv_cache;  // [B, T, Wd] output of the self-attention stack
  torch::Tensor k, v;      // [B, H, T, d] keys/values of the cross block (after norm_cross)
};

// The decoder's adaptive KV selection (FlashVDM): the points are sorted by sub-volume (a `bins`^3
// split of their bounding box), then cut into groups of at most `group` points; each group's
// cross-attention runs over the ceil(keep T) tokens that its every `probe_stride`-th point scores
// highest, per head (KeySelection).
struct AdaptiveKv {
  double keep = 0;  // share of the T tokens kept, in (0, 1]; 0 or 1: full attention
  int64_t group = 10000;
  int64_t probe_stride = 100;
  int64_t bins = 6;
};

class TripoSGVAEImpl : public torch::nn::Module {
 public:
  explicit TripoSGVAEImpl(const TripoSGVAEConfig& config, const torch::TensorOptions& options = {});
  const TripoSGVAEConfig& config() const { return config_; }
  const FourierEmbedder& embedder() const { return embedder_; }

  torch::Tensor embed(const torch::Tensor& xyz) const { return embedder_.forward(xyz); }
  // [embed(xyz) | normals] for surface [..., 6].
  torch::Tensor point_features(const torch::Tensor& surface) const;

  torch::Tensor select_queries(const torch::Tensor& surface, int64_t num_tokens,
                               uint64_t seed) const;
  // FPS over the xyz of candidates [M] (indices into Np, shared by all items), starting at the
  // first: [B, T] positions into `candidates` (CPU int64). select_queries maps them to Np.
  static torch::Tensor fps_local(const torch::Tensor& surface, const torch::Tensor& candidates,
                                 int64_t num_tokens);

  // surface [B, Np, 6], query_idx [B, T] (int64). Trace: kv_embed, q_embed, query_points,
  // block{i}.out, out, moments.
  Posterior encode(const torch::Tensor& surface, const torch::Tensor& query_idx,
                   AttentionObserver* observer = nullptr, TensorTrace* trace = nullptr);
  // Trace: post_quant, block{i}.out, kv_cache.
  DecoderCache prepare(const torch::Tensor& latent, AttentionObserver* observer = nullptr,
                       TensorTrace* trace = nullptr);
  // Trace: query_embed, cross_block.out, logits (chunks concatenated).
  torch::Tensor query(const DecoderCache& cache, const torch::Tensor& points, int64_t chunk = 50000,
                      AttentionObserver* observer = nullptr, TensorTrace* trace = nullptr);
  // The same as query() with the decoder's adaptive KV selection; `a.keep` 0 or 1 is query().
  torch::Tensor query_adaptive(const DecoderCache& cache, const torch::Tensor& points,
                               const AdaptiveKv& a);
  torch::Tensor decode(const torch::Tensor& latent, const torch::Tensor& points,
                       int64_t chunk = 50000, AttentionObserver* observer = nullptr);

  TripoSGEncoder encoder{nullptr};
  TripoSGDecoder decoder{nullptr};
  Linear quant{nullptr};       // [2C, We]
  Linear post_quant{nullptr};  // [Wd, C]

 private:
  // The negated field at query points [B, q, 3] from the cross block's keys and values: the one
  // path of query() and query_adaptive(); `embedded` / `crossed` receive the Fourier features and
  // the cross block's output when given.
  torch::Tensor field_of(const torch::Tensor& points, const KeyValue& kv, const TapPoint& tap,
                         const KeySelection& select, torch::Tensor* embedded = nullptr,
                         torch::Tensor* crossed = nullptr);
  TripoSGVAEConfig config_;
  FourierEmbedder embedder_;  // `embedder`: non-persistent frequencies, not in the checkpoint
};
TORCH_MODULE(TripoSGVAE);

}  // namespace vecset::model
