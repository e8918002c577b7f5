// The golden cases of the VAE and the DiT run in bf16. Each tensor's error is held against the
// error that bf16 storage alone causes (the same weights and inputs rounded to bf16, fp32
// arithmetic): an implementation that computes well in bf16 stays within a small multiple of it.
// The largest errors are printed beside that yardstick and the fp32 run's.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>
#include <string>

#include "golden_util.h"

namespace {
using vecset::model::GoldenOptions;
using vecset::model::GoldenReport;

// Per tensor: the bf16 run within 3x the error that rounding the weights and inputs to bf16 causes
// by itself (the rounded-fp32 run) plus the fp32 tolerance.
void compare(const GoldenReport& fp32, const GoldenReport& rounded, const GoldenReport& bf16) {
  ASSERT_EQ(fp32.checks.size(), bf16.checks.size());
  ASSERT_EQ(rounded.checks.size(), bf16.checks.size());
  std::map<std::string, vecset::model::GoldenGroup> f32, r16;
  for (const auto& g : fp32.groups()) f32[g.name] = g;
  for (const auto& g : rounded.groups()) r16[g.name] = g;
  for (const auto& g : bf16.groups())
    std::printf(
        "[bf16] %-14s %3d tensors, max abs %.3g (weights rounded, fp32 arithmetic %.3g; "
        "fp32 %.3g)\n",
        g.name.c_str(), g.count, g.max_abs, r16[g.name].max_abs, f32[g.name].max_abs);
  for (size_t i = 0; i < bf16.checks.size(); ++i) {
    const auto& c = bf16.checks[i];
    // (or within its bf16 tolerance: activations that bf16 rounds once, as the Fourier
    // embedding fed to bf16 layers, have no rounding error in the yardstick)
    const double bound = std::max(3 * rounded.checks[i].max_abs + fp32.checks[i].tol, c.tol);
    EXPECT_LE(c.max_abs, bound) << c.file << ":" << c.name << " (rounding alone "
                                << rounded.checks[i].max_abs << ")";
  }
  // The bf16 run is a different computation: some tensor must differ more than in fp32.
  double worst32 = 0, worst16 = 0;
  for (size_t i = 0; i < bf16.checks.size(); ++i) {
    worst32 = std::max(worst32, fp32.checks[i].max_abs);
    worst16 = std::max(worst16, bf16.checks[i].max_abs);
  }
  EXPECT_GT(worst16, 10 * worst32);
}

template <typename Run>
void run_three(Run run) {
  if (!vecset::testing::have_golden()) GTEST_SKIP() << "no golden data";
  GoldenOptions o;
  const auto fp32 = run(vecset::testing::golden_dir(), o);
  o.bf16_rounded_fp32 = true;
  const auto rounded = run(vecset::testing::golden_dir(), o);
  o.bf16_rounded_fp32 = false;
  o.bf16 = true;
  const auto bf16 = run(vecset::testing::golden_dir(), o);
  compare(fp32, rounded, bf16);
}

TEST(ParityBf16, TheVaeGoldenCasesHoldInBf16) {
  run_three([](const std::string& d, const GoldenOptions& o) {
    return vecset::model::run_golden_vae(d, o);
  });
}

TEST(ParityBf16, TheTransformerGoldenCasesHoldInBf16) {
  run_three([](const std::string& d, const GoldenOptions& o) {
    return vecset::model::run_golden_transformer(d, o);
  });
}

// The bf16 tolerance (model/golden.h) is tight enough to see a real mistake: the DiT in bf16
// with one block's feed-forward weight scaled by 1.02 fails.
TEST(ParityBf16, AOnePercentWeightErrorFailsTheBf16Tolerance) {
  if (!vecset::testing::have_golden()) GTEST_SKIP() << "no golden data";
  const auto dir = vecset::testing::tampered_golden_copy(
      "vecset-bf16-tamper", "transformer",
      {{"blocks.0.ff.net.0.proj.weight", [](torch::Tensor t) { return t * 1.02; }}});
  GoldenOptions o;
  o.bf16 = true;
  const auto r = vecset::model::run_golden_transformer(dir, o);
  EXPECT_FALSE(r.ok());
}

}  // namespace
