#include "sampling/scheduler.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "io/safetensors.h"
#include "sampling/golden_path.h"

namespace {
using vecset::ErrorCode;
using vecset::io::SafeTensors;
using vecset::sampling::RectifiedFlowScheduler;
using vecset::sampling::SchedulerConfig;

std::string golden_dir() {
  return vecset::testing_support::triposg_golden_dir();
}

#define REQUIRE_GOLDEN()                                                         \
  const std::string dir = golden_dir();                                          \
  if (dir.empty())                                                               \
  GTEST_SKIP() << "TripoSG golden data not found (tests/data/golden/triposg or " \
                  "../shared/golden/triposg)"

TEST(UnitScheduler, AnalyticScheduleForFourSteps) {
  RectifiedFlowScheduler s;
  s.set_timesteps(4);
  ASSERT_EQ(s.timesteps().numel(), 4);
  ASSERT_EQ(s.sigmas().numel(), 5);
  const float expect_t[] = {1000.f, 750.f, 500.f, 250.f};
  const float expect_s[] = {1.f, 0.75f, 0.5f, 0.25f, 0.f};
  for (int i = 0; i < 4; ++i) EXPECT_EQ(s.timesteps()[i].item<float>(), expect_t[i]);
  for (int i = 0; i < 5; ++i) EXPECT_EQ(s.sigma(i), expect_s[i]);
}

TEST(UnitScheduler, ShiftFormulaMatchesClosedForm) {
  SchedulerConfig c;
  c.shift = 3.0;
  RectifiedFlowScheduler s(c);
  s.set_timesteps(10);
  for (int i = 0; i < 10; ++i) {
    const double u = 1.0 - i / 10.0;
    EXPECT_FLOAT_EQ(s.sigma(i), static_cast<float>(3.0 * u / (1.0 + 2.0 * u))) << i;
  }
  EXPECT_EQ(s.sigma(0), 1.f);  // the shift keeps the end points
  EXPECT_EQ(s.sigma(10), 0.f);
  EXPECT_GT(s.sigma(5), 0.5f);  // shift > 1 spends more steps at high noise
}

TEST(UnitScheduler, EulerStepHasTheDataPointingSign) {
  RectifiedFlowScheduler s;
  s.set_timesteps(4);
  // With v = x0 - noise exactly, stepping from pure noise over the whole schedule lands on x0.
  auto x0 = torch::randn({2, 5, 3});
  auto noise = torch::randn({2, 5, 3});
  auto x = noise.clone();
  for (int i = 0; i < 4; ++i) x = s.step(x0 - noise, i, x);
  EXPECT_TRUE(torch::allclose(x, x0, 1e-5, 1e-5));
}

TEST(UnitScheduler, StepKeepsTheModelOutputDtype) {
  RectifiedFlowScheduler s;
  s.set_timesteps(2);
  auto v = torch::ones({3}, torch::kFloat64);
  auto x = torch::zeros({3}, torch::kFloat32);
  auto y = s.step(v, 0, x);
  EXPECT_EQ(y.scalar_type(), torch::kFloat64);
  EXPECT_DOUBLE_EQ(y[0].item<double>(), 0.5);
}

TEST(UnitScheduler, Img2ImgStartTruncatesTheFloatProduct) {
  // 50 * 0.58 = 28.999999999999996 in double, so 50 - that truncates to 21 (29 steps left).
  EXPECT_EQ(RectifiedFlowScheduler::img2img_start(50, 0.58), 21);
  EXPECT_EQ(RectifiedFlowScheduler::img2img_start(50, 0.75), 12);
  EXPECT_EQ(RectifiedFlowScheduler::img2img_start(50, 1.0), 0);
  EXPECT_EQ(RectifiedFlowScheduler::img2img_start(50, 0.0), 50);
  EXPECT_THROW(RectifiedFlowScheduler::img2img_start(50, 1.5), vecset::Error);
}

TEST(UnitScheduler, ConfigParsingAndErrors) {
  auto c = SchedulerConfig::from_json(
      nlohmann::json::parse(R"({"num_train_timesteps": 500, "shift": 2.0})"));
  EXPECT_EQ(c.num_train_timesteps, 500);
  EXPECT_DOUBLE_EQ(c.shift, 2.0);
  EXPECT_FALSE(c.use_dynamic_shifting);
  vecset::testing::expect_error(
      [] { SchedulerConfig::from_json(nlohmann::json::parse(R"({"shift": "two"})"), "cfg.json"); },
      ErrorCode::kCorrupt, "shift");
  SchedulerConfig dyn;
  dyn.use_dynamic_shifting = true;
  EXPECT_THROW(RectifiedFlowScheduler{dyn}, vecset::Error);
  RectifiedFlowScheduler s;
  EXPECT_THROW(s.set_timesteps(0), vecset::Error);
}

TEST(ParityScheduler, SchedulesMatchGoldenExactly) {
  REQUIRE_GOLDEN();
  RectifiedFlowScheduler s(SchedulerConfig::load(dir + "/scheduler/scheduler_config.json"));
  SafeTensors g(dir + "/scheduler/cases.safetensors");
  for (int n : {50, 25, 4}) {
    s.set_timesteps(n);
    const std::string p = "n" + std::to_string(n);
    EXPECT_TRUE(torch::equal(s.timesteps(), g.load(p + ".timesteps"))) << p;
    EXPECT_TRUE(torch::equal(s.sigmas(), g.load(p + ".sigmas"))) << p;
  }
}

TEST(ParityScheduler, EulerStepsMatchGoldenExactly) {
  REQUIRE_GOLDEN();
  RectifiedFlowScheduler s(SchedulerConfig::load(dir + "/scheduler/scheduler_config.json"));
  SafeTensors g(dir + "/scheduler/cases.safetensors");
  auto examples =
      vecset::fs::read_json(dir + "/scheduler/schedule.json", "schedule")["euler_examples"];
  ASSERT_EQ(examples.size(), 3u);
  for (const auto& ex : examples) {
    const std::string name = ex["name"];
    s.set_timesteps(50);
    if (!ex["begin_index"].is_null()) s.set_begin_index(ex["begin_index"].get<int>());
    const int i = ex["step_index"];
    EXPECT_EQ(s.timestep(i), g.load(name + ".timestep").item<float>()) << name;
    EXPECT_EQ(s.sigma(i), g.load(name + ".sigma").item<float>()) << name;
    EXPECT_EQ(s.sigma(i + 1), g.load(name + ".sigma_next").item<float>()) << name;
    auto prev = s.step(g.load(name + ".model_output"), i, g.load(name + ".sample"));
    auto want = g.load(name + ".prev_sample");
    EXPECT_TRUE(torch::equal(prev, want))
        << name << ": max diff " << (prev - want).abs().max().item<float>();
  }
}

TEST(ParityScheduler, ScaleNoiseMatchesGolden) {
  REQUIRE_GOLDEN();
  RectifiedFlowScheduler s(SchedulerConfig::load(dir + "/scheduler/scheduler_config.json"));
  SafeTensors g(dir + "/scheduler/cases.safetensors");
  auto xt = s.scale_noise(g.load("scale_noise.x0"), g.load("scale_noise.timestep"),
                          g.load("scale_noise.noise"));
  auto want = g.load("scale_noise.x_t");
  EXPECT_LE((xt - want).abs().max().item<float>(), 1e-6f);
  EXPECT_TRUE(torch::equal(xt, want)) << (xt - want).abs().max().item<float>();
  auto xt_scalar = s.scale_noise(g.load("scale_noise.x0"), 600.f, g.load("scale_noise.noise"));
  EXPECT_TRUE(torch::equal(xt, xt_scalar));
}

TEST(ParityScheduler, Img2ImgTableMatchesGolden) {
  REQUIRE_GOLDEN();
  RectifiedFlowScheduler s(SchedulerConfig::load(dir + "/scheduler/scheduler_config.json"));
  SafeTensors g(dir + "/scheduler/cases.safetensors");
  auto table = vecset::fs::read_json(dir + "/scheduler/schedule.json", "schedule")["img2img"];
  const int n = table["num_inference_steps"];
  ASSERT_GE(table["table"].size(), 10u);
  for (const auto& row : table["table"]) {
    const double strength = row["strength"];
    s.set_timesteps(n);
    const int start = RectifiedFlowScheduler::img2img_start(n, strength);
    EXPECT_EQ(start, row["t_start"].get<int>()) << strength;
    s.set_begin_index(start);
    EXPECT_EQ(s.begin_index(), row["begin_index"].get<int>()) << strength;
    auto ts = s.active_timesteps();
    EXPECT_EQ(ts.numel(), row["num_steps"].get<int64_t>()) << strength;
    auto want = torch::tensor(row["timesteps_f32"].get<std::vector<float>>(), torch::kFloat32);
    EXPECT_TRUE(torch::equal(ts, want)) << strength;
    if (ts.numel() > 0) {
      EXPECT_EQ(ts[0].item<float>(), row["first_timestep"].get<float>()) << strength;
      char key[64];
      std::snprintf(key, sizeof key, "img2img.strength_%.2f.timesteps", strength);
      ASSERT_TRUE(g.contains(key)) << key;
      EXPECT_TRUE(torch::equal(ts, g.load(key))) << key;
    }
  }
}

TEST(UnitScheduler, ConfigNumbersOutsideTheirRangeAreRefusedByName) {
  using vecset::sampling::SchedulerConfig;
  using vecset::testing::expect_error;
  expect_error(
      [] {
        SchedulerConfig::from_json({{"shift", 1e300}}, "s.json");
      },
      vecset::ErrorCode::kCorrupt, "s.json: shift is 1e+300; expected more than 0, at most 1000");
  expect_error(
      [] {
        SchedulerConfig::from_json({{"num_train_timesteps", 1e9}}, "s.json");
      },
      vecset::ErrorCode::kCorrupt, "num_train_timesteps is 1000000000; expected 1 to 1000000");
  expect_error(
      [] {
        SchedulerConfig::from_json({{"num_train_timesteps", 1e30}}, "s.json");
      },
      vecset::ErrorCode::kCorrupt, "field 'num_train_timesteps' is 1e+30");
  EXPECT_DOUBLE_EQ(SchedulerConfig::from_json({{"shift", 3}}, "s.json").shift, 3.0);
}

}  // namespace
