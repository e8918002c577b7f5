// An exponential moving average of a set of parameters (the weights vecset-tiny exports).
//
//   ParameterEma ema(shadow_params, decay)  shadow tensors of the same names and shapes, which
//                                           the caller has initialised (usually a copy)
//   ema.update(params, step)                shadow = d shadow + (1 - d) param with the warm-up
//                                           d = min(decay, (1 + step) / (10 + step)), so early
//                                           updates follow the raw weights closely
#pragma once

#include <torch/torch.h>

#include <cstdint>

#include "train/optim.h"

namespace vecset::train {

class ParameterEma {
 public:
  ParameterEma(NamedTensors shadow, double decay);
  double decay_at(int64_t step) const;
  // Names and shapes must match the shadow's, in order.
  void update(const NamedTensors& params, int64_t step);
  const NamedTensors& shadow() const { return shadow_; }

 private:
  NamedTensors shadow_;
  double decay_;
};

// Copies every parameter and buffer of `from` into `to` (same architecture).
void copy_module_state(const torch::nn::Module& from, torch::nn::Module& to);

}  // namespace vecset::train
