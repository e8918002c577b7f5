// Optimisation pieces of the trainers: AdamW with decoupled weight decay whose state is plain
// named tensors (so a checkpoint is one safetensors file readable by any LibTorch version), the
// learning-rate schedule (linear warm-up, then cosine decay) and global gradient-norm clipping.
//
//   AdamW opt(named_parameters, options)   one (m, v) pair per parameter, zero at step 0
//   opt.step(lr)                           one update with the given learning rate; skips
//                                          parameters without a gradient
//   opt.state()                            {"adam.m.<name>", m}, {"adam.v.<name>", v} pairs
//   opt.load_state(file, step)             strict: every parameter's m and v must be present
//   lr_at(step, schedule)                  warm-up from 0 to lr over `warmup` steps, then either
//                                          cosine down to lr * min_ratio at `total`, or (constant)
//                                          lr until the last `cooldown` updates, which fall
//                                          linearly to lr * min_ratio at `total`
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "io/safetensors.h"

namespace vecset::train {

using NamedTensors = std::vector<std::pair<std::string, torch::Tensor>>;

struct AdamWOptions {
  double beta1 = 0.9;
  double beta2 = 0.999;
  double eps = 1e-8;
  double weight_decay = 0.01;  // applied to matrices only (dim >= 2), not to norms or biases
};

class AdamW {
 public:
  AdamW(NamedTensors params, AdamWOptions options = {});
  void zero_grad();
  void step(double lr);
  int64_t steps() const { return step_; }
  const NamedTensors& params() const { return params_; }

  NamedTensors state() const;
  void load_state(const io::SafeTensors& file, int64_t step);

 private:
  NamedTensors params_;
  std::vector<torch::Tensor> m_, v_;
  std::vector<bool> decay_;
  AdamWOptions options_;
  int64_t step_ = 0;
};

// Scales all gradients so that their joint L2 norm is at most max_norm; returns the norm before.
double clip_grad_norm(const NamedTensors& params, double max_norm);

struct LrSchedule {
  double lr = 1e-3;
  int64_t warmup = 100;
  int64_t total = 1000;
  double min_ratio = 0.05;  // the final lr as a fraction of the peak
  // Constant after warm-up, so that a run extended on resume continues at the same rate (a
  // cosine would be re-stretched); only the final `cooldown` updates decay.
  bool constant = false;
  int64_t cooldown = 0;
};

// The learning rate of update number `step` (0-based).
double lr_at(int64_t step, const LrSchedule& schedule);

// Named parameters of several modules, each name prefixed ("transformer." ...).
NamedTensors named_parameters(const torch::nn::Module& module, const std::string& prefix = "");

}  // namespace vecset::train
