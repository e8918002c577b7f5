#include "geometry/fps.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <set>

#include "core/error.h"
#include "io/safetensors.h"

namespace {

using vecset::geometry::farthest_point_sampling;

// The reference kernel restated with tensor ops: squared distances summed over xyz, running
// minimum, argmax.
std::vector<int64_t> fps_with_tensor_ops(const torch::Tensor& y, int64_t k, int64_t start) {
  std::vector<int64_t> out{start};
  auto dist = (y - y[start]).pow(2).sum(1);
  for (int64_t i = 1; i < k; ++i) {
    int64_t argmax = dist.argmax().item<int64_t>();
    out.push_back(argmax);
    dist = torch::min(dist, (y - y[argmax]).pow(2).sum(1));
  }
  return out;
}

std::vector<float> to_vec(const torch::Tensor& t) {
  auto c = t.contiguous().to(torch::kFloat32);
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

TEST(UnitFps, MatchesTensorRestatementOfTheKernel) {
  torch::manual_seed(7);
  auto y = torch::rand({1003, 3}) * 2 - 1;  // not a multiple of the vector width
  auto xyz = to_vec(y);
  for (int64_t start : {0, 17, 1002}) {
    auto got = farthest_point_sampling(xyz.data(), 1003, 200, start);
    EXPECT_EQ(got, fps_with_tensor_ops(y, 200, start)) << "start " << start;
  }
}

TEST(UnitFps, BasicProperties) {
  torch::manual_seed(3);
  auto y = torch::randn({500, 3});
  auto xyz = to_vec(y);
  auto idx = farthest_point_sampling(xyz.data(), 500, 500, 5);
  ASSERT_EQ(idx.size(), 500u);
  EXPECT_EQ(idx[0], 5);
  // Selecting every point visits each exactly once.
  EXPECT_EQ(std::set<int64_t>(idx.begin(), idx.end()).size(), 500u);
  // The distance of each new point to the selected set never increases along the order.
  auto sel = y.index_select(0, torch::tensor(idx));
  double prev = 1e30;
  for (int64_t i = 1; i < 100; ++i) {
    double d = (sel.narrow(0, 0, i) - sel[i]).pow(2).sum(1).min().item<double>();
    EXPECT_LE(d, prev + 1e-6);
    prev = d;
  }
  // The second point is the farthest from the first.
  auto d0 = (y - y[5]).pow(2).sum(1);
  EXPECT_EQ(idx[1], d0.argmax().item<int64_t>());
}

TEST(UnitFps, EdgeCases) {
  const float pts[] = {0, 0, 0, 1, 0, 0, 0, 2, 0, 0, 0, 3};
  EXPECT_TRUE(farthest_point_sampling(pts, 4, 0).empty());
  EXPECT_EQ(farthest_point_sampling(pts, 4, 1, 2), std::vector<int64_t>{2});
  // From the origin: (0,0,3) is farthest, then (0,2,0) (distance^2 4 vs 1), then (1,0,0).
  EXPECT_EQ(farthest_point_sampling(pts, 4, 4), (std::vector<int64_t>{0, 3, 2, 1}));
  // Ties go to the lowest index; once every distance is 0 the kernel picks index 0 again.
  const float dup[] = {0, 0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0};
  EXPECT_EQ(farthest_point_sampling(dup, 4, 3), (std::vector<int64_t>{0, 1, 0}));
  EXPECT_THROW(farthest_point_sampling(pts, 4, 5), vecset::Error);
  EXPECT_THROW(farthest_point_sampling(pts, 4, 2, 4), vecset::Error);
}

TEST(ParityFps, ReproducesGoldenEncoderSelection) {
  const std::string path = std::string(VECSET_TEST_DATA) + "/golden/triposg/vae/cases.safetensors";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no golden data at " << path;
  vecset::io::SafeTensors st(path);
  auto surface = st.load("enc.surface");                       // [B, N, 6]
  auto choice = st.load("enc.rng_choice_idx", torch::kInt64);  // [4T]
  auto golden = st.load("enc.fps_idx", torch::kInt64);         // [B * T]
  const int64_t B = surface.size(0), M = choice.size(0), T = golden.size(0) / B;
  for (int64_t b = 0; b < B; ++b) {
    auto cand = surface[b].index_select(0, choice).narrow(1, 0, 3);  // [4T, 3]
    auto xyz = to_vec(cand);
    auto got = farthest_point_sampling(xyz.data(), M, T, 0);
    for (int64_t i = 0; i < T; ++i)
      EXPECT_EQ(got[i] + b * M, golden[b * T + i].item<int64_t>()) << "item " << b << " pos " << i;
  }
}

TEST(UnitFps, SpeedOf8192To2048IsReported) {
  torch::manual_seed(1);
  auto xyz = to_vec(torch::rand({8192, 3}));
  auto t0 = std::chrono::steady_clock::now();
  auto idx = farthest_point_sampling(xyz.data(), 8192, 2048);
  double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(idx.size(), 2048u);
  std::printf("[fps] 8192 -> 2048 points: %.2f ms\n", ms);
}

}  // namespace
