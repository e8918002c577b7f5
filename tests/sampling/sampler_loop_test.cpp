// The 4-step CFG pipeline loop of the reference (golden transformer/cases.safetensors, case
// `loop`) driven through FlowSampler with the small golden TripoSG DiT.
#include <gtest/gtest.h>

#include "core/fs.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "sampling/golden_path.h"
#include "sampling/sampler.h"

#if __has_include("model/dit.h")
#include "model/dit.h"
#define VECSET_HAVE_DIT 1
#endif

namespace {

TEST(ParitySamplerLoop, FourCfgStepsMatchTheReferencePipeline) {
#ifndef VECSET_HAVE_DIT
  GTEST_SKIP() << "model/dit.h (TripoSGDiT) is not in this tree yet";
#else
  const std::string dir = vecset::testing_support::triposg_golden_dir();
  if (dir.empty()) GTEST_SKIP() << "TripoSG golden data not found";
  using namespace vecset;
  const auto cfg = model::TripoSGDiTConfig::from_json(
      fs::read_json(dir + "/transformer/config.json", "dit config"), "transformer/config.json");
  model::TripoSGDiT dit(cfg);
  io::SafeTensors weights(dir + "/transformer/weights.safetensors");
  io::load_state_dict_strict(*dit, weights);
  dit->eval();
  io::SafeTensors g(dir + "/transformer/cases.safetensors");

  sampling::RectifiedFlowScheduler scheduler(
      sampling::SchedulerConfig::load(dir + "/scheduler/scheduler_config.json"));
  sampling::FlowSampler sampler([&](const torch::Tensor& x, const torch::Tensor& t,
                                    const torch::Tensor& c) { return dit->forward(x, t, c); },
                                scheduler);
  sampling::SamplerOptions opts;
  opts.num_steps = static_cast<int>(g.load("loop.timesteps").numel());
  opts.guidance_scale = g.load("loop.guidance_scale").item<float>();
  ASSERT_EQ(opts.num_steps, 4);
  ASSERT_EQ(opts.guidance_scale, 7.0);

  torch::NoGradGuard ng;
  int seen = 0;
  float worst_v = 0.f, worst_x = 0.f;
  auto out = sampler.sample(
      g.load("loop.image_embeds"), opts, g.load("loop.latents_init"), [&](sampling::StepState& s) {
        const std::string p = "loop.step" + std::to_string(s.step);
        EXPECT_EQ(s.t, g.load(p + ".t").item<float>()) << p;
        EXPECT_EQ(s.t, g.load("loop.timesteps")[s.step].item<float>()) << p;
        EXPECT_EQ(s.sigma, g.load("loop.sigmas")[s.step].item<float>()) << p;
        const float dv = (s.noise_pred - g.load(p + ".noise_pred")).abs().max().item<float>();
        const float dx = (s.latents - g.load(p + ".latents")).abs().max().item<float>();
        EXPECT_LE(dv, 5e-4f) << p << " noise_pred";
        EXPECT_LE(dx, 1e-3f) << p << " latents";
        worst_v = std::max(worst_v, dv);
        worst_x = std::max(worst_x, dx);
        ++seen;
      });
  EXPECT_EQ(seen, 4);
  EXPECT_LE((out - g.load("loop.step3.latents")).abs().max().item<float>(), 1e-3f);
  RecordProperty("max_noise_pred_err", std::to_string(worst_v));
  RecordProperty("max_latents_err", std::to_string(worst_x));
  std::printf("loop parity: max |noise_pred err| %.3g, max |latents err| %.3g\n", worst_v, worst_x);
#endif
}

}  // namespace
