#include "model/layers.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "io/state_dict.h"

namespace {

using namespace vecset::model;

std::vector<std::string> keys(const torch::nn::Module& m) {
  std::vector<std::string> k;
  for (const auto& s : vecset::io::state_dict_shapes(m)) k.push_back(s.name);
  return k;
}

TEST(UnitLayers, LinearKeysShapesAndAffineMap) {
  Linear lin(3, 2);
  EXPECT_EQ(keys(*lin), (std::vector<std::string>{"weight", "bias"}));
  EXPECT_EQ(lin->weight.sizes(), (std::vector<int64_t>{2, 3}));
  torch::NoGradGuard ng;
  lin->weight.copy_(torch::tensor({{1.f, 2.f, 3.f}, {0.f, -1.f, 0.5f}}));
  lin->bias.copy_(torch::tensor({0.25f, -1.f}));
  auto y = lin(torch::tensor({{1.f, 1.f, 2.f}}));
  EXPECT_FLOAT_EQ(y[0][0].item<float>(), 1 + 2 + 6 + 0.25f);
  EXPECT_FLOAT_EQ(y[0][1].item<float>(), -1 + 1 - 1.f);
  Linear nob(3, 2, false);
  EXPECT_EQ(keys(*nob), (std::vector<std::string>{"weight"}));
}

TEST(UnitLayers, NormsMatchTheirFormulas) {
  torch::NoGradGuard ng;
  auto x = torch::tensor({{1.f, 2.f, 4.f, -3.f}});
  LayerNorm ln(4);
  ln->weight.copy_(torch::tensor({1.f, 2.f, 0.5f, 1.f}));
  ln->bias.copy_(torch::tensor({0.f, 1.f, 0.f, -1.f}));
  auto mean = x.mean(-1, true);
  auto var = (x - mean).pow(2).mean(-1, true);  // biased
  auto want = (x - mean) / torch::sqrt(var + 1e-5) * ln->weight + ln->bias;
  EXPECT_TRUE(torch::allclose(ln(x), want, 1e-6, 1e-6));

  FP32LayerNorm fln(4);
  fln->weight.copy_(ln->weight);
  fln->bias.copy_(ln->bias);
  auto h = fln(x.to(torch::kFloat64));
  EXPECT_EQ(h.scalar_type(), torch::kFloat64);  // cast back to the input dtype
  EXPECT_TRUE(torch::allclose(h.to(torch::kFloat32), want, 1e-6, 1e-6));

  RMSNorm rms(2);
  rms->weight.copy_(torch::tensor({2.f, -1.f}));
  auto r = rms(torch::tensor({{3.f, 4.f}}));
  const double s = 1.0 / std::sqrt(12.5 + 1e-6);
  EXPECT_NEAR(r[0][0].item<double>(), 3 * s * 2, 1e-6);
  EXPECT_NEAR(r[0][1].item<double>(), -4 * s, 1e-6);
  EXPECT_EQ(keys(*rms), (std::vector<std::string>{"weight"}));
}

TEST(UnitLayers, FeedForwardKeysAndExactGelu) {
  FeedForward ff(4, 4);
  EXPECT_EQ(keys(*ff), (std::vector<std::string>{"net.0.proj.weight", "net.0.proj.bias",
                                                 "net.2.weight", "net.2.bias"}));
  EXPECT_EQ(ff->act->proj->weight.sizes(), (std::vector<int64_t>{16, 4}));
  torch::NoGradGuard ng;
  auto x = torch::randn({3, 4});
  auto u = ff->act->proj(x);
  auto gelu = 0.5 * u * (1 + torch::erf(u / std::sqrt(2.0)));  // erf, not tanh
  auto want = torch::linear(gelu, ff->out->weight, ff->out->bias);
  EXPECT_TRUE(torch::allclose(ff(x), want, 1e-5, 1e-6));
}

TEST(UnitLayers, FourierEmbedderLayoutIsCoordinateMajor) {
  FourierEmbedder emb(8, false);
  EXPECT_EQ(emb.out_dim(), 51);
  auto x = torch::tensor({{0.5f, -1.f, 0.125f}});
  auto e = emb.forward(x);
  ASSERT_EQ(e.sizes(), (std::vector<int64_t>{1, 51}));
  for (int c = 0; c < 3; ++c) {
    EXPECT_FLOAT_EQ(e[0][c].item<float>(), x[0][c].item<float>());
    for (int j = 0; j < 8; ++j) {
      const double a = x[0][c].item<double>() * std::pow(2.0, j);
      EXPECT_NEAR(e[0][3 + c * 8 + j].item<double>(), std::sin(a), 1e-5) << c << " " << j;
      EXPECT_NEAR(e[0][27 + c * 8 + j].item<double>(), std::cos(a), 1e-5) << c << " " << j;
    }
  }
  FourierEmbedder with_pi(2, true);
  EXPECT_NEAR(with_pi.frequencies()[1].item<double>(), 2 * M_PI, 1e-6);
  EXPECT_NEAR(with_pi.forward(torch::tensor({{0.25f, 0.f, 0.f}}))[0][3 + 1].item<double>(),
              std::sin(0.5 * M_PI), 1e-6);
}

TEST(UnitLayers, TimestepSinusoidIsSinFirstWithDivisorHalf) {
  auto e = timestep_sinusoid(torch::tensor({0.f, 1000.f}), 8);
  ASSERT_EQ(e.sizes(), (std::vector<int64_t>{2, 8}));
  for (int j = 0; j < 4; ++j) {
    EXPECT_FLOAT_EQ(e[0][j].item<float>(), 0.f);
    EXPECT_FLOAT_EQ(e[0][4 + j].item<float>(), 1.f);
    const double f = std::exp(-std::log(10000.0) * j / 4.0);
    EXPECT_NEAR(e[1][j].item<double>(), std::sin(1000.0 * f), 2e-4);
    EXPECT_NEAR(e[1][4 + j].item<double>(), std::cos(1000.0 * f), 2e-4);
  }
  TimestepEmbedding te(8, 32, 8);
  EXPECT_EQ(keys(*te), (std::vector<std::string>{"linear_1.weight", "linear_1.bias",
                                                 "linear_2.weight", "linear_2.bias"}));
}

TEST(UnitLayers, MetaDeviceParametersHoldNoMemory) {
  auto meta = torch::TensorOptions().device(torch::kMeta);
  Linear big(8192, 8192, true, meta);
  EXPECT_TRUE(big->weight.is_meta());
  EXPECT_EQ(big->weight.sizes(), (std::vector<int64_t>{8192, 8192}));
  EXPECT_EQ(vecset::io::count_parameters(*big), 8192 * 8192 + 8192);
}

TEST(UnitLayers, InitialisationFollowsTheSeed) {
  torch::manual_seed(11);
  Linear a(5, 3);
  torch::manual_seed(11);
  Linear b(5, 3);
  EXPECT_TRUE(torch::equal(a->weight, b->weight));
  EXPECT_LE(a->weight.abs().max().item<double>(), 1 / std::sqrt(5.0));
}

}  // namespace
