// Building blocks of the TripoSG modules, each registering its parameters under the checkpoint's
// key names (shapes in comments, [out, in] for weights).
//
//   make_param(shape, options, init, fan_in)  the one parameter factory: device and dtype from the
//                                             construction options; no values are written on the
//                                             meta device (full-size models cost no memory there)
//   Linear(in, out, bias)       weight [out, in], bias [out]; y = x W^T + b
//   LayerNorm(dim, eps)         weight, bias [dim]; in the working dtype (eps 1e-5)
//   FP32LayerNorm(dim, eps)     the same, computed in float32 and cast back
//   RMSNorm(dim, eps)           weight [dim]; x * rsqrt(mean(x^2) + eps) * w, statistics in fp32
//   FeedForward(dim, mult)      ff.net.0.proj (dim -> mult*dim), exact GELU, ff.net.2
//   FourierEmbedder(F, pi)      [x, sin(x_c f_j), cos(x_c f_j)], f_j = 2^j (x pi),
//   coordinate-major;
//                               no parameters (the frequencies are not a checkpoint buffer)
//   timestep_sinusoid(t, dim)   [sin(t f_j), cos(t f_j)], f_j = exp(-ln(1e4) j / (dim/2)), fp32
//   TimestepEmbedding(in, hid, out)  linear_1, exact GELU, linear_2
//
// Modules take `const torch::TensorOptions&` at construction (default: CPU float32). Values are
// initialised from the global LibTorch generator (torch::manual_seed) so that untrained models are
// reproducible; loaders overwrite them.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <memory>
#include <vector>

namespace vecset::model {

enum class Init {
  kZeros,
  kOnes,
  kUniformFanIn,  // U(-1/sqrt(fan_in), 1/sqrt(fan_in)), PyTorch's Linear default scale
};

torch::Tensor make_param(const std::vector<int64_t>& shape, const torch::TensorOptions& options,
                         Init init, int64_t fan_in = 0);

// A parameterless container so that keys such as "to_out.0.weight" or "ff.net.2.bias" come out
// with the checkpoint's numbering (gaps stand for Dropout/activation modules without weights).
std::shared_ptr<torch::nn::Module> make_container();

class LinearImpl : public torch::nn::Module {
 public:
  LinearImpl(int64_t in_features, int64_t out_features, bool bias = true,
             const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);
  int64_t in_features() const { return in_; }
  int64_t out_features() const { return out_; }

  torch::Tensor weight;  // [out, in]
  torch::Tensor bias;    // [out] or undefined

 private:
  int64_t in_, out_;
};
TORCH_MODULE(Linear);

class LayerNormImpl : public torch::nn::Module {
 public:
  explicit LayerNormImpl(int64_t dim, double eps = 1e-5, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);

  torch::Tensor weight;  // [dim]
  torch::Tensor bias;    // [dim]

 private:
  int64_t dim_;
  double eps_;
};
TORCH_MODULE(LayerNorm);

class FP32LayerNormImpl : public torch::nn::Module {
 public:
  explicit FP32LayerNormImpl(int64_t dim, double eps = 1e-5,
                             const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);

  torch::Tensor weight;  // [dim]
  torch::Tensor bias;    // [dim]

 private:
  int64_t dim_;
  double eps_;
};
TORCH_MODULE(FP32LayerNorm);

class RMSNormImpl : public torch::nn::Module {
 public:
  explicit RMSNormImpl(int64_t dim, double eps = 1e-6, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);

  torch::Tensor weight;  // [dim]

 private:
  double eps_;
};
TORCH_MODULE(RMSNorm);

// diffusers GELU(dim, dim_out) with approximate="none": `proj` then erf GELU.
class GELUProjImpl : public torch::nn::Module {
 public:
  GELUProjImpl(int64_t dim_in, int64_t dim_out, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);
  Linear proj{nullptr};  // weight [dim_out, dim_in], bias [dim_out]
};
TORCH_MODULE(GELUProj);

class FeedForwardImpl : public torch::nn::Module {
 public:
  FeedForwardImpl(int64_t dim, int64_t mult = 4, const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);
  GELUProj act{nullptr};  // net.0: proj [mult*dim, dim]
  Linear out{nullptr};    // net.2: [dim, mult*dim]  (net.1 is Dropout(0), no weights)
};
TORCH_MODULE(FeedForward);

// Point embedding of the VAE. `forward` works on [..., input_dim] in the input's dtype.
class FourierEmbedder {
 public:
  FourierEmbedder(int64_t num_freqs = 8, bool include_pi = false, int64_t input_dim = 3,
                  bool include_input = true);
  int64_t out_dim() const;
  // [..., D] -> [..., out_dim], computed and returned in float32 whatever x's dtype: the phases
  // 2^7 x of the top octave need more than bf16's 8 bits (in bf16 they are off by up to 0.5 rad).
  torch::Tensor forward(const torch::Tensor& x) const;
  torch::Tensor frequencies() const;  // [F] float32

 private:
  int64_t num_freqs_, input_dim_;
  bool include_pi_, include_input_;
};

// diffusers Timesteps(dim, flip_sin_to_cos=false, downscale_freq_shift=0): t [B] -> [B, dim] fp32.
torch::Tensor timestep_sinusoid(const torch::Tensor& t, int64_t dim, double max_period = 10000.0);

class TimestepEmbeddingImpl : public torch::nn::Module {
 public:
  TimestepEmbeddingImpl(int64_t in_channels, int64_t time_embed_dim, int64_t out_dim,
                        const torch::TensorOptions& options = {});
  torch::Tensor forward(const torch::Tensor& x);
  Linear linear_1{nullptr};  // [time_embed_dim, in_channels]
  Linear linear_2{nullptr};  // [out_dim, time_embed_dim]
};
TORCH_MODULE(TimestepEmbedding);

}  // namespace vecset::model
