#include "train/ema.h"

#include <algorithm>

#include "core/error.h"
#include "io/state_dict.h"

namespace vecset::train {

ParameterEma::ParameterEma(NamedTensors shadow, double decay)
    : shadow_(std::move(shadow)), decay_(decay) {
  VECSET_CHECK(decay > 0 && decay < 1, ErrorCode::kUsage, "ema: decay must be in (0, 1), got ",
               decay);
}

double ParameterEma::decay_at(int64_t step) const {
  return std::min(decay_, (1.0 + double(step)) / (10.0 + double(step)));
}

void ParameterEma::update(const NamedTensors& params, int64_t step) {
  VECSET_CHECK(params.size() == shadow_.size(), ErrorCode::kUsage, "ema: ", params.size(),
               " parameters for ", shadow_.size(), " shadow tensors");
  torch::NoGradGuard no_grad;
  const double d = decay_at(step);
  for (size_t i = 0; i < params.size(); ++i) {
    VECSET_CHECK(params[i].second.sizes() == shadow_[i].second.sizes(), ErrorCode::kShape,
                 "ema: ", params[i].first, " has shape ", params[i].second.sizes(), ", its shadow ",
                 shadow_[i].second.sizes());
    shadow_[i].second.mul_(d).add_(params[i].second.detach(), 1.0 - d);
  }
}

void copy_module_state(const torch::nn::Module& from, torch::nn::Module& to) {
  torch::NoGradGuard no_grad;
  auto src = io::state_dict(from);
  auto dst = io::state_dict(to);
  VECSET_CHECK(src.size() == dst.size(), ErrorCode::kShape, "copy_module_state: ", src.size(),
               " tensors into ", dst.size());
  for (size_t i = 0; i < src.size(); ++i) {
    VECSET_CHECK(src[i].first == dst[i].first && src[i].second.sizes() == dst[i].second.sizes(),
                 ErrorCode::kShape, "copy_module_state: ", src[i].first, " ", src[i].second.sizes(),
                 " vs ", dst[i].first, " ", dst[i].second.sizes());
    dst[i].second.copy_(src[i].second);
  }
}

}  // namespace vecset::train
