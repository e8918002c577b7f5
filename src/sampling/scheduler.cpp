#include "sampling/scheduler.h"

#include <algorithm>
#include <cmath>

#include "core/error.h"

namespace vecset::sampling {

RectifiedFlowScheduler::RectifiedFlowScheduler(SchedulerConfig config) : config_(config) {
  VECSET_CHECK(!config_.use_dynamic_shifting, ErrorCode::kUnsupported,
               "scheduler: use_dynamic_shifting=true needs a resolution-dependent mu, which this "
               "engine does not implement (the released TripoSG config has it false)");
}

void RectifiedFlowScheduler::set_timesteps(int n) {
  VECSET_CHECK(n >= 1, ErrorCode::kUsage, "scheduler: number of inference steps must be >= 1, got ",
               n);
  num_steps_ = n;
  begin_index_ = 0;
  sigma_values_.assign(n + 1, 0.f);
  timestep_values_.assign(n, 0.f);
  const double shift = config_.shift;
  for (int i = 0; i < n; ++i) {
    double s = 1.0 - static_cast<double>(i) / n;
    s = shift * s / (1.0 + (shift - 1.0) * s);
    const float s32 = static_cast<float>(s);
    sigma_values_[i] = s32;
    timestep_values_[i] = s32 * static_cast<float>(config_.num_train_timesteps);
  }
  sigma_values_[n] = 0.f;
  sigmas_ = torch::tensor(sigma_values_, torch::kFloat32);
  timesteps_ = torch::tensor(timestep_values_, torch::kFloat32);
}

float RectifiedFlowScheduler::timestep(int i) const {
  VECSET_CHECK(i >= 0 && i < num_steps_, ErrorCode::kUsage, "scheduler: timestep index ", i,
               " outside [0, ", num_steps_, ")");
  return timestep_values_[i];
}

float RectifiedFlowScheduler::sigma(int i) const {
  VECSET_CHECK(i >= 0 && i <= num_steps_, ErrorCode::kUsage, "scheduler: sigma index ", i,
               " outside [0, ", num_steps_, "]");
  return sigma_values_[i];
}

int RectifiedFlowScheduler::img2img_start(int n, double strength) {
  VECSET_CHECK(n >= 1, ErrorCode::kUsage, "img2img: number of inference steps must be >= 1");
  VECSET_CHECK(strength >= 0.0 && strength <= 1.0, ErrorCode::kUsage,
               "img2img: strength must be in [0, 1], got ", strength);
  const double kept = std::min(static_cast<double>(n) * strength, static_cast<double>(n));
  return static_cast<int>(std::max(static_cast<double>(n) - kept, 0.0));
}

void RectifiedFlowScheduler::set_begin_index(int index) {
  VECSET_CHECK(index >= 0 && index <= num_steps_, ErrorCode::kUsage, "scheduler: begin index ",
               index, " outside [0, ", num_steps_, "]");
  begin_index_ = index;
}

torch::Tensor RectifiedFlowScheduler::active_timesteps() const {
  VECSET_CHECK(num_steps_ > 0, ErrorCode::kUsage, "scheduler: set_timesteps was not called");
  return timesteps_.slice(0, begin_index_).clone();
}

torch::Tensor RectifiedFlowScheduler::step(const torch::Tensor& model_output, int i,
                                           const torch::Tensor& sample) const {
  VECSET_CHECK(i >= 0 && i < num_steps_, ErrorCode::kUsage, "scheduler: step index ", i,
               " outside [0, ", num_steps_, ")");
  VECSET_CHECK(model_output.sizes() == sample.sizes(), ErrorCode::kShape,
               "scheduler step: model output ", model_output.sizes(), " and sample ",
               sample.sizes(), " differ");
  const float dsigma = sigma_values_[i] - sigma_values_[i + 1];  // float32, as the reference
  auto prev = sample.to(torch::kFloat32) + model_output.to(torch::kFloat32) * dsigma;
  return prev.to(model_output.scalar_type());
}

torch::Tensor RectifiedFlowScheduler::scale_noise(const torch::Tensor& x0, const torch::Tensor& t,
                                                  const torch::Tensor& noise) const {
  VECSET_CHECK(x0.sizes() == noise.sizes(), ErrorCode::kShape, "scale_noise: x0 ", x0.sizes(),
               " and noise ", noise.sizes(), " differ");
  auto s = t.to(x0.device(), torch::kFloat32) / static_cast<float>(config_.num_train_timesteps);
  if (s.dim() == 1 && x0.dim() >= 1) {
    VECSET_CHECK(s.size(0) == x0.size(0) || s.size(0) == 1, ErrorCode::kShape,
                 "scale_noise: ", s.size(0), " timesteps for a batch of ", x0.size(0));
    std::vector<int64_t> shape(x0.dim(), 1);
    shape[0] = s.size(0);
    s = s.view(shape);
  }
  auto x = x0.to(torch::kFloat32);
  return (s * noise.to(torch::kFloat32) + (1.0f - s) * x).to(x0.scalar_type());
}

torch::Tensor RectifiedFlowScheduler::scale_noise(const torch::Tensor& x0, float t,
                                                  const torch::Tensor& noise) const {
  return scale_noise(x0, torch::tensor({t}, torch::kFloat32), noise);
}

}  // namespace vecset::sampling
