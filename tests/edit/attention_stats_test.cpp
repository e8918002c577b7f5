#include "edit/attention_stats.h"

#include <gtest/gtest.h>

#include "core/error.h"
#include "edit/selection.h"

namespace {
using namespace vecset;
using edit::CrossStatsObserver;
using edit::SelfMassObserver;
using model::AttentionKind;
using model::AttentionSite;
using model::AttentionTap;

AttentionTap make_tap(AttentionKind kind, int64_t H, int64_t L, int64_t M, int64_t d, int block) {
  AttentionTap t;
  t.site = AttentionSite::kTransformer;
  t.kind = kind;
  t.block = block;
  t.q = torch::randn({1, H, L, d}) * 1.5;
  t.k = torch::randn({1, H, kind == AttentionKind::kSelf ? L : M, d}) * 1.5;
  t.v = torch::randn_like(t.k);
  t.scale = 1.0 / std::sqrt(static_cast<double>(d));
  return t;
}

TEST(UnitAttentionStats, CrossStatisticsEqualExplicitMaps) {
  torch::manual_seed(3);
  const int64_t H = 4, N = 37, P = 16, d = 8;
  auto mask = torch::zeros({P});
  mask.index_put_({torch::tensor({1, 2, 5, 6, 9})}, 1.0);
  CrossStatsObserver obs(mask, {}, 1e-7);
  auto tap = make_tap(AttentionKind::kCross, H, N + 1, P + 1, d, 3);
  obs.set_step(2);
  obs.observe(tap);
  ASSERT_EQ(obs.stats().size(), 1u);
  const auto& s = obs.stats()[0];
  EXPECT_EQ(s.step, 2);
  EXPECT_EQ(s.block, 3);
  // Independent computation from the explicit head-averaged map.
  auto A =
      model::attention_probs_mean(tap)[0].slice(0, 1).slice(1, 1).to(torch::kFloat64);  // [N, P]
  auto m = A.mean(0);
  auto terms = A * ((A + 1e-7).log() - (m + 1e-7).log());
  auto mask64 = mask.to(torch::kFloat64);
  EXPECT_NEAR(s.layer_kl, terms.sum().item<double>() / N, 1e-5);
  EXPECT_LT((s.mask_mass.to(torch::kFloat64) - A.matmul(mask64)).abs().max().item<double>(), 1e-5);
  EXPECT_LT((s.mask_kl.to(torch::kFloat64) - terms.matmul(mask64)).abs().max().item<double>(),
            1e-5);
  // Rows lose the CLS column's share, so masses are below 1.
  EXPECT_LT(s.mask_mass.max().item<double>(), 1.0);
  // Two values per token are kept; the explicit head-averaged map would be (N + 1) x (P + 1).
  EXPECT_EQ(obs.bytes(), 2 * N * 4 + 16);
  EXPECT_EQ(obs.explicit_bytes(), (N + 1) * (P + 1) * 4);
}

TEST(UnitAttentionStats, SelfMassEqualsExplicitMapsAndStreamsInChunks) {
  torch::manual_seed(4);
  const int64_t H = 3, N = 50, d = 8;
  std::vector<int64_t> ref = {0, 7, 8, 30, 49};
  auto tap = make_tap(AttentionKind::kSelf, H, N + 1, 0, d, 1);
  auto P = model::attention_probs_mean(tap)[0].to(torch::kFloat64);  // [L, L]
  auto cols = torch::tensor(ref) + 1;
  auto expect = P.slice(0, 1).index_select(1, cols).mean(1);
  for (int64_t chunk : {7, 512}) {
    auto got = edit::self_mass_mean(tap, cols, chunk).to(torch::kFloat64);
    EXPECT_LT((got - expect).abs().max().item<double>(), 1e-6) << "chunk " << chunk;
  }
  SelfMassObserver obs(ref);
  obs.observe(tap);
  // A cross tap is ignored by the self observer.
  obs.observe(make_tap(AttentionKind::kCross, H, N + 1, 9, d, 1));
  ASSERT_EQ(obs.stats().size(), 1u);
  EXPECT_LT((obs.stats()[0].mass.to(torch::kFloat64) - expect).abs().max().item<double>(), 1e-6);
  EXPECT_EQ(obs.bytes(), N * 4 + 8);
  // Kept: one value per token. An explicit map of the same observation: (N + 1)^2 floats.
  EXPECT_EQ(obs.explicit_bytes(), (N + 1) * (N + 1) * 4);
}

TEST(UnitAttentionStats, ObservePlanSkipsUnwantedBlocks) {
  CrossStatsObserver obs(torch::ones({4}), edit::ObservePlan{{1, 2}});
  for (int b = 0; b < 4; ++b) obs.observe(make_tap(AttentionKind::kCross, 2, 6, 5, 4, b));
  ASSERT_EQ(obs.stats().size(), 2u);
  EXPECT_EQ(obs.stats()[0].block, 1);
  EXPECT_EQ(obs.stats()[1].block, 2);
}

TEST(UnitAttentionStats, MaskOfWrongSizeIsAShapeError) {
  CrossStatsObserver obs(torch::ones({5}));
  EXPECT_THROW(obs.observe(make_tap(AttentionKind::kCross, 2, 6, 5, 4, 0)), vecset::Error);
}

// Hand-built statistics: tokens 0..9, the mask-aligned ones are 2, 3 and 7.
std::vector<edit::CrossStats> toy_cross_stats() {
  std::vector<edit::CrossStats> v;
  for (int step = 0; step < 2; ++step)
    for (int block = 0; block < 3; ++block) {
      edit::CrossStats s;
      s.step = step;
      s.block = block;
      s.layer_kl = block == 1 ? 2.0 : 0.5 + 0.1 * block;  // block 1 is the sharpest
      s.mask_mass = torch::full({10}, 0.01);
      s.mask_kl = torch::full({10}, -0.01);
      if (block == 1) {
        s.mask_mass.index_put_({torch::tensor({2, 3, 7})}, 0.5);
        s.mask_kl.index_put_({torch::tensor({2, 3, 7})}, 0.4);
      } else {
        s.mask_mass.index_put_({torch::tensor({0})}, 0.9);  // noise in uninformative blocks
        s.mask_kl.index_put_({torch::tensor({0})}, 0.9);
      }
      v.push_back(s);
    }
  return v;
}

TEST(UnitSelection, SeedingUsesTheSharpestBlocksOnly) {
  auto stats = toy_cross_stats();
  edit::SeedingParams p;
  p.top_k_layers = 1;
  for (auto rule : {edit::SelectionRule::kOfficial, edit::SelectionRule::kPaper}) {
    p.rule = rule;
    auto r = edit::token_seeding(stats, p);
    EXPECT_EQ(r.tokens, (edit::TokenSet{2, 3, 7})) << static_cast<int>(rule);
    for (const auto& layers : r.layers_per_step) EXPECT_EQ(layers, std::vector<int>{1});
  }
  // With all blocks, the noisy token 0 enters.
  p.top_k_layers = 3;
  p.rule = edit::SelectionRule::kOfficial;
  auto r = edit::token_seeding(stats, p);
  EXPECT_TRUE(std::binary_search(r.tokens.begin(), r.tokens.end(), 0));
}

TEST(UnitSelection, ThresholdRules) {
  auto s = torch::tensor({1.0, 2.0, 3.0, 4.0, 10.0});
  // Top 20% of 5 = 1 score (10), times 0.5.
  EXPECT_DOUBLE_EQ(edit::top_fraction_threshold(s, 0.2, 0.5), 5.0);
  // Top 40% = {10, 4}: mean 7.
  EXPECT_DOUBLE_EQ(edit::top_fraction_threshold(s, 0.4, 1.0), 7.0);
  // Bottom p of the reference {1, 3, 4}: p = 0.5 -> floor(1.5) = 1 -> score of token 0.
  EXPECT_DOUBLE_EQ(edit::bottom_p_threshold(s, {0, 2, 3}, 0.5), 1.0);
  EXPECT_DOUBLE_EQ(edit::bottom_p_threshold(s, {2, 3, 4}, 0.7), 3.5);
}

TEST(UnitSelection, OfficialGatingKeepsTokensAtLeastAsCoupledAsTheWeakReference) {
  edit::SelfStats st;
  st.mass = torch::tensor({0.9f, 0.8f, 0.1f, 0.6f, 0.05f, 0.7f});
  edit::GatingParams p;
  p.cut_off_p = 0.5;  // reference {0, 1, 3}: bottom floor(1.5)=1 -> 0.6
  auto r = edit::token_gating({st}, {0, 1, 3}, p);
  EXPECT_DOUBLE_EQ(r.threshold, 0.6000000238418579);
  EXPECT_EQ(r.tokens, (edit::TokenSet{0, 1, 3, 5}));  // 5 joins (expansion), 2 and 4 do not
}

TEST(UnitSelection, SetAlgebra) {
  edit::TokenSet a{1, 2, 3, 5}, b{2, 5, 8};
  EXPECT_EQ(edit::set_difference(a, b), (edit::TokenSet{1, 3}));
  EXPECT_EQ(edit::set_union(a, b), (edit::TokenSet{1, 2, 3, 5, 8}));
  EXPECT_EQ(edit::set_intersection(a, b), (edit::TokenSet{2, 5}));
  EXPECT_EQ(edit::complement(a, 7), (edit::TokenSet{0, 4, 6}));
  EXPECT_EQ(edit::to_token_set(torch::tensor({false, true, true})), (edit::TokenSet{1, 2}));
}

}  // namespace
