#include "sampling/sampler.h"

#include <ATen/CPUGeneratorImpl.h>

#include "core/error.h"
#include "core/log.h"

namespace vecset::sampling {

torch::Tensor seeded_noise(at::IntArrayRef shape, uint64_t seed,
                           const torch::TensorOptions& options) {
  auto gen = at::make_generator<at::CPUGeneratorImpl>(seed);
  auto noise = torch::randn(shape, gen, torch::TensorOptions().dtype(torch::kFloat32));
  return noise.to(options.device(), options.dtype());
}

torch::Tensor guided_velocity(const VelocityFn& model, const torch::Tensor& x, float t,
                              const torch::Tensor& cond, double guidance_scale,
                              const torch::Tensor& uncond) {
  VECSET_CHECK(x.dim() == 3 && cond.dim() == 3, ErrorCode::kShape,
               "sampler: latents must be [B,N,C] and cond [B,M,D], got ", x.sizes(), " and ",
               cond.sizes());
  VECSET_CHECK(x.size(0) == cond.size(0), ErrorCode::kShape, "sampler: batch of latents (",
               x.size(0), ") and cond (", cond.size(0), ") differ");
  const int64_t b = x.size(0);
  auto t_opts = torch::TensorOptions().dtype(torch::kFloat32).device(x.device());
  if (guidance_scale <= 1.0) {
    auto v = model(x, torch::full({b}, t, t_opts), cond);
    VECSET_CHECK(v.sizes() == x.sizes(), ErrorCode::kShape, "sampler: velocity ", v.sizes(),
                 " does not match latents ", x.sizes());
    return v;
  }
  torch::Tensor u = uncond.defined() ? uncond : torch::zeros_like(cond);
  VECSET_CHECK(u.sizes() == cond.sizes(), ErrorCode::kShape, "sampler: unconditional embedding ",
               u.sizes(), " does not match cond ", cond.sizes());
  auto v = model(torch::cat({x, x}, 0), torch::full({2 * b}, t, t_opts), torch::cat({u, cond}, 0));
  VECSET_CHECK(
      v.dim() == 3 && v.size(0) == 2 * b && v.size(1) == x.size(1) && v.size(2) == x.size(2),
      ErrorCode::kShape, "sampler: velocity ", v.sizes(), " does not match the CFG batch");
  auto v_u = v.slice(0, 0, b);
  auto v_c = v.slice(0, b, 2 * b);
  return v_u + guidance_scale * (v_c - v_u);
}

FlowSampler::FlowSampler(VelocityFn model, RectifiedFlowScheduler scheduler)
    : model_(std::move(model)), scheduler_(std::move(scheduler)) {
  VECSET_CHECK(static_cast<bool>(model_), ErrorCode::kUsage, "sampler: no velocity function");
}

torch::Tensor FlowSampler::run(torch::Tensor x, const torch::Tensor& cond, int begin,
                               const SamplerOptions& options, const StepCallback& on_step,
                               const BeforeStepCallback& before_step) {
  scheduler_.set_timesteps(options.num_steps);
  scheduler_.set_begin_index(begin);
  const int n = options.num_steps;
  const int total = n - begin;
  log::Progress progress(options.progress_stage, total);
  auto state_at = [&](int i, const torch::Tensor& latents) {
    StepState st;
    st.step = i - begin;
    st.num_steps = total;
    st.schedule_index = i;
    st.t = scheduler_.timestep(i);
    st.sigma = scheduler_.sigma(i);
    st.sigma_next = scheduler_.sigma(i + 1);
    st.latents = latents;
    return st;
  };
  for (int i = begin; i < n; ++i) {
    const float t = scheduler_.timestep(i);
    if (before_step) before_step(state_at(i, x));
    auto v = guided_velocity(model_, x, t, cond, options.guidance_scale, options.uncond);
    x = scheduler_.step(v, i, x).to(torch::kFloat32);
    std::string note;
    if (on_step) {
      StepState st = state_at(i, x);
      st.noise_pred = v;
      on_step(st);
      VECSET_CHECK(st.latents.defined() && st.latents.dim() == 3 &&
                       st.latents.size(0) == x.size(0) && st.latents.size(1) > 0 &&
                       st.latents.size(2) == x.size(2),
                   ErrorCode::kShape, "sampler: step callback returned latents of shape ",
                   st.latents.defined() ? st.latents.sizes() : at::IntArrayRef{}, ", expected [",
                   x.size(0), ", tokens, ", x.size(2), "]");
      x = st.latents;
      note = std::move(st.progress_note);
    }
    progress.step(i - begin + 1, note);
  }
  return x;
}

torch::Tensor FlowSampler::sample(const torch::Tensor& cond, const SamplerOptions& options,
                                  torch::Tensor noise, const StepCallback& on_step,
                                  const BeforeStepCallback& before_step) {
  VECSET_CHECK(cond.dim() == 3, ErrorCode::kShape, "sampler: cond must be [B,M,D], got ",
               cond.sizes());
  if (!noise.defined()) {
    noise = seeded_noise({cond.size(0), options.num_tokens, options.channels}, options.seed,
                         torch::TensorOptions().device(cond.device()).dtype(torch::kFloat32));
  }
  return run(noise.to(torch::kFloat32), cond, 0, options, on_step, before_step);
}

torch::Tensor FlowSampler::sample_img2img(const torch::Tensor& cond, const torch::Tensor& x0,
                                          double strength, const SamplerOptions& options,
                                          torch::Tensor noise, const StepCallback& on_step,
                                          const BeforeStepCallback& before_step) {
  VECSET_CHECK(x0.dim() == 3, ErrorCode::kShape, "img2img: x0 must be [B,N,C], got ", x0.sizes());
  const int begin = RectifiedFlowScheduler::img2img_start(options.num_steps, strength);
  if (begin >= options.num_steps) return x0.to(torch::kFloat32);
  if (!noise.defined()) {
    noise = seeded_noise(x0.sizes(), options.seed,
                         torch::TensorOptions().device(x0.device()).dtype(torch::kFloat32));
  }
  scheduler_.set_timesteps(options.num_steps);
  auto x = scheduler_.scale_noise(x0.to(torch::kFloat32), scheduler_.timestep(begin),
                                  noise.to(torch::kFloat32));
  return run(x, cond, begin, options, on_step, before_step);
}

}  // namespace vecset::sampling
