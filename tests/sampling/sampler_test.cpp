#include "sampling/sampler.h"

#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "core/error.h"
#include "expect_error.h"

namespace {
using vecset::sampling::FlowSampler;
using vecset::sampling::RectifiedFlowScheduler;
using vecset::sampling::SamplerOptions;
using vecset::sampling::StepState;

// The exact velocity of a point-mass data distribution at `target`: with x = (1-s) x* + s e,
// v = x* - e = (x* - x) / s. Euler steps on it land on x* when sigma reaches 0.
vecset::sampling::VelocityFn point_mass(torch::Tensor target) {
  return [target](const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor&) {
    auto s = (t / 1000.f).view({-1, 1, 1});
    return (target - x) / s;
  };
}

SamplerOptions small_options(int steps, double guidance) {
  SamplerOptions o;
  o.num_steps = steps;
  o.guidance_scale = guidance;
  o.num_tokens = 6;
  o.channels = 3;
  return o;
}

TEST(UnitSampler, SeededNoiseIsDeterministicAndStandardNormal) {
  auto a = vecset::sampling::seeded_noise({4, 2048, 64}, 42);
  auto b = vecset::sampling::seeded_noise({4, 2048, 64}, 42);
  auto c = vecset::sampling::seeded_noise({4, 2048, 64}, 43);
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_FALSE(torch::equal(a, c));
  EXPECT_NEAR(a.mean().item<double>(), 0.0, 0.01);
  EXPECT_NEAR(a.std().item<double>(), 1.0, 0.01);
  // Unaffected by the global generator.
  torch::manual_seed(7);
  EXPECT_TRUE(torch::equal(vecset::sampling::seeded_noise({4, 2048, 64}, 42), a));
}

TEST(UnitSampler, PointMassVelocityLandsOnTheTarget) {
  auto target = torch::randn({1, 6, 3});
  FlowSampler sampler(point_mass(target), RectifiedFlowScheduler{});
  auto cond = torch::randn({1, 2, 4});
  auto out = sampler.sample(cond, small_options(7, 1.0));
  EXPECT_TRUE(torch::allclose(out, target, 1e-5, 1e-5));
}

TEST(UnitSampler, CfgBatchOrderAndCombination) {
  // v depends on the condition only: v = mean(cond over M, D) per row, broadcast.
  std::vector<torch::Tensor> seen_cond, seen_t;
  auto model = [&](const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& c) {
    seen_cond.push_back(c.clone());
    seen_t.push_back(t.clone());
    return c.mean({1, 2}, true).expand_as(x).clone() + 0.5f;
  };
  auto cond = torch::full({2, 3, 4}, 2.0f);
  cond[1] = 4.0f;
  auto x = torch::zeros({2, 5, 3});
  auto v = vecset::sampling::guided_velocity(model, x, 980.f, cond, 7.0);
  ASSERT_EQ(seen_cond.size(), 1u);
  ASSERT_EQ(seen_cond[0].size(0), 4);
  EXPECT_EQ(seen_cond[0].slice(0, 0, 2).abs().max().item<float>(), 0.f);  // uncond first, zeros
  EXPECT_TRUE(torch::equal(seen_cond[0].slice(0, 2, 4), cond));
  EXPECT_TRUE(torch::equal(seen_t[0], torch::full({4}, 980.f)));
  // v_u = 0.5, v_c = cond + 0.5: v = 0.5 + 7 * cond.
  EXPECT_FLOAT_EQ(v[0][0][0].item<float>(), 0.5f + 7.f * 2.f);
  EXPECT_FLOAT_EQ(v[1][4][2].item<float>(), 0.5f + 7.f * 4.f);
  // Guidance <= 1 runs the conditional branch alone.
  seen_cond.clear();
  auto v1 = vecset::sampling::guided_velocity(model, x, 980.f, cond, 1.0);
  ASSERT_EQ(seen_cond.size(), 1u);
  EXPECT_EQ(seen_cond[0].size(0), 2);
  EXPECT_FLOAT_EQ(v1[1][0][0].item<float>(), 4.5f);
  // A given unconditional embedding replaces the zeros.
  auto v2 = vecset::sampling::guided_velocity(model, x, 980.f, cond, 3.0, torch::ones_like(cond));
  EXPECT_FLOAT_EQ(v2[0][0][0].item<float>(), 1.5f + 3.f * (2.f - 1.f));
}

TEST(UnitSampler, SameSeedSameResultAndStepsAreReported) {
  auto model = [](const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& c) {
    return -x * 0.3f + c.mean() * (t / 1000.f).view({-1, 1, 1});
  };
  FlowSampler a(model, RectifiedFlowScheduler{});
  auto cond = torch::randn({1, 2, 4});
  std::vector<float> ts;
  auto out1 = a.sample(cond, small_options(5, 4.0), {}, [&](StepState& s) {
    EXPECT_EQ(s.num_steps, 5);
    EXPECT_EQ(s.step, s.schedule_index);
    EXPECT_EQ(s.latents.sizes(), (std::vector<int64_t>{1, 6, 3}));
    ts.push_back(s.t);
  });
  EXPECT_EQ(ts, (std::vector<float>{1000.f, 800.f, 600.f, 400.f, 200.f}));
  auto out2 = a.sample(cond, small_options(5, 4.0));
  EXPECT_TRUE(torch::equal(out1, out2));
  auto o3 = small_options(5, 4.0);
  o3.seed = 1;
  EXPECT_FALSE(torch::equal(out1, a.sample(cond, o3)));
}

TEST(UnitSampler, CallbackCanPasteTokens) {
  auto target = torch::randn({1, 6, 3});
  FlowSampler sampler(point_mass(target), RectifiedFlowScheduler{});
  auto cond = torch::zeros({1, 1, 1});
  auto pinned = torch::full({3}, 9.0f);
  auto out = sampler.sample(cond, small_options(4, 1.0), {}, [&](StepState& s) {
    auto l = s.latents.clone();
    l[0][2] = pinned;
    s.latents = l;
  });
  EXPECT_TRUE(torch::equal(out[0][2], pinned));
  // The other tokens still reach the target (the velocity is per token).
  EXPECT_TRUE(torch::allclose(out[0][0], target[0][0], 1e-5, 1e-5));
}

TEST(UnitSampler, Img2ImgStartsAtTheTruncatedIndexFromTheNoisedLatent) {
  auto target = torch::randn({1, 6, 3});
  FlowSampler sampler(point_mass(target), RectifiedFlowScheduler{});
  auto cond = torch::zeros({1, 1, 1});
  auto x0 = torch::randn({1, 6, 3});
  auto noise = torch::randn({1, 6, 3});
  std::vector<int> idx;
  torch::Tensor first_latents;
  auto out =
      sampler.sample_img2img(cond, x0, 0.58, small_options(50, 1.0), noise, [&](StepState& s) {
        if (idx.empty()) {
          EXPECT_EQ(s.t, 580.f);
          first_latents = s.latents.clone();
        }
        idx.push_back(s.schedule_index);
      });
  ASSERT_EQ(idx.size(), 29u);
  EXPECT_EQ(idx.front(), 21);
  EXPECT_EQ(idx.back(), 49);
  // First state: x = 0.42 x0 + 0.58 noise (sigma 0.58 at t = 580), stepped to sigma 0.56 with the
  // point-mass velocity.
  auto x_start = 0.42f * x0 + 0.58f * noise;
  auto expect = x_start + (target - x_start) / 0.58f * 0.02f;
  EXPECT_TRUE(torch::allclose(first_latents, expect, 1e-5, 1e-5));
  EXPECT_TRUE(torch::allclose(out, target, 1e-5, 1e-5));
  // Strength 0 leaves x0 alone and never calls the model.
  int calls = 0;
  FlowSampler counting(
      [&](const torch::Tensor& x, const torch::Tensor&, const torch::Tensor&) {
        ++calls;
        return x;
      },
      RectifiedFlowScheduler{});
  EXPECT_TRUE(torch::equal(counting.sample_img2img(cond, x0, 0.0, small_options(50, 7.0)), x0));
  EXPECT_EQ(calls, 0);
}

TEST(UnitSampler, ShapeErrorsAreReported) {
  FlowSampler sampler([](const torch::Tensor& x, const torch::Tensor&,
                         const torch::Tensor&) { return x.slice(1, 0, 1); },
                      RectifiedFlowScheduler{});
  EXPECT_EQ(vecset::testing::code_of([&] {
              sampler.sample(torch::zeros({1, 1, 1}), small_options(2, 7.0));
            }),
            vecset::ErrorCode::kShape);
  EXPECT_THROW(sampler.sample(torch::zeros({1, 1}), small_options(2, 7.0)), vecset::Error);
}

// The hooks an editing loop needs: before_step sees the state a step starts from (before the
// velocity is evaluated), after the step the callback may drop tokens, and the next step runs on
// what it returned; changing the batch or the channels is refused by name.
TEST(UnitSampler, HooksSeeEachStepBeforeAndAfterAndMayDropTokens) {
  auto target = torch::randn({1, 6, 3});
  std::vector<int64_t> model_tokens;
  FlowSampler sampler(
      [&](const torch::Tensor& x, const torch::Tensor& t, const torch::Tensor& c) {
        model_tokens.push_back(x.size(1));
        return point_mass(target.slice(1, 0, x.size(1)))(x, t, c);
      },
      RectifiedFlowScheduler{});
  const auto cond = torch::zeros({1, 1, 1});
  std::vector<std::string> order;
  torch::Tensor after_prev;
  auto out = sampler.sample(
      cond, small_options(4, 1.0), {},
      [&](StepState& s) {
        order.push_back("after " + std::to_string(s.step));
        EXPECT_TRUE(s.noise_pred.defined());
        if (s.step == 1) s.latents = s.latents.slice(1, 0, 4).clone();  // drop two tokens
        after_prev = s.latents;
        s.progress_note = "tokens " + std::to_string(s.latents.size(1));
      },
      [&](const StepState& s) {
        order.push_back("before " + std::to_string(s.step));
        EXPECT_FALSE(s.noise_pred.defined());
        if (s.step > 0) {
          EXPECT_TRUE(torch::equal(s.latents, after_prev)) << s.step;
        }
      });
  EXPECT_EQ(order, (std::vector<std::string>{"before 0", "after 0", "before 1", "after 1",
                                             "before 2", "after 2", "before 3", "after 3"}));
  EXPECT_EQ(model_tokens, (std::vector<int64_t>{6, 6, 4, 4}));
  ASSERT_EQ(out.sizes(), (std::vector<int64_t>{1, 4, 3}));
  EXPECT_TRUE(torch::allclose(out, target.slice(1, 0, 4), 1e-5, 1e-5));

  vecset::testing::expect_error(
      [&] {
        sampler.sample(cond, small_options(2, 1.0), {}, [](StepState& s) {
          s.latents = torch::cat({s.latents, s.latents}, 0);
        });
      },
      vecset::ErrorCode::kShape,
      "step callback returned latents of shape [2, 6, 3], expected [1, tokens, 3]");
  vecset::testing::expect_error(
      [&] {
        sampler.sample(cond, small_options(2, 1.0), {},
                       [](StepState& s) { s.latents = s.latents.slice(1, 0, 0); });
      },
      vecset::ErrorCode::kShape, "step callback returned latents");
}

}  // namespace
