#include "model/layers.h"

#include <cmath>

#include "core/error.h"

namespace vecset::model {

torch::Tensor make_param(const std::vector<int64_t>& shape, const torch::TensorOptions& options,
                         Init init, int64_t fan_in) {
  torch::NoGradGuard no_grad;
  torch::Tensor t = torch::empty(shape, options);
  if (t.is_meta()) return t;
  switch (init) {
    case Init::kZeros:
      t.zero_();
      break;
    case Init::kOnes:
      t.fill_(1.0);
      break;
    case Init::kUniformFanIn: {
      VECSET_CHECK(fan_in > 0, ErrorCode::kUsage, "make_param: fan_in must be positive");
      const double bound = 1.0 / std::sqrt(static_cast<double>(fan_in));
      t.uniform_(-bound, bound);
      break;
    }
  }
  return t;
}

std::shared_ptr<torch::nn::Module> make_container() {
  return std::make_shared<torch::nn::Module>();
}

LinearImpl::LinearImpl(int64_t in_features, int64_t out_features, bool bias,
                       const torch::TensorOptions& options)
    : in_(in_features), out_(out_features) {
  weight = register_parameter(
      "weight", make_param({out_features, in_features}, options, Init::kUniformFanIn, in_features));
  if (bias)
    this->bias = register_parameter(
        "bias", make_param({out_features}, options, Init::kUniformFanIn, in_features));
}

torch::Tensor LinearImpl::forward(const torch::Tensor& x) {
  return torch::linear(x, weight, bias);
}

LayerNormImpl::LayerNormImpl(int64_t dim, double eps, const torch::TensorOptions& options)
    : dim_(dim), eps_(eps) {
  weight = register_parameter("weight", make_param({dim}, options, Init::kOnes));
  bias = register_parameter("bias", make_param({dim}, options, Init::kZeros));
}

torch::Tensor LayerNormImpl::forward(const torch::Tensor& x) {
  return torch::layer_norm(x, {dim_}, weight, bias, eps_);
}

FP32LayerNormImpl::FP32LayerNormImpl(int64_t dim, double eps, const torch::TensorOptions& options)
    : dim_(dim), eps_(eps) {
  weight = register_parameter("weight", make_param({dim}, options, Init::kOnes));
  bias = register_parameter("bias", make_param({dim}, options, Init::kZeros));
}

torch::Tensor FP32LayerNormImpl::forward(const torch::Tensor& x) {
  return torch::layer_norm(x.to(torch::kFloat32), {dim_}, weight.to(torch::kFloat32),
                           bias.to(torch::kFloat32), eps_)
      .to(x.scalar_type());
}

RMSNormImpl::RMSNormImpl(int64_t dim, double eps, const torch::TensorOptions& options) : eps_(eps) {
  weight = register_parameter("weight", make_param({dim}, options, Init::kOnes));
}

torch::Tensor RMSNormImpl::forward(const torch::Tensor& x) {
  // As diffusers RMSNorm: variance in fp32; the product follows type promotion; cast to the weight
  // dtype only when that is half precision.
  auto variance = x.to(torch::kFloat32).pow(2).mean(-1, /*keepdim=*/true);
  auto h = x * torch::rsqrt(variance + eps_);
  const auto wt = weight.scalar_type();
  if (wt == torch::kFloat16 || wt == torch::kBFloat16) h = h.to(wt);
  return h * weight;
}

GELUProjImpl::GELUProjImpl(int64_t dim_in, int64_t dim_out, const torch::TensorOptions& options) {
  proj = register_module("proj", Linear(dim_in, dim_out, true, options));
}

torch::Tensor GELUProjImpl::forward(const torch::Tensor& x) {
  return torch::gelu(proj(x));
}

FeedForwardImpl::FeedForwardImpl(int64_t dim, int64_t mult, const torch::TensorOptions& options) {
  auto net = register_module("net", make_container());
  act = GELUProj(dim, mult * dim, options);
  out = Linear(mult * dim, dim, true, options);
  net->register_module("0", act);
  // net.1 is Dropout(p=0): no weights.
  net->register_module("2", out);
}

torch::Tensor FeedForwardImpl::forward(const torch::Tensor& x) {
  return out(act(x));
}

FourierEmbedder::FourierEmbedder(int64_t num_freqs, bool include_pi, int64_t input_dim,
                                 bool include_input)
    : num_freqs_(num_freqs),
      input_dim_(input_dim),
      include_pi_(include_pi),
      include_input_(include_input) {
  VECSET_CHECK(num_freqs >= 0 && input_dim > 0, ErrorCode::kUsage,
               "FourierEmbedder: bad num_freqs ", num_freqs, " or input_dim ", input_dim);
}

int64_t FourierEmbedder::out_dim() const {
  return input_dim_ * (2 * num_freqs_ + (include_input_ ? 1 : 0));
}

torch::Tensor FourierEmbedder::frequencies() const {
  auto f = torch::pow(2.0, torch::arange(num_freqs_, torch::kFloat32));
  if (include_pi_) f = f * M_PI;
  return f;
}

torch::Tensor FourierEmbedder::forward(const torch::Tensor& x) const {
  VECSET_CHECK(x.dim() >= 1 && x.size(-1) == input_dim_, ErrorCode::kShape,
               "FourierEmbedder: expected [..., ", input_dim_, "], got ", x.sizes());
  const auto xf = x.to(torch::kFloat32);
  if (num_freqs_ == 0) return xf;
  auto f = frequencies().to(x.device());  // [F]
  auto shape = x.sizes().vec();
  shape.back() = input_dim_ * num_freqs_;
  auto e = (xf.unsqueeze(-1) * f).reshape(shape);  // [..., D*F], index c*F + j
  if (include_input_) return torch::cat({xf, e.sin(), e.cos()}, -1);
  return torch::cat({e.sin(), e.cos()}, -1);
}

torch::Tensor timestep_sinusoid(const torch::Tensor& t, int64_t dim, double max_period) {
  VECSET_CHECK(t.dim() == 1, ErrorCode::kShape, "timestep_sinusoid: expected t [B], got ",
               t.sizes());
  const int64_t half = dim / 2;
  auto opts = torch::TensorOptions().dtype(torch::kFloat32).device(t.device());
  auto exponent = torch::arange(half, opts) * (-std::log(max_period));
  exponent = exponent / static_cast<double>(half);
  auto freqs = torch::exp(exponent);                                    // [half]
  auto args = t.to(torch::kFloat32).unsqueeze(1) * freqs.unsqueeze(0);  // [B, half]
  auto emb = torch::cat({torch::sin(args), torch::cos(args)}, -1);
  if (dim % 2 == 1) emb = torch::constant_pad_nd(emb, {0, 1});
  return emb;
}

TimestepEmbeddingImpl::TimestepEmbeddingImpl(int64_t in_channels, int64_t time_embed_dim,
                                             int64_t out_dim, const torch::TensorOptions& options) {
  linear_1 = register_module("linear_1", Linear(in_channels, time_embed_dim, true, options));
  linear_2 = register_module("linear_2", Linear(time_embed_dim, out_dim, true, options));
}

torch::Tensor TimestepEmbeddingImpl::forward(const torch::Tensor& x) {
  return linear_2(torch::gelu(linear_1(x)));
}

}  // namespace vecset::model
