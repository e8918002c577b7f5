#include "model/dinov2.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <string>

#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "io/safetensors.h"
#include "io/state_dict.h"

namespace {
using vecset::model::Dinov2Config;
using vecset::model::Dinov2Model;
using vecset::model::PosInterpolation;

std::map<std::string, torch::Tensor> params_of(const torch::nn::Module& m) {
  std::map<std::string, torch::Tensor> out;
  for (const auto& p : m.named_parameters(true)) out[p.key()] = p.value();
  return out;
}

// The Hugging Face Dinov2Model key set, written out from its layout.
std::map<std::string, std::vector<int64_t>> hf_keys(const Dinov2Config& c) {
  const int64_t D = c.hidden_size, F = c.mlp_dim(), n = c.grid(), p = c.patch_size;
  std::map<std::string, std::vector<int64_t>> k = {
      {"embeddings.cls_token", {1, 1, D}},
      {"embeddings.mask_token", {1, D}},
      {"embeddings.position_embeddings", {1, 1 + n * n, D}},
      {"embeddings.patch_embeddings.projection.weight", {D, c.num_channels, p, p}},
      {"embeddings.patch_embeddings.projection.bias", {D}},
      {"layernorm.weight", {D}},
      {"layernorm.bias", {D}},
  };
  for (int64_t i = 0; i < c.num_hidden_layers; ++i) {
    const std::string L = "encoder.layer." + std::to_string(i) + ".";
    for (const char* n1 : {"norm1", "norm2"}) {
      k[L + n1 + ".weight"] = {D};
      k[L + n1 + ".bias"] = {D};
    }
    for (const char* q : {"query", "key", "value"}) {
      k[L + "attention.attention." + q + ".weight"] = {D, D};
      if (c.qkv_bias) k[L + "attention.attention." + q + ".bias"] = {D};
    }
    k[L + "attention.output.dense.weight"] = {D, D};
    k[L + "attention.output.dense.bias"] = {D};
    k[L + "layer_scale1.lambda1"] = {D};
    k[L + "layer_scale2.lambda1"] = {D};
    k[L + "mlp.fc1.weight"] = {F, D};
    k[L + "mlp.fc1.bias"] = {F};
    k[L + "mlp.fc2.weight"] = {D, F};
    k[L + "mlp.fc2.bias"] = {D};
  }
  return k;
}

Dinov2Config tiny_config() {
  Dinov2Config c;
  c.hidden_size = 32;
  c.num_hidden_layers = 2;
  c.num_attention_heads = 4;
  c.patch_size = 4;
  c.image_size = 20;  // 5 x 5 position table
  c.layerscale_value = 0.5;
  return c;
}

void randomize(torch::nn::Module& m, uint64_t seed) {
  torch::NoGradGuard ng;
  torch::manual_seed(seed);
  for (auto& p : m.named_parameters(true)) {
    auto& t = p.value();
    const bool norm = p.key().find("norm") != std::string::npos;
    if (norm && p.key().find("weight") != std::string::npos) {
      t.copy_(1.0 + 0.1 * torch::randn_like(t));
    } else {
      t.copy_(0.3 * torch::randn_like(t));
    }
  }
}

// PyTorch's bicubic resampling (cubic convolution, A = -0.75, align_corners=False, clamped taps)
// along one axis, written out with scalar loops: src = (dst + 0.5) * step - 0.5.
torch::Tensor cubic_axis(const torch::Tensor& x, int64_t axis, int64_t out, double step) {
  const double A = -0.75;
  auto w1 = [&](double t) { return ((A + 2) * t - (A + 3)) * t * t + 1; };
  auto w2 = [&](double t) { return ((A * t - 5 * A) * t + 8 * A) * t - 4 * A; };
  const int64_t in = x.size(axis);
  auto xm = x.movedim(axis, -1).contiguous();
  auto sizes = xm.sizes().vec();
  sizes.back() = out;
  auto y = torch::zeros(sizes, torch::kFloat64);
  for (int64_t o = 0; o < out; ++o) {
    const double src = (o + 0.5) * step - 0.5;
    const int64_t i0 = static_cast<int64_t>(std::floor(src));
    const double t = src - i0;
    const double w[4] = {w2(t + 1), w1(t), w1(1 - t), w2(2 - t)};
    auto acc = torch::zeros_like(y.select(-1, 0));
    for (int k = 0; k < 4; ++k) {
      const int64_t idx = std::min<int64_t>(std::max<int64_t>(i0 - 1 + k, 0), in - 1);
      acc += w[k] * xm.select(-1, idx).to(torch::kFloat64);
    }
    y.select(-1, o).copy_(acc);
  }
  return y.movedim(-1, axis);
}

// An independent DINOv2 forward with plain tensor ops and an explicit per-head softmax.
torch::Tensor reference_forward(const std::map<std::string, torch::Tensor>& P,
                                const Dinov2Config& c, const torch::Tensor& px,
                                PosInterpolation mode) {
  auto g = [&](const std::string& k) { return P.at(k).to(torch::kFloat64); };
  const int64_t D = c.hidden_size, p = c.patch_size, H = c.num_attention_heads, hd = D / H;
  const int64_t B = px.size(0), gh = px.size(2) / p, gw = px.size(3) / p, n = c.grid();
  auto x64 = px.to(torch::kFloat64);
  // Patch embedding as an explicit unfold + matmul.
  auto patches =
      x64.view({B, 3, gh, p, gw, p}).permute({0, 2, 4, 1, 3, 5}).reshape({B, gh * gw, -1});
  auto tok = torch::matmul(
                 patches, g("embeddings.patch_embeddings.projection.weight").reshape({D, -1}).t()) +
             g("embeddings.patch_embeddings.projection.bias");
  auto table = g("embeddings.position_embeddings");
  torch::Tensor pos = table;
  if (gh != n || gw != n) {
    auto grid = table.slice(1, 1).reshape({n, n, D});
    const double sh = mode == PosInterpolation::kSize ? double(n) / gh : double(n) / (gh + 0.1);
    const double sw = mode == PosInterpolation::kSize ? double(n) / gw : double(n) / (gw + 0.1);
    grid = cubic_axis(cubic_axis(grid, 0, gh, sh), 1, gw, sw);
    pos = torch::cat({table.slice(1, 0, 1), grid.reshape({1, gh * gw, D})}, 1);
  }
  auto x = torch::cat({g("embeddings.cls_token").expand({B, 1, D}), tok}, 1) + pos;
  auto ln = [&](const torch::Tensor& t, const std::string& k) {
    auto mu = t.mean(-1, true);
    auto var = (t - mu).pow(2).mean(-1, true);
    return (t - mu) / torch::sqrt(var + c.layer_norm_eps) * g(k + ".weight") + g(k + ".bias");
  };
  auto lin = [&](const torch::Tensor& t, const std::string& k) {
    return torch::matmul(t, g(k + ".weight").t()) + g(k + ".bias");
  };
  for (int64_t i = 0; i < c.num_hidden_layers; ++i) {
    const std::string L = "encoder.layer." + std::to_string(i) + ".";
    auto h = ln(x, L + "norm1");
    auto q = lin(h, L + "attention.attention.query");
    auto k = lin(h, L + "attention.attention.key");
    auto v = lin(h, L + "attention.attention.value");
    std::vector<torch::Tensor> heads;
    for (int64_t hh = 0; hh < H; ++hh) {
      auto qh = q.narrow(-1, hh * hd, hd), kh = k.narrow(-1, hh * hd, hd),
           vh = v.narrow(-1, hh * hd, hd);
      auto s = torch::matmul(qh, kh.transpose(1, 2)) / std::sqrt(double(hd));
      auto e = torch::exp(s - std::get<0>(s.max(-1, true)));
      heads.push_back(torch::matmul(e / e.sum(-1, true), vh));
    }
    auto a = lin(torch::cat(heads, -1), L + "attention.output.dense");
    x = x + a * g(L + "layer_scale1.lambda1");
    auto m = lin(ln(x, L + "norm2"), L + "mlp.fc1");
    m = 0.5 * m * (1 + torch::erf(m / std::sqrt(2.0)));
    x = x + lin(m, L + "mlp.fc2") * g(L + "layer_scale2.lambda1");
  }
  return ln(x, "layernorm");
}

TEST(UnitDinov2, LargeBuildsOnMetaWithTheHfKeySetAndCount) {
  Dinov2Model m(Dinov2Config::large(), torch::TensorOptions().device(torch::kMeta));
  EXPECT_EQ(vecset::io::count_parameters(*m), 304368640);
  const auto want = hf_keys(Dinov2Config::large());
  const auto got = vecset::io::state_dict_shapes(*m);
  ASSERT_EQ(got.size(), want.size());
  EXPECT_EQ(want.size(), 5u + 24u * 18u + 2u);  // 439 tensors
  for (const auto& ks : got) {
    auto it = want.find(ks.name);
    ASSERT_NE(it, want.end()) << "unexpected key " << ks.name;
    EXPECT_EQ(ks.shape, it->second) << ks.name;
  }
  EXPECT_EQ(got.front().name, "embeddings.cls_token");
  EXPECT_EQ(got.back().name, "layernorm.bias");
  EXPECT_EQ(m->embeddings->position_embeddings.size(1), 1370);
}

TEST(UnitDinov2, ConfigFromJson) {
  auto c = Dinov2Config::from_json(nlohmann::json::parse(R"({
    "architectures": ["Dinov2Model"], "hidden_act": "gelu", "hidden_size": 1024,
    "image_size": 518, "layer_norm_eps": 1e-06, "layerscale_value": 1.0, "mlp_ratio": 4,
    "model_type": "dinov2", "num_attention_heads": 16, "num_channels": 3,
    "num_hidden_layers": 24, "patch_size": 14, "qkv_bias": true, "use_swiglu_ffn": false})"));
  EXPECT_EQ(c.hidden_size, 1024);
  EXPECT_EQ(c.grid(), 37);
  EXPECT_EQ(c.mlp_dim(), 4096);
  EXPECT_DOUBLE_EQ(c.layer_norm_eps, 1e-6);
  auto code = [](const char* text) {
    return vecset::testing::code_of([&] { Dinov2Config::from_json(nlohmann::json::parse(text)); });
  };
  EXPECT_EQ(code(R"({"use_swiglu_ffn": true})"), vecset::ErrorCode::kUnsupported);
  EXPECT_EQ(code(R"({"hidden_act": "relu"})"), vecset::ErrorCode::kUnsupported);
  EXPECT_EQ(code(R"({"hidden_size": 1000})"), vecset::ErrorCode::kCorrupt);
  EXPECT_EQ(code(R"({"patch_size": "14"})"), vecset::ErrorCode::kCorrupt);
}

TEST(UnitDinov2, ForwardMatchesAPlainImplementationAtTheNativeGrid) {
  const auto c = tiny_config();
  Dinov2Model m(c);
  randomize(*m, 11);
  torch::NoGradGuard ng;
  auto px = torch::randn({2, 3, 20, 20});
  auto y = m->forward(px);
  ASSERT_EQ(y.sizes(), (std::vector<int64_t>{2, 26, 32}));
  auto ref = reference_forward(params_of(*m), c, px, PosInterpolation::kSize);
  EXPECT_LT((y.to(torch::kFloat64) - ref).abs().max().item<double>(), 2e-5);
  // Batch rows are independent.
  auto y1 = m->forward(px.slice(0, 1, 2));
  EXPECT_LT((y1 - y.slice(0, 1, 2)).abs().max().item<float>(), 1e-5f);
}

TEST(UnitDinov2, InterpolationVariantsMatchBicubicWrittenOut) {
  const auto c = tiny_config();
  Dinov2Model m(c);
  randomize(*m, 12);
  torch::NoGradGuard ng;
  // 32 x 24 pixels -> 8 x 6 patches, resampled from the 5 x 5 table.
  auto px = torch::randn({1, 3, 32, 24});
  for (auto mode : {PosInterpolation::kLegacyScaleFactor, PosInterpolation::kSize}) {
    m->pos_interpolation = mode;
    auto y = m->forward(px);
    ASSERT_EQ(y.sizes(), (std::vector<int64_t>{1, 1 + 48, 32}));
    auto ref = reference_forward(params_of(*m), c, px, mode);
    EXPECT_LT((y.to(torch::kFloat64) - ref).abs().max().item<double>(), 2e-5)
        << static_cast<int>(mode);
  }
  auto table = m->embeddings->position_embeddings;
  auto a =
      vecset::model::interpolate_pos_encoding(table, 8, 6, PosInterpolation::kLegacyScaleFactor);
  auto b = vecset::model::interpolate_pos_encoding(table, 8, 6, PosInterpolation::kSize);
  EXPECT_GT((a - b).abs().max().item<float>(), 1e-3f);                // the variants really differ
  EXPECT_TRUE(torch::equal(a.slice(1, 0, 1), table.slice(1, 0, 1)));  // CLS entry untouched
}

TEST(UnitDinov2, NoInterpolationAtTheNativeGrid) {
  auto table = torch::randn({1, 1 + 37 * 37, 8});
  for (auto mode : {PosInterpolation::kLegacyScaleFactor, PosInterpolation::kSize}) {
    auto same = vecset::model::interpolate_pos_encoding(table, 37, 37, mode);
    EXPECT_TRUE(torch::equal(same, table));
  }
  // The released setting: 224 px -> 16 x 16 patches from 37 x 37, 257 tokens.
  auto t16 =
      vecset::model::interpolate_pos_encoding(table, 16, 16, PosInterpolation::kLegacyScaleFactor);
  EXPECT_EQ(t16.sizes(), (std::vector<int64_t>{1, 257, 8}));
  // A constant table stays constant under both variants (bicubic weights sum to 1).
  auto ones = torch::ones({1, 1 + 37 * 37, 4});
  for (auto mode : {PosInterpolation::kLegacyScaleFactor, PosInterpolation::kSize}) {
    auto r = vecset::model::interpolate_pos_encoding(ones, 16, 16, mode);
    EXPECT_LT((r - 1).abs().max().item<float>(), 1e-5f);
  }
}

TEST(UnitDinov2, LoadsAnHfFolderStrictly) {
  namespace stdfs = std::filesystem;
  const auto dir = stdfs::temp_directory_path() / "vecset_dinov2_test";
  stdfs::create_directories(dir);
  const auto c = tiny_config();
  Dinov2Model src(c);
  randomize(*src, 13);
  nlohmann::json cfg = {{"hidden_size", c.hidden_size},
                        {"num_hidden_layers", c.num_hidden_layers},
                        {"num_attention_heads", c.num_attention_heads},
                        {"patch_size", c.patch_size},
                        {"image_size", c.image_size},
                        {"layerscale_value", c.layerscale_value},
                        {"model_type", "dinov2"}};
  vecset::fs::write_json_atomic((dir / "config.json").string(), cfg);
  vecset::io::save_safetensors((dir / "model.safetensors").string(), vecset::io::state_dict(*src));
  auto loaded = vecset::model::load_dinov2(dir.string());
  torch::NoGradGuard ng;
  auto px = torch::randn({1, 3, 20, 20});
  EXPECT_TRUE(torch::equal(loaded->forward(px), src->forward(px)));
  // A checkpoint without one tensor is refused, naming it.
  auto sd = vecset::io::state_dict(*src);
  sd.erase(
      std::remove_if(sd.begin(), sd.end(),
                     [](const auto& kv) { return kv.first == "encoder.layer.1.mlp.fc2.bias"; }),
      sd.end());
  vecset::io::save_safetensors((dir / "model.safetensors").string(), sd);
  vecset::testing::expect_error([&] { vecset::model::load_dinov2(dir.string()); },
                                vecset::ErrorCode::kCorrupt, "encoder.layer.1.mlp.fc2.bias");
  stdfs::remove_all(dir);
  EXPECT_THROW(vecset::model::load_dinov2(dir.string()), vecset::Error);
}

TEST(UnitDinov2, RejectsBadPixelShapes) {
  Dinov2Model m(tiny_config());
  torch::NoGradGuard ng;
  EXPECT_THROW(m->forward(torch::zeros({1, 3, 21, 20})), vecset::Error);
  EXPECT_THROW(m->forward(torch::zeros({1, 4, 20, 20})), vecset::Error);
  EXPECT_THROW(m->forward(torch::zeros({3, 20, 20})), vecset::Error);
}

// Reference outputs of the authors' implementation (facebookresearch/dinov2, run unmodified by
// scripts/golden/dinov2_reference.py), with weights under the Hugging Face names: see
// tests/data/golden/dinov2/README.md. Embeddings, every layer and the final LayerNorm, at the
// native grid, resampled up, down and to a non-square grid, in both interpolation variants.
struct Dinov2Case {
  const char* name;
  PosInterpolation mode;
};
constexpr Dinov2Case kDinov2Cases[] = {
    {"native", PosInterpolation::kLegacyScaleFactor},
    {"up_square", PosInterpolation::kLegacyScaleFactor},
    {"up_wide", PosInterpolation::kLegacyScaleFactor},
    {"down", PosInterpolation::kLegacyScaleFactor},
    {"size_wide", PosInterpolation::kSize},
};
// fp32 against the same code in fp64 differs by at most 1.7e-6 (reference_error_floor.json).
constexpr double kDinov2Tol = 1e-5;

std::string dinov2_reference_dir() {
  return std::string(VECSET_TEST_DATA) + "/golden/dinov2";
}

double max_abs(const torch::Tensor& a, const torch::Tensor& b) {
  EXPECT_EQ(a.sizes(), b.sizes());
  if (a.sizes() != b.sizes()) return INFINITY;
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

// The largest difference over one case's embeddings, layers and output, for `m` run in `mode`.
double worst_difference(Dinov2Model& m, const vecset::io::SafeTensors& cases,
                        const std::string& name, PosInterpolation mode) {
  torch::NoGradGuard ng;
  const auto px = cases.load(name + ".pixel_values");
  m->pos_interpolation = mode;
  auto h = m->embeddings->forward(px, mode);
  double worst = max_abs(h, cases.load(name + ".embeddings"));
  for (size_t i = 0; i < m->layers.size(); ++i) {
    h = m->layers[i]->forward(h);
    worst = std::max(worst, max_abs(h, cases.load(name + ".layer." + std::to_string(i))));
  }
  return std::max(worst, max_abs(m->forward(px), cases.load(name + ".last_hidden_state")));
}

TEST(ParityDinov2, EqualsTheAuthorsImplementationInEveryCase) {
  auto m = vecset::model::load_dinov2(dinov2_reference_dir());
  const vecset::io::SafeTensors cases(dinov2_reference_dir() + "/cases.safetensors");
  ASSERT_EQ(m->layers.size(), 2u);
  for (const auto& c : kDinov2Cases) {
    // The generator records which variant dinov2 ran (interpolate_offset 0.1 or 0).
    const auto meta = nlohmann::json::parse(cases.metadata().at(c.name));
    EXPECT_EQ(meta.at("interpolate_offset").get<double>() == 0.0, c.mode == PosInterpolation::kSize)
        << c.name;
    const double d = worst_difference(m, cases, c.name, c.mode);
    std::printf("[golden] dinov2 %-10s max abs %.3g\n", c.name, d);
    EXPECT_LT(d, kDinov2Tol) << c.name;
  }
}

// The comparison can fail: the other interpolation variant, or one layer's query and key
// swapped, put the output far outside the tolerance.
TEST(ParityDinov2, TheOtherInterpolationOrSwappedWeightsFail) {
  auto m = vecset::model::load_dinov2(dinov2_reference_dir());
  const vecset::io::SafeTensors cases(dinov2_reference_dir() + "/cases.safetensors");
  for (const char* name : {"up_square", "up_wide", "down"}) {
    const double d = worst_difference(m, cases, name, PosInterpolation::kSize);
    std::printf("[golden] dinov2 %-10s in the size variant: max abs %.3g\n", name, d);
    EXPECT_GT(d, 100 * kDinov2Tol) << name;
  }
  EXPECT_GT(worst_difference(m, cases, "size_wide", PosInterpolation::kLegacyScaleFactor),
            100 * kDinov2Tol);
  // At the native grid neither variant resamples, so both agree with the reference there.
  EXPECT_LT(worst_difference(m, cases, "native", PosInterpolation::kSize), kDinov2Tol);
  {
    torch::NoGradGuard ng;
    auto q = m->layers[1]->query->weight.clone();
    m->layers[1]->query->weight.copy_(m->layers[1]->key->weight);
    m->layers[1]->key->weight.copy_(q);
  }
  const double swapped = worst_difference(m, cases, "native", PosInterpolation::kLegacyScaleFactor);
  std::printf("[golden] dinov2 native     with layer 1's query and key swapped: %.3g\n", swapped);
  EXPECT_GT(swapped, 100 * kDinov2Tol);
}

}  // namespace
