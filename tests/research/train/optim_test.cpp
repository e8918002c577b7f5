#include "train/optim.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "core/error.h"
#include "io/safetensors.h"
#include "train/run.h"

namespace {

using namespace vecset::train;

TEST(UnitLrSchedule, WarmsUpLinearlyThenFollowsTheCosine) {
  LrSchedule s{1e-3, 10, 110, 0.1};
  EXPECT_NEAR(lr_at(0, s), 1e-4, 1e-12);
  EXPECT_NEAR(lr_at(4, s), 5e-4, 1e-12);
  EXPECT_NEAR(lr_at(9, s), 1e-3, 1e-12);
  EXPECT_NEAR(lr_at(10, s), 1e-3, 1e-12);
  // Half-way through the decay: min + (1 - min) * 0.5.
  EXPECT_NEAR(lr_at(60, s), 1e-3 * (0.1 + 0.9 * 0.5), 1e-12);
  EXPECT_NEAR(lr_at(110, s), 1e-4, 1e-12);
  EXPECT_NEAR(lr_at(500, s), 1e-4, 1e-12);  // stays at the floor past the end
}

TEST(UnitAdamW, StepsMatchTheClosedForm) {
  // One matrix (decayed) and one vector (not decayed), constant gradients.
  auto w = torch::full({2, 2}, 1.0).requires_grad_(true);
  auto b = torch::full({3}, -2.0).requires_grad_(true);
  AdamWOptions o;
  o.weight_decay = 0.1;
  AdamW opt({{"w", w}, {"b", b}}, o);
  const double lr = 0.01, g = 0.5;
  double wv = 1.0, bv = -2.0, m = 0, v = 0;
  for (int t = 1; t <= 3; ++t) {
    opt.zero_grad();
    (w.sum() * g + b.sum() * g).backward();
    opt.step(lr);
    m = 0.9 * m + 0.1 * g;
    v = 0.999 * v + 0.001 * g * g;
    const double upd =
        lr * (m / (1 - std::pow(0.9, t))) / (std::sqrt(v / (1 - std::pow(0.999, t))) + 1e-8);
    wv = wv * (1 - lr * 0.1) - upd;
    bv = bv - upd;
  }
  EXPECT_NEAR(w[0][0].item<double>(), wv, 1e-6);
  EXPECT_NEAR(b[1].item<double>(), bv, 1e-6);
  EXPECT_EQ(opt.steps(), 3);
}

TEST(UnitAdamW, StateRoundTripsThroughSafetensors) {
  auto w = torch::randn({3, 2}).requires_grad_(true);
  AdamW a({{"w", w}});
  a.zero_grad();
  (w * w).sum().backward();
  a.step(1e-2);
  const auto path =
      (std::filesystem::temp_directory_path() / "vecset_adam_state.safetensors").string();
  vecset::io::save_safetensors(path, a.state());
  auto w2 = w.detach().clone().requires_grad_(true);
  AdamW b({{"w", w2}});
  b.load_state(vecset::io::SafeTensors(path), a.steps());
  // The same gradient now gives the same update from both.
  for (auto* opt : {&a, &b}) {
    opt->zero_grad();
    auto& p = opt->params()[0].second;
    (p * p).sum().backward();
    opt->step(1e-2);
  }
  EXPECT_TRUE(torch::allclose(w, w2, 0, 0));
  AdamW c({{"other", torch::zeros({1}).requires_grad_(true)}});
  EXPECT_THROW(c.load_state(vecset::io::SafeTensors(path), 1), vecset::Error);
}

TEST(UnitLrSchedule, ConstantScheduleHoldsTheRateUntilItsCoolDown) {
  LrSchedule s{1e-3, 10, 110, 0.1, /*constant=*/true, /*cooldown=*/20};
  EXPECT_NEAR(lr_at(0, s), 1e-4, 1e-12);
  EXPECT_NEAR(lr_at(10, s), 1e-3, 1e-12);
  EXPECT_NEAR(lr_at(89, s), 1e-3, 1e-12);  // last update before the cool-down
  EXPECT_NEAR(lr_at(90, s), 1e-3 * (1 - 0.9 * 1 / 20.0), 1e-12);
  EXPECT_NEAR(lr_at(109, s), 1e-4, 1e-12);  // the final update runs at the floor
  EXPECT_NEAR(lr_at(500, s), 1e-4, 1e-12);
  // Extending the run moves only the cool-down: every earlier update keeps its rate.
  LrSchedule longer = s;
  longer.total = 1000;
  for (int64_t step : {0, 10, 50, 89}) EXPECT_EQ(lr_at(step, s), lr_at(step, longer));
  EXPECT_NEAR(lr_at(100, longer), 1e-3, 1e-12);
  // Without a cool-down the rate stays at the peak.
  s.cooldown = 0;
  EXPECT_NEAR(lr_at(109, s), 1e-3, 1e-12);
}

TEST(UnitClipGradNorm, ScalesToTheLimit) {
  auto p = torch::zeros({2}).requires_grad_(true);
  (p * torch::tensor({3.0f, 4.0f})).sum().backward();
  const double n = clip_grad_norm({{"p", p}}, 1.0);
  EXPECT_NEAR(n, 5.0, 1e-6);
  EXPECT_NEAR(p.grad().norm().item<double>(), 1.0, 1e-5);
}

TEST(UnitLossLog, CsvRoundTripKeepsRowsUpToTheResumeStep) {
  const auto dir = std::filesystem::temp_directory_path() / "vecset_losslog";
  std::filesystem::create_directories(dir);
  LossLog log({"loss", "val"});
  for (int s = 1; s <= 5; ++s) log.add(s * 10, 1e-3, s, {1.0 / s, s == 5 ? 0.1 : NAN});
  log.write((dir / "l.csv").string(), (dir / "l.png").string(), {"loss", "val"}, "T");
  LossLog back({"loss", "val"});
  back.load((dir / "l.csv").string(), 30);
  EXPECT_EQ(back.size(), 3u);
  EXPECT_NEAR(back.recent_mean("loss", 1), 1.0 / 3, 1e-5);
  EXPECT_TRUE(std::filesystem::exists(dir / "l.png"));
}

TEST(UnitStepGenerator, IsAFunctionOfSeedStepAndStream) {
  auto a = torch::randn({4}, step_generator(1, 7, 2));
  auto b = torch::randn({4}, step_generator(1, 7, 2));
  auto c = torch::randn({4}, step_generator(1, 8, 2));
  auto d = torch::randn({4}, step_generator(1, 7, 3));
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_FALSE(torch::equal(a, c));
  EXPECT_FALSE(torch::equal(a, d));
}

}  // namespace
