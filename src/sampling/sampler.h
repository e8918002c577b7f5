// The rectified-flow sampling loop with classifier-free guidance (TripoSG pipeline semantics).
//
// The model is any velocity function v = f(x [B,N,C], t [B], cond [B,M,D]). With guidance g > 1
// each step runs one batch [uncond; cond] (uncond = all-zero embedding unless given), latents
// duplicated and the same t, and combines v = v_u + g (v_c - v_u); g <= 1 runs the conditional
// branch alone. Initial noise is N(0, I) from a CPU generator seeded with `seed` (deterministic on
// every device), or supplied by the caller.
#pragma once

#include <torch/torch.h>

#include <cstdint>
#include <functional>
#include <string>

#include "sampling/scheduler.h"

namespace vecset::sampling {

using VelocityFn = std::function<torch::Tensor(const torch::Tensor& x, const torch::Tensor& t,
                                               const torch::Tensor& cond)>;

// What the per-step callbacks see. After a step, `latents` is the state after the scheduler step
// and may be replaced (e.g. by an editing method that pastes kept tokens back after every step,
// or drops tokens: the token count may change, the batch and the channels may not). Before a
// step, `latents` is the state the step starts from and `noise_pred` is undefined.
struct StepState {
  int step = 0;               // 0-based index among the steps actually run
  int num_steps = 0;          // steps actually run (N - begin index)
  int schedule_index = 0;     // index into the full N-step schedule
  float t = 0.f;              // model timestep fed at this step
  float sigma = 0.f;          // sigma at this step
  float sigma_next = 0.f;     // sigma after this step
  torch::Tensor noise_pred;   // guided velocity [B,N,C]
  torch::Tensor latents;      // [B,N,C], after the step; assign to change it
  std::string progress_note;  // set by the callback: shown with the step's progress line
};
using StepCallback = std::function<void(StepState& state)>;
// Called before a step's velocity is evaluated (e.g. to arm an attention observer for it).
using BeforeStepCallback = std::function<void(const StepState& state)>;

struct SamplerOptions {
  int num_steps = 50;
  double guidance_scale = 7.0;  // <= 1 disables CFG
  uint64_t seed = 42;
  int64_t num_tokens = 2048;  // used when drawing noise
  int64_t channels = 64;
  // Unconditional embedding; undefined means zeros_like(cond).
  torch::Tensor uncond;
  std::string progress_stage = "sample";  // the stage named in the progress lines
};

// N(0, I) of `shape` from a CPU generator seeded with `seed`, then moved to `options`'s device and
// dtype (the draw is in float32, so it is the same on every device).
torch::Tensor seeded_noise(at::IntArrayRef shape, uint64_t seed,
                           const torch::TensorOptions& options = {});

// One guided velocity evaluation at timestep t for latents x [B,N,C] and cond [B,M,D].
torch::Tensor guided_velocity(const VelocityFn& model, const torch::Tensor& x, float t,
                              const torch::Tensor& cond, double guidance_scale,
                              const torch::Tensor& uncond = {});

class FlowSampler {
 public:
  FlowSampler(VelocityFn model, RectifiedFlowScheduler scheduler);

  // Text-/image-to-3D: runs the full schedule from `noise` ([B, num_tokens, channels]; drawn from
  // options.seed when undefined). cond is [B,M,D]. Returns the final latents in float32.
  torch::Tensor sample(const torch::Tensor& cond, const SamplerOptions& options,
                       torch::Tensor noise = {}, const StepCallback& on_step = {},
                       const BeforeStepCallback& before_step = {});

  // Image-to-image (SDEdit): the schedule from img2img_start(N, strength) on, starting from the
  // clean latent x0 noised at the first remaining timestep with `noise` (drawn from options.seed
  // when undefined, same shape as x0). Strength 0 returns x0 unchanged.
  torch::Tensor sample_img2img(const torch::Tensor& cond, const torch::Tensor& x0, double strength,
                               const SamplerOptions& options, torch::Tensor noise = {},
                               const StepCallback& on_step = {},
                               const BeforeStepCallback& before_step = {});

  // The loop itself: from latents x at schedule index `begin` to the end of an N-step schedule.
  // Each step: before_step, v = guided velocity, x <- scheduler step, on_step (may replace x).
  torch::Tensor run(torch::Tensor x, const torch::Tensor& cond, int begin,
                    const SamplerOptions& options, const StepCallback& on_step = {},
                    const BeforeStepCallback& before_step = {});

  RectifiedFlowScheduler& scheduler() { return scheduler_; }

 private:
  VelocityFn model_;
  RectifiedFlowScheduler scheduler_;
};

}  // namespace vecset::sampling
