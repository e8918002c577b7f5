#include "sampling/runtime_bench.h"

#include <gtest/gtest.h>

namespace {
using vecset::sampling::dit_forward_flops;

TEST(UnitRuntimeBench, DitFlopsMatchTheSpecCount) {
  // Released DiT, one sample, 2048 tokens, 257 condition tokens: about 6.26 TFLOP (blocks 5.91,
  // long skips 0.34, the rest about 0.001).
  const double f = dit_forward_flops(1, 2048, 257, 2048, 21, 64, 1024);
  EXPECT_NEAR(f / 1e12, 6.256, 0.01);
  // Per block 281.5 GFLOP: check the block term alone via a 1-layer model (no skips).
  const double one = dit_forward_flops(1, 2048, 257, 2048, 1, 64, 1024);
  const double io = 2.0 * 2048 * 64 * 2048 * 2 + 2.0 * 8 * 2048.0 * 2048;
  EXPECT_NEAR((one - io) / 1e9, 281.5, 0.5);
  // Linear in the batch.
  EXPECT_DOUBLE_EQ(dit_forward_flops(2, 2048, 257, 2048, 21, 64, 1024), 2 * f);
}

TEST(UnitRuntimeBench, SgemmOnlyRunReportsTheYardstick) {
  vecset::sampling::RuntimeBenchOptions o;
  o.quick = true;
  o.skip_dit = true;
  o.skip_vae = true;
  o.sgemm_n = 256;
  const auto j = vecset::sampling::run_runtime_bench(o);
  EXPECT_EQ(j["sgemm_n"].get<int64_t>(), 256);
  EXPECT_GT(j["sgemm_gflops"].get<double>(), 0.1);
  EXPECT_GT(j["peak_rss_mb"].get<double>(), 1.0);
  EXPECT_GE(j["peak_rss_mb"].get<double>(), j["current_rss_mb"].get<double>() - 1.0);
  EXPECT_FALSE(j.contains("dit_forward_seconds"));
  EXPECT_GE(j["threads"].get<int>(), 1);
}

}  // namespace
