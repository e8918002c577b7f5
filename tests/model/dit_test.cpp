#include "model/dit.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>

#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "golden_util.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "model/golden.h"

namespace {

using namespace vecset::model;
using vecset::testing::expect_checks;
using vecset::testing::golden_dir;
using vecset::testing::have_golden;

const GoldenReport& dit_report() {
  static const GoldenReport r = run_golden_transformer(golden_dir());
  return r;
}

class ParityDit : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_golden()) GTEST_SKIP() << "no golden data in " << golden_dir();
  }
};

TEST_F(ParityDit, CaseATimeEmbedding) {
  expect_checks(dit_report(), "a.", "dit.temb");
}
TEST_F(ParityDit, CaseABlocksAndNorm) {
  expect_checks(dit_report(), "a.", "dit.blocks");
}
TEST_F(ParityDit, CaseAOutput) {
  expect_checks(dit_report(), "a.", "dit.output");
}
TEST_F(ParityDit, CaseAAttentionProbabilities) {
  expect_checks(dit_report(), "a.", "dit.probs");
}
TEST_F(ParityDit, CaseACfgNoisePrediction) {
  expect_checks(dit_report(), "a.", "dit.cfg");
}
TEST_F(ParityDit, CaseBAllTensors) {
  expect_checks(dit_report(), "b.", "dit.temb");
  expect_checks(dit_report(), "b.", "dit.blocks");
  expect_checks(dit_report(), "b.", "dit.output");
}
TEST_F(ParityDit, FourStepLoopWithGoldenSigmas) {
  expect_checks(dit_report(), "loop.", "dit.loop");
}

TEST_F(ParityDit, EveryTensorIsAnInputOrChecked) {
  const auto& r = dit_report();
  EXPECT_TRUE(r.unchecked.empty())
      << r.unchecked.size() << " unchecked, first " << (r.unchecked.empty() ? "" : r.unchecked[0]);
  // 5 blocks x (out, self mean, cross mean) x case a, plus the per-head block-0 maps.
  int probs = 0;
  for (const auto& c : r.checks) probs += c.group == "dit.probs";
  EXPECT_EQ(probs, 12);
  EXPECT_EQ(r.inputs.size(), 2u * 3u + 5u);  // a, b inputs; loop init, embeds, t, sigmas, g
}

// The DiT's output scaled by 1 + 2.2e-5 (proj_out's weight and bias): an error proportional to the
// values, as large as the LayerNorm/RMSNorm eps mistakes at the largest outputs (about 6.8e-5). The
// absolute tolerance of 5e-5 fails it; with the relative term of 1e-5 the check used to have, the
// same tensor passes (tolerance 5e-5 + 1e-5 |golden|).
TEST_F(ParityDit, AnEpsSizedErrorInTheOutputFailsWithoutARelativeTerm) {
  const double scale = 1 + 2.2e-5;
  const std::string dir = vecset::testing::tampered_golden_copy(
      "vecset_golden_dit_scaled", "transformer",
      {{"proj_out.weight", [&](torch::Tensor t) { return t * scale; }},
       {"proj_out.bias", [&](torch::Tensor t) { return t * scale; }}});
  auto find = [](const GoldenReport& r, const std::string& name) {
    for (const auto& c : r.checks)
      if (c.name == name) return c;
    ADD_FAILURE() << "no check " << name;
    return GoldenCheck{};
  };
  const GoldenCheck absolute = find(run_golden_transformer(dir), "a.output");
  EXPECT_FALSE(absolute.pass) << "max abs " << absolute.max_abs;
  EXPECT_GT(absolute.max_abs, 5e-5);
  EXPECT_LT(absolute.max_abs, 1.6e-4);
  GoldenOptions relative;
  relative.rtol = 1e-5;
  const GoldenCheck loose = find(run_golden_transformer(dir, relative), "a.output");
  EXPECT_TRUE(loose.pass) << "max abs " << loose.max_abs;
  // The untampered weights pass a.output with the absolute tolerance alone.
  EXPECT_TRUE(find(dit_report(), "a.output").pass);
  std::printf("a.output scaled by 1 + 2.2e-5: max abs %.3g (untampered %.3g)\n", absolute.max_abs,
              find(dit_report(), "a.output").max_abs);
}

// A small DiT: 2 heads of width 16, 4 latent channels, a 6-wide condition.
TripoSGDiTConfig small_dit_config(int64_t layers = 5) {
  TripoSGDiTConfig c;
  c.num_attention_heads = 2;
  c.width = 16;
  c.in_channels = 4;
  c.num_layers = layers;
  c.cross_attention_dim = 6;
  return c;
}

TEST(UnitDit, CondRowTapEqualsARunOnTheCondRowAlone) {
  torch::manual_seed(21);
  TripoSGDiT dit(small_dit_config(3));
  struct Keep : AttentionObserver {
    std::vector<AttentionTap> taps;
    void observe(const AttentionTap& t) override { taps.push_back(t); }
  } cfg, single;
  cfg.cond_batch_index = 1;
  torch::NoGradGuard ng;
  auto x = torch::randn({1, 5, 4});
  auto cond = torch::randn({1, 3, 6});
  auto t = torch::tensor({500.f});
  auto v2 = dit->forward(torch::cat({x, x}), t.expand({2}),
                         torch::cat({torch::zeros_like(cond), cond}), &cfg);
  auto v1 = dit->forward(x, t, cond, &single);
  EXPECT_TRUE(torch::allclose(v2[1], v1[0], 1e-5, 1e-6));
  ASSERT_EQ(cfg.taps.size(), 6u);  // 3 blocks x (self, cross)
  ASSERT_EQ(single.taps.size(), 6u);
  for (size_t i = 0; i < cfg.taps.size(); ++i) {
    EXPECT_EQ(cfg.taps[i].block, int(i / 2));
    EXPECT_EQ(cfg.taps[i].kind, i % 2 ? AttentionKind::kCross : AttentionKind::kSelf);
    EXPECT_EQ(cfg.taps[i].q.sizes(), (std::vector<int64_t>{1, 2, 6, 8}));  // 1 + N tokens
    EXPECT_TRUE(torch::allclose(cfg.taps[i].q, single.taps[i].q, 1e-5, 1e-6));
    EXPECT_TRUE(torch::allclose(cfg.taps[i].k, single.taps[i].k, 1e-5, 1e-6));
  }
  // The uncond row has an all-zero context: its cross-attention is uniform.
  Keep all;
  dit->forward(torch::cat({x, x}), t.expand({2}), torch::cat({torch::zeros_like(cond), cond}),
               &all);
  auto p = attention_probs(all.taps[1]);  // block 0 cross, [2, H, 6, 3]
  EXPECT_TRUE(torch::allclose(p[0], torch::full_like(p[0], 1.0 / 3), 1e-6, 1e-7));
}

TEST(UnitDit, TheConditionCacheGivesTheSameVelocityBitForBitAndFollowsTheWeights) {
  torch::manual_seed(22);
  TripoSGDiT plain(small_dit_config());
  torch::manual_seed(22);
  TripoSGDiT cached(small_dit_config());  // the same weights
  cached->set_context_cache(2);
  torch::NoGradGuard ng;
  auto x = torch::randn({2, 7, 4});
  auto t = torch::tensor({400.f, 400.f});
  auto c1 = torch::randn({2, 3, 6}), c2 = torch::randn({2, 3, 6}), c3 = torch::randn({2, 3, 6});
  // Misses, then hits for equal conditions given as new tensors (as the CFG batch is built).
  for (int round = 0; round < 2; ++round)
    for (const auto& c : {c1, c2, c1.clone()})
      EXPECT_TRUE(torch::equal(cached->forward(x, t, c), plain->forward(x, t, c)));
  EXPECT_EQ(cached->context_cache_misses(), 2);
  EXPECT_EQ(cached->context_cache_hits(), 4);
  // A third condition evicts the least recently used (c2, since c1 was used last).
  cached->forward(x, t, c3);
  EXPECT_TRUE(torch::equal(cached->forward(x, t, c1), plain->forward(x, t, c1)));
  EXPECT_EQ(cached->context_cache_misses(), 3);
  cached->forward(x, t, c2);
  EXPECT_EQ(cached->context_cache_misses(), 4);
  // Changed weights (an optimizer's in-place update) are never served stale keys.
  for (auto* m : {&plain, &cached}) (*m)->blocks[2]->attn2->to_k->weight.add_(0.25);
  EXPECT_TRUE(torch::equal(cached->forward(x, t, c2), plain->forward(x, t, c2)));
  EXPECT_EQ(cached->context_cache_misses(), 5);
  // A condition differing in one value is a miss.
  auto c4 = c2.clone();
  c4[1][2][5] += 1e-6f;
  EXPECT_TRUE(torch::equal(cached->forward(x, t, c4), plain->forward(x, t, c4)));
  EXPECT_EQ(cached->context_cache_misses(), 6);
  // Under autograd nothing is cached (training builds graphs through the projections).
  {
    torch::AutoGradMode on(true);
    cached->forward(x, t, c1);
  }
  EXPECT_EQ(cached->context_cache_misses() + cached->context_cache_hits(), 11);  // as before
}

// The unconditional row of a CFG batch (an all-zero condition) skips its cross-attention in bf16
// and gets to_out.0's bias: the velocity and every tap as attending every row, up to the matrix
// multiplies' rounding for fewer rows; fp32 attends every row (the same bits with it on or off).
TEST(UnitDit, LeavingOutTheZeroConditionRowsCrossAttentionKeepsTheVelocity) {
  torch::manual_seed(24);
  TripoSGDiT dit(small_dit_config());
  torch::NoGradGuard ng;
  for (auto& b : dit->blocks) b->attn2->to_out0->bias.normal_();  // a bias that is not zero
  struct Keep : AttentionObserver {
    std::vector<AttentionTap> taps;
    void observe(const AttentionTap& t) override { taps.push_back(t); }
  };
  auto x = torch::randn({2, 6, 4});
  auto t = torch::tensor({300.f, 300.f});
  auto cond = torch::randn({1, 3, 6});
  const auto zero = torch::zeros_like(cond);
  for (auto dtype : {torch::kFloat, torch::kBFloat16}) {
    dit->to(dtype);
    for (const auto& c0 : {torch::cat({zero, cond}), torch::cat({cond, zero}),
                           torch::cat({zero, zero}), torch::cat({cond, cond})}) {
      const auto c = c0.to(dtype);
      for (int64_t row : {int64_t(-2), int64_t(0), int64_t(1), int64_t(-1)}) {  // -2: none
        Keep on_taps, off_taps;
        on_taps.cond_batch_index = off_taps.cond_batch_index = row;
        dit->set_zero_row_shortcut(true);
        const int64_t before = dit->zero_rows_left_out();
        const auto on = dit->forward(x.to(dtype), t, c, row == -2 ? nullptr : &on_taps);
        // Left out: in bf16, each block's zero rows, unless the observer reads one or them all.
        const int64_t zeros = c.reshape({2, -1}).ne(0).any(1).logical_not().sum().item<int64_t>();
        const bool reads_zero_or_all = row == -1 || (row >= 0 && !c[row].ne(0).any().item<bool>());
        EXPECT_EQ(dit->zero_rows_left_out() - before,
                  dtype == torch::kFloat || reads_zero_or_all ? 0 : zeros * 5)
            << "row " << row;
        dit->set_zero_row_shortcut(false);
        const auto off = dit->forward(x.to(dtype), t, c, row == -2 ? nullptr : &off_taps);
        if (dtype == torch::kFloat) {
          EXPECT_TRUE(torch::equal(on, off)) << "row " << row;
        } else {
          const float scale = off.to(torch::kFloat).abs().max().item<float>();
          EXPECT_LE((on - off).to(torch::kFloat).abs().max().item<float>(), 0.02f * scale)
              << "row " << row;
        }
        ASSERT_EQ(on_taps.taps.size(), off_taps.taps.size());
        for (size_t i = 0; i < on_taps.taps.size(); ++i) {
          EXPECT_EQ(on_taps.taps[i].q.sizes(), off_taps.taps[i].q.sizes()) << i;
          EXPECT_TRUE(torch::allclose(on_taps.taps[i].q.to(torch::kFloat),
                                      off_taps.taps[i].q.to(torch::kFloat), 0.02, 0.02))
              << i;
        }
        EXPECT_EQ(on_taps.cond_batch_index, row);  // restored
      }
    }
  }
}

TEST(UnitDit, AnObserveOnlyForwardShowsTheSameTapsUpToItsLastBlock) {
  torch::manual_seed(23);
  TripoSGDiT dit(small_dit_config());
  struct Keep : AttentionObserver {
    std::vector<AttentionTap> taps;
    void observe(const AttentionTap& t) override { taps.push_back(t); }
  } full, partial;
  torch::NoGradGuard ng;
  auto x = torch::randn({1, 6, 4});
  auto t = torch::tensor({700.f});
  auto cond = torch::randn({1, 3, 6});
  dit->forward(x, t, cond, &full);
  dit->observe(x, t, cond, &partial, 2);
  ASSERT_EQ(full.taps.size(), 10u);
  ASSERT_EQ(partial.taps.size(), 6u);  // blocks 0, 1, 2
  for (size_t i = 0; i < partial.taps.size(); ++i) {
    EXPECT_EQ(partial.taps[i].block, full.taps[i].block);
    EXPECT_TRUE(torch::equal(partial.taps[i].q, full.taps[i].q)) << i;
    EXPECT_TRUE(torch::equal(partial.taps[i].k, full.taps[i].k)) << i;
  }
  vecset::testing::expect_error([&] { dit->observe(x, t, cond, nullptr, 2); },
                                vecset::ErrorCode::kUsage, "observer");
}

TEST(UnitDit, SkipsArePairedLastInFirstOut) {
  TripoSGDiTConfig c;
  c.num_attention_heads = 1;
  c.width = 4;
  c.in_channels = 2;
  c.num_layers = 7;
  c.cross_attention_dim = 2;
  TripoSGDiT dit(c);
  for (int i = 0; i < 7; ++i) EXPECT_EQ(bool(dit->blocks[i]->skip_linear), i > 3) << i;
  EXPECT_THROW(TripoSGDiTConfig::from_json({{"width", 8}}, "cfg.json"), vecset::Error);
  vecset::testing::expect_error(
      [] {
        TripoSGDiTConfig::from_json(
            {{"num_attention_heads", 2}, {"width", 8}, {"in_channels", 2}, {"num_layers", 2}},
            "cfg.json");
      },
      vecset::ErrorCode::kCorrupt, "cross_attention_dim");
}

// Full-size structure on the meta device: exactly the manifest's keys, shapes and count.
TEST(UnitDitStructure, ReleasedConfigMatchesTheManifestWithoutMemory) {
  const std::string p = golden_dir() + "/manifest-transformer.json";
  if (!std::filesystem::exists(p)) GTEST_SKIP() << "no " << p;
  auto m = vecset::fs::read_json(p, "manifest");
  auto cfg = TripoSGDiTConfig::from_json(m.at("config"), p);
  TripoSGDiT dit(cfg, torch::TensorOptions().device(torch::kMeta));
  auto ours = vecset::io::state_dict_shapes(*dit);
  const auto& tensors = m.at("tensors");
  ASSERT_EQ(ours.size(), tensors.size());
  for (size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].name, tensors[i].at("name").get<std::string>()) << i;
    EXPECT_EQ(ours[i].shape, tensors[i].at("shape").get<std::vector<int64_t>>()) << ours[i].name;
  }
  EXPECT_EQ(vecset::io::count_parameters(*dit), m.at("num_params").get<int64_t>());
  EXPECT_EQ(vecset::io::count_parameters(*dit), 1439556160);
  for (const auto& prm : dit->parameters()) EXPECT_TRUE(prm.is_meta());
}

}  // namespace
