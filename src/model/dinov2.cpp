#include "model/dinov2.h"

#include <cmath>

#include "core/error.h"
#include "core/fs.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/attention.h"

namespace vecset::model {

// ---------------------------------------------------------------------------------------------
// Position embeddings.

torch::Tensor interpolate_pos_encoding(const torch::Tensor& table, int64_t gh, int64_t gw,
                                       PosInterpolation mode) {
  VECSET_CHECK(table.dim() == 3 && table.size(0) == 1, ErrorCode::kShape,
               "dinov2: position table must be [1, 1 + n*n, D], got ", table.sizes());
  const int64_t num_positions = table.size(1) - 1;
  const int64_t n = static_cast<int64_t>(std::llround(std::sqrt(double(num_positions))));
  VECSET_CHECK(n * n == num_positions, ErrorCode::kShape, "dinov2: position table has ",
               num_positions, " patch entries, not a square");
  if (gh == n && gw == n) return table;
  const int64_t dim = table.size(2);
  auto cls = table.slice(1, 0, 1);
  auto grid = table.slice(1, 1).reshape({1, n, n, dim}).permute({0, 3, 1, 2}).to(torch::kFloat32);
  torch::Tensor out;
  if (mode == PosInterpolation::kLegacyScaleFactor) {
    // interpolate(scale_factor=((gh + 0.1) / n, (gw + 0.1) / n)): output floor(n * s) = g, and the
    // kernel maps coordinates with the given scale (src = (dst + 0.5) / s - 0.5).
    const double sh = (double(gh) + 0.1) / double(n);
    const double sw = (double(gw) + 0.1) / double(n);
    const int64_t oh = static_cast<int64_t>(std::floor(double(n) * sh));
    const int64_t ow = static_cast<int64_t>(std::floor(double(n) * sw));
    VECSET_CHECK(oh == gh && ow == gw, ErrorCode::kShape, "dinov2: legacy interpolation gives ", oh,
                 "x", ow, " instead of ", gh, "x", gw);
    out = at::upsample_bicubic2d(grid, {gh, gw}, /*align_corners=*/false, sh, sw);
  } else {
    out = at::upsample_bicubic2d(grid, {gh, gw}, /*align_corners=*/false);
  }
  out = out.to(table.scalar_type()).permute({0, 2, 3, 1}).reshape({1, gh * gw, dim});
  return torch::cat({cls, out}, 1);
}

// ---------------------------------------------------------------------------------------------
// Modules.

Dinov2EmbeddingsImpl::Dinov2EmbeddingsImpl(const Dinov2Config& c,
                                           const torch::TensorOptions& options)
    : patch_(c.patch_size) {
  const int64_t D = c.hidden_size, n = c.grid(), p = c.patch_size;
  cls_token =
      register_parameter("cls_token", make_param({1, 1, D}, options, Init::kUniformFanIn, D));
  mask_token = register_parameter("mask_token", make_param({1, D}, options, Init::kZeros));
  position_embeddings = register_parameter(
      "position_embeddings", make_param({1, 1 + n * n, D}, options, Init::kUniformFanIn, D));
  auto projection = make_container();
  const int64_t fan_in = c.num_channels * p * p;
  proj_weight = projection->register_parameter(
      "weight", make_param({D, c.num_channels, p, p}, options, Init::kUniformFanIn, fan_in));
  proj_bias =
      projection->register_parameter("bias", make_param({D}, options, Init::kUniformFanIn, fan_in));
  patch_embeddings = make_container();
  patch_embeddings->register_module("projection", projection);
  register_module("patch_embeddings", patch_embeddings);
}

torch::Tensor Dinov2EmbeddingsImpl::forward(const torch::Tensor& pixel_values,
                                            PosInterpolation mode) {
  VECSET_CHECK(pixel_values.dim() == 4 && pixel_values.size(1) == proj_weight.size(1),
               ErrorCode::kShape, "dinov2: pixel_values must be [B, ", proj_weight.size(1),
               ", H, W], got ", pixel_values.sizes());
  const int64_t H = pixel_values.size(2), W = pixel_values.size(3);
  VECSET_CHECK(H % patch_ == 0 && W % patch_ == 0 && H > 0 && W > 0, ErrorCode::kShape,
               "dinov2: image size ", H, "x", W, " is not a multiple of patch size ", patch_);
  const int64_t B = pixel_values.size(0), gh = H / patch_, gw = W / patch_;
  auto x = torch::conv2d(pixel_values.to(proj_weight.scalar_type()), proj_weight, proj_bias,
                         {patch_, patch_});                     // [B, D, gh, gw]
  x = x.flatten(2).transpose(1, 2);                             // [B, gh*gw, D], raster order
  x = torch::cat({cls_token.expand({B, 1, x.size(2)}), x}, 1);  // [B, 1 + T, D]
  return x + interpolate_pos_encoding(position_embeddings, gh, gw, mode);
}

Dinov2LayerImpl::Dinov2LayerImpl(const Dinov2Config& c, const torch::TensorOptions& options)
    : heads_(c.num_attention_heads) {
  const int64_t D = c.hidden_size, F = c.mlp_dim();
  norm1 = register_module("norm1", LayerNorm(D, c.layer_norm_eps, options));
  auto attention = make_container();
  auto self = make_container();
  query = self->register_module("query", Linear(D, D, c.qkv_bias, options));
  key = self->register_module("key", Linear(D, D, c.qkv_bias, options));
  value = self->register_module("value", Linear(D, D, c.qkv_bias, options));
  auto output = make_container();
  dense = output->register_module("dense", Linear(D, D, true, options));
  attention->register_module("attention", self);
  attention->register_module("output", output);
  register_module("attention", attention);
  auto scale1 = make_container();
  ls1 = scale1->register_parameter("lambda1", make_param({D}, options, Init::kOnes));
  register_module("layer_scale1", scale1);
  norm2 = register_module("norm2", LayerNorm(D, c.layer_norm_eps, options));
  auto mlp = make_container();
  fc1 = mlp->register_module("fc1", Linear(D, F, true, options));
  fc2 = mlp->register_module("fc2", Linear(F, D, true, options));
  register_module("mlp", mlp);
  auto scale2 = make_container();
  ls2 = scale2->register_parameter("lambda1", make_param({D}, options, Init::kOnes));
  register_module("layer_scale2", scale2);
  if (!ls1.is_meta() && c.layerscale_value != 1.0) {
    torch::NoGradGuard no_grad;
    ls1.fill_(c.layerscale_value);
    ls2.fill_(c.layerscale_value);
  }
}

torch::Tensor Dinov2LayerImpl::forward(const torch::Tensor& x) {
  const int64_t B = x.size(0), L = x.size(1), D = x.size(2), hd = D / heads_;
  auto h = norm1(x);
  auto split = [&](const torch::Tensor& t) {  // [B, L, D] -> [B, H, L, hd]
    return t.view({B, L, heads_, hd}).transpose(1, 2);
  };
  auto o = scaled_dot_product(split(query(h)), split(key(h)), split(value(h)),
                              1.0 / std::sqrt(static_cast<double>(hd)));  // [B, H, L, hd]
  o = dense(o.transpose(1, 2).reshape({B, L, D}));
  auto y = x + o * ls1;
  auto m = fc2(torch::gelu(fc1(norm2(y))));
  return y + m * ls2;
}

Dinov2ModelImpl::Dinov2ModelImpl(const Dinov2Config& c, const torch::TensorOptions& options)
    : config_(c) {
  embeddings = register_module("embeddings", Dinov2Embeddings(c, options));
  auto encoder = make_container();
  auto layer_list = make_container();
  for (int64_t i = 0; i < c.num_hidden_layers; ++i) {
    layers.push_back(layer_list->register_module(std::to_string(i), Dinov2Layer(c, options)));
  }
  encoder->register_module("layer", layer_list);
  register_module("encoder", encoder);
  layernorm = register_module("layernorm", LayerNorm(c.hidden_size, c.layer_norm_eps, options));
}

torch::Tensor Dinov2ModelImpl::forward(const torch::Tensor& pixel_values) {
  auto x = embeddings->forward(pixel_values, pos_interpolation);
  for (auto& layer : layers) x = layer->forward(x);
  return layernorm(x);
}

Dinov2Model load_dinov2(const std::string& dir, const torch::TensorOptions& options) {
  const std::string config_path = fs::join(dir, "config.json");
  const std::string weights_path = fs::join(dir, "model.safetensors");
  fs::require_file(config_path, "DINOv2 config");
  fs::require_file(weights_path, "DINOv2 weights");
  Dinov2Model m(Dinov2Config::load(config_path), options);
  io::SafeTensors weights(weights_path);
  io::load_state_dict_strict(*m, weights);
  m->eval();
  return m;
}

}  // namespace vecset::model
