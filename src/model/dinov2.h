// DINOv2 image encoder in the Hugging Face `Dinov2Model` layout (image_encoder_dinov2/), the
// image condition of TripoSG: last_hidden_state after the final LayerNorm, CLS included,
// [B, 1 + gh*gw, hidden] (257 tokens at 224 px with patch 14).
//
//   embeddings.cls_token                    [1, 1, D]
//   embeddings.mask_token                   [1, D]       (unused at inference)
//   embeddings.position_embeddings          [1, 1 + n*n, D] (n = image_size / patch_size = 37)
//   embeddings.patch_embeddings.projection  Conv2d weight [D, 3, p, p], bias [D], stride p
//   encoder.layer.{i}.norm1                 LayerNorm [D] (eps layer_norm_eps)
//   encoder.layer.{i}.attention.attention.{query,key,value}  [D, D] (+ bias when qkv_bias)
//   encoder.layer.{i}.attention.output.dense                 [D, D] + bias
//   encoder.layer.{i}.layer_scale1.lambda1  [D]
//   encoder.layer.{i}.norm2                 LayerNorm [D]
//   encoder.layer.{i}.mlp.fc1               [mlp_ratio*D, D] + bias   (exact GELU)
//   encoder.layer.{i}.mlp.fc2               [D, mlp_ratio*D] + bias
//   encoder.layer.{i}.layer_scale2.lambda1  [D]
//   layernorm                               LayerNorm [D]
//
// Layer: x += ls1 * attn(norm1 x); x += ls2 * mlp(norm2 x); standard contiguous head split.
// The position table is bicubically resampled (align_corners=False) to the patch grid unless the
// grid matches it; both transformers variants are offered (PosInterpolation).
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "model/config.h"
#include "model/layers.h"

namespace vecset::model {

enum class PosInterpolation {
  // transformers before ~4.47: interpolate(scale_factor = (g + 0.1) / n), bicubic,
  // align_corners=False; PyTorch then samples with step n / (g + 0.1).
  kLegacyScaleFactor,
  // current transformers: interpolate(size = (gh, gw)), bicubic, align_corners=False.
  kSize,
};

// The patch-grid position embeddings [1, 1 + gh*gw, D] for a table [1, 1 + n*n, D]; the table
// itself when gh == gw == n. Computed in float32 and cast back to the table's dtype.
torch::Tensor interpolate_pos_encoding(const torch::Tensor& table, int64_t gh, int64_t gw,
                                       PosInterpolation mode);

class Dinov2EmbeddingsImpl : public torch::nn::Module {
 public:
  Dinov2EmbeddingsImpl(const Dinov2Config& config, const torch::TensorOptions& options = {});
  // pixel_values [B, 3, H, W] -> [B, 1 + (H/p)(W/p), D]
  torch::Tensor forward(const torch::Tensor& pixel_values, PosInterpolation mode);

  torch::Tensor cls_token;                              // [1, 1, D]
  torch::Tensor mask_token;                             // [1, D]
  torch::Tensor position_embeddings;                    // [1, 1 + n*n, D]
  std::shared_ptr<torch::nn::Module> patch_embeddings;  // holds "projection"
  torch::Tensor proj_weight;  // patch_embeddings.projection.weight [D, 3, p, p]
  torch::Tensor proj_bias;    // patch_embeddings.projection.bias [D]

 private:
  int64_t patch_;
};
TORCH_MODULE(Dinov2Embeddings);

class Dinov2LayerImpl : public torch::nn::Module {
 public:
  Dinov2LayerImpl(const Dinov2Config& config, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);

  LayerNorm norm1{nullptr};
  Linear query{nullptr}, key{nullptr}, value{nullptr};  // attention.attention.*
  Linear dense{nullptr};                                // attention.output.dense
  torch::Tensor ls1;                                    // layer_scale1.lambda1 [D]
  LayerNorm norm2{nullptr};
  Linear fc1{nullptr}, fc2{nullptr};  // mlp.fc1, mlp.fc2
  torch::Tensor ls2;                  // layer_scale2.lambda1 [D]

 private:
  int64_t heads_;
};
TORCH_MODULE(Dinov2Layer);

class Dinov2ModelImpl : public torch::nn::Module {
 public:
  explicit Dinov2ModelImpl(const Dinov2Config& config, const torch::TensorOptions& options = {});
  // pixel_values [B, 3, H, W] (H, W multiples of patch_size) -> last_hidden_state [B, 1+T, D].
  torch::Tensor forward(const torch::Tensor& pixel_values);

  const Dinov2Config& config() const { return config_; }
  // The transformers-version-dependent position interpolation (default: kLegacyScaleFactor, the
  // behaviour of the transformers release the TripoSG checkpoint was saved with).
  PosInterpolation pos_interpolation = PosInterpolation::kLegacyScaleFactor;

  Dinov2Embeddings embeddings{nullptr};
  std::vector<Dinov2Layer> layers;  // encoder.layer.{i}
  LayerNorm layernorm{nullptr};

 private:
  Dinov2Config config_;
};
TORCH_MODULE(Dinov2Model);

// Builds the encoder from <dir>/config.json on `options`' device and dtype and loads
// <dir>/model.safetensors strictly (every missing, unexpected or mis-shaped key is reported).
Dinov2Model load_dinov2(const std::string& dir, const torch::TensorOptions& options = {});

}  // namespace vecset::model
