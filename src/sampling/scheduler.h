// Rectified-flow scheduler of TripoSG (scheduler/scheduler_config.json).
//
// Schedule for N steps: sigma_i = 1 - i/N (float64, shifted, then float32), i = 0..N-1, with
// sigma_N = 0 appended; model timesteps t_i = 1000 * sigma_i in float32 (1000, 980, ..., 20 for
// N = 50). The model's output v points from noise towards data, so the Euler step is
// x <- x + (sigma_i - sigma_{i+1}) * v (the opposite sign of diffusers' stock flow-match step).
// Forward noising: x_sigma = (1 - sigma) * x0 + sigma * noise.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "sampling/scheduler_config.h"

namespace vecset::sampling {

class RectifiedFlowScheduler {
 public:
  explicit RectifiedFlowScheduler(SchedulerConfig config = {});

  const SchedulerConfig& config() const { return config_; }

  // Builds the N-step schedule (N >= 1). Resets the begin index to 0.
  void set_timesteps(int num_inference_steps);
  int num_inference_steps() const { return num_steps_; }
  // [N] float32 model timesteps and [N+1] float32 sigmas of the full schedule.
  const torch::Tensor& timesteps() const { return timesteps_; }
  const torch::Tensor& sigmas() const { return sigmas_; }
  float timestep(int i) const;
  float sigma(int i) const;  // i in [0, N]

  // Image-to-image (SDEdit) entry as in VecSet-Edit: t_start = int(max(N - min(N*s, N), 0)) with
  // the product kept in double precision and truncated only at the end. The remaining schedule is
  // timesteps()[t_start:], which is empty for strength 0.
  static int img2img_start(int num_inference_steps, double strength);
  void set_begin_index(int index);
  int begin_index() const { return begin_index_; }
  // The timesteps from the begin index on ([N - begin] float32).
  torch::Tensor active_timesteps() const;

  // One Euler step at schedule index i (0 <= i < N): sample + (sigma_i - sigma_{i+1}) * v, computed
  // in float32 and returned in the dtype of model_output.
  torch::Tensor step(const torch::Tensor& model_output, int i, const torch::Tensor& sample) const;

  // Forward noising at model timestep(s) t (scalar or [B], on the 0..num_train_timesteps scale):
  // x_t = (1 - s) * x0 + s * noise with s = t / num_train_timesteps, in float32.
  torch::Tensor scale_noise(const torch::Tensor& x0, const torch::Tensor& t,
                            const torch::Tensor& noise) const;
  torch::Tensor scale_noise(const torch::Tensor& x0, float t, const torch::Tensor& noise) const;

 private:
  SchedulerConfig config_;
  int num_steps_ = 0;
  int begin_index_ = 0;
  torch::Tensor timesteps_;
  torch::Tensor sigmas_;
  std::vector<float> sigma_values_;
  std::vector<float> timestep_values_;
};

}  // namespace vecset::sampling
