#include "model/attention.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>

#include "core/error.h"
#include "io/state_dict.h"

namespace {

using namespace vecset::model;

void randomise(torch::nn::Module& m, double scale = 1.0) {
  torch::NoGradGuard ng;
  for (auto& p : m.parameters()) p.copy_(torch::randn_like(p) * scale);
}

torch::Tensor rms(const torch::Tensor& x, const torch::Tensor& w) {
  return x / torch::sqrt(x.pow(2).mean(-1, true) + 1e-6) * w;
}

// Written from the spec's row formula: head h of W_qkv = cat(Wq, Wk, Wv) uses rows
// [3d h, 3d h + d) for Q, [3d h + d, 3d h + 2d) for K and [3d h + 2d, 3d (h + 1)) for V
// (cross: Q rows [d h, d (h + 1)) of Wq, K/V rows [2d h, 2d h + d) / [2d h + d, 2d (h + 1)) of
// cat(Wk, Wv)). In float64, one head at a time. keep > 0: each head attends over the `keep` keys
// whose scores, averaged over the queries 0, stride, 2 stride, ..., are highest (FlashVDM).
torch::Tensor naive_attention(AttentionImpl& a, const torch::Tensor& x, const torch::Tensor& ctx,
                              int64_t keep = 0, int64_t stride = 1) {
  auto D = [](const torch::Tensor& t) { return t.detach().to(torch::kFloat64); };
  const int64_t H = a.heads(), d = a.head_dim();
  auto xd = D(x);
  std::vector<torch::Tensor> heads;
  for (int64_t h = 0; h < H; ++h) {
    torch::Tensor Wq, Wk, Wv, c;
    if (!ctx.defined()) {
      auto W = torch::cat({D(a.to_q->weight), D(a.to_k->weight), D(a.to_v->weight)}, 0);
      Wq = W.slice(0, 3 * d * h, 3 * d * h + d);
      Wk = W.slice(0, 3 * d * h + d, 3 * d * h + 2 * d);
      Wv = W.slice(0, 3 * d * h + 2 * d, 3 * d * (h + 1));
      c = xd;
    } else {
      Wq = D(a.to_q->weight).slice(0, d * h, d * (h + 1));
      auto W = torch::cat({D(a.to_k->weight), D(a.to_v->weight)}, 0);
      Wk = W.slice(0, 2 * d * h, 2 * d * h + d);
      Wv = W.slice(0, 2 * d * h + d, 2 * d * (h + 1));
      c = D(ctx);
      if (a.norm_cross)
        c = torch::layer_norm(c, {c.size(-1)}, D(a.norm_cross->weight), D(a.norm_cross->bias),
                              1e-5);
    }
    auto q = xd.matmul(Wq.t()), k = c.matmul(Wk.t()), v = c.matmul(Wv.t());
    if (a.norm_q) {
      q = rms(q, D(a.norm_q->weight));
      k = rms(k, D(a.norm_k->weight));
    }
    if (keep > 0) {  // one batch item
      auto score = q.slice(-2, 0, q.size(-2), stride).matmul(k.transpose(-2, -1)).mean(-2);
      auto idx = std::get<1>(score.topk(keep, -1)).reshape({-1});
      k = k.index_select(-2, idx);
      v = v.index_select(-2, idx);
    }
    auto p = torch::softmax(q.matmul(k.transpose(-2, -1)) / std::sqrt(double(d)), -1);
    heads.push_back(p.matmul(v));
  }
  return torch::linear(torch::cat(heads, -1), D(a.to_out0->weight), D(a.to_out0->bias));
}

struct Recorder : AttentionObserver {
  std::vector<AttentionTap> taps;
  void observe(const AttentionTap& t) override { taps.push_back(t); }
};

TEST(UnitAttention, SelfAttentionUsesTheInterleavedSplit) {
  torch::manual_seed(5);
  AttentionOptions o;
  o.query_dim = 12;
  o.heads = 3;
  o.qk_norm = true;
  Attention a(o);
  randomise(*a, 0.5);
  auto x = torch::randn({2, 7, 12});
  torch::NoGradGuard ng;
  auto got = a(x).to(torch::kFloat64);
  auto want = naive_attention(*a, x, {});
  EXPECT_LT((got - want).abs().max().item<double>(), 1e-5);
  // The standard contiguous split gives something else (the test can tell them apart).
  auto q = a->to_q(x).view({2, 7, 3, 4}).transpose(1, 2);
  auto k = a->to_k(x).view({2, 7, 3, 4}).transpose(1, 2);
  auto v = a->to_v(x).view({2, 7, 3, 4}).transpose(1, 2);
  auto std_split = a->to_out0(
      scaled_dot_product(a->norm_q(q), a->norm_k(k), v, 0.5).transpose(1, 2).reshape({2, 7, 12}));
  EXPECT_GT((std_split.to(torch::kFloat64) - want).abs().max().item<double>(), 1e-2);
}

TEST(UnitAttention, CrossAttentionSplitsOnlyKeysAndValuesInterleaved) {
  torch::manual_seed(6);
  for (bool norm_cross : {false, true}) {
    AttentionOptions o;
    o.query_dim = 8;
    o.heads = 2;
    o.context_dim = 6;
    o.qk_norm = !norm_cross;
    o.norm_cross = norm_cross;
    Attention a(o);
    randomise(*a, 0.5);
    auto x = torch::randn({2, 5, 8}), ctx = torch::randn({2, 9, 6});
    torch::NoGradGuard ng;
    auto got = a(x, ctx).to(torch::kFloat64);
    EXPECT_LT((got - naive_attention(*a, x, ctx)).abs().max().item<double>(), 1e-5)
        << "norm_cross " << norm_cross;
    // Precomputed keys/values give the same result.
    EXPECT_TRUE(torch::allclose(a->attend(x, a->project_kv(ctx)), a(x, ctx), 1e-6, 1e-7));
  }
}

TEST(UnitAttention, AKeySelectionAttendsOverEachHeadsBestKeysByTheProbeQueriesMeanScore) {
  torch::manual_seed(8);
  AttentionOptions o;
  o.query_dim = 16;
  o.heads = 4;
  o.context_dim = 16;
  o.qk_norm = true;
  o.norm_cross = true;
  Attention a(o);
  randomise(*a, 0.5);
  auto x = torch::randn({1, 41, 16}), ctx = torch::randn({1, 30, 16});
  torch::NoGradGuard ng;
  const auto kv = a->project_kv(ctx);
  for (int64_t stride : {1, 10}) {
    const auto got = a->attend(x, kv, {}, KeySelection{10, stride}).to(torch::kFloat64);
    const auto want = naive_attention(*a, x, ctx, 10, stride);
    EXPECT_LT((got - want).abs().max().item<double>(), 1e-5) << "stride " << stride;
    // It is an approximation: the full attention differs.
    EXPECT_GT((got - naive_attention(*a, x, ctx)).abs().max().item<double>(), 1e-3);
  }
  // Keeping every key (or more) is the full attention, bit for bit.
  for (int64_t keep : {0, 30, 31})
    EXPECT_TRUE(torch::equal(a->attend(x, kv, {}, KeySelection{keep, 7}), a->attend(x, kv)))
        << "keep " << keep;
  EXPECT_THROW(a->attend(x, kv, {}, KeySelection{5, 0}), vecset::Error);
}

TEST(UnitAttention, KeysFollowTheDiffusersRegistrationOrder) {
  AttentionOptions o;
  o.query_dim = 8;
  o.heads = 2;
  o.context_dim = 4;
  o.qk_norm = true;
  o.norm_cross = true;
  Attention a(o);
  std::vector<std::string> names;
  for (const auto& s : vecset::io::state_dict_shapes(*a)) names.push_back(s.name);
  EXPECT_EQ(names, (std::vector<std::string>{"norm_q.weight", "norm_k.weight", "norm_cross.weight",
                                             "norm_cross.bias", "to_q.weight", "to_k.weight",
                                             "to_v.weight", "to_out.0.weight", "to_out.0.bias"}));
  EXPECT_EQ(a->to_k->weight.sizes(), (std::vector<int64_t>{8, 4}));
  EXPECT_EQ(a->norm_q->weight.sizes(), (std::vector<int64_t>{4}));
}

TEST(UnitAttention, ObserverSeesPerHeadQueriesAndKeysAndTheCondRow) {
  torch::manual_seed(8);
  AttentionOptions o;
  o.query_dim = 8;
  o.heads = 2;
  o.qk_norm = true;
  Attention a(o);
  randomise(*a, 0.5);
  auto x = torch::randn({2, 6, 8});
  torch::NoGradGuard ng;
  Recorder all, cond;
  cond.cond_batch_index = 1;
  auto y0 = a(x);
  auto y1 = a->forward(x, torch::Tensor(), TapPoint{&all, AttentionSite::kVaeDecoder, 3});
  a->forward(x, torch::Tensor(), TapPoint{&cond, AttentionSite::kTransformer, 4});
  EXPECT_TRUE(torch::equal(y0, y1));  // observing does not change the output
  ASSERT_EQ(all.taps.size(), 1u);
  const auto& t = all.taps[0];
  EXPECT_EQ(t.site, AttentionSite::kVaeDecoder);
  EXPECT_EQ(t.block, 3);
  EXPECT_EQ(t.kind, AttentionKind::kSelf);
  EXPECT_EQ(t.q.sizes(), (std::vector<int64_t>{2, 2, 6, 4}));
  EXPECT_DOUBLE_EQ(t.scale, 0.5);
  ASSERT_EQ(cond.taps.size(), 1u);
  EXPECT_EQ(cond.taps[0].q.size(0), 1);
  EXPECT_TRUE(torch::equal(cond.taps[0].k[0], t.k[1]));
  // Explicit probabilities: rows sum to 1, the mean is over heads, and P v reproduces the output.
  auto p = attention_probs(t);  // [2, 2, 6, 6]
  EXPECT_TRUE(torch::allclose(p.sum(-1), torch::ones({2, 2, 6}), 1e-5, 1e-6));
  EXPECT_TRUE(torch::allclose(attention_probs_mean(t), p.mean(1), 1e-6, 1e-7));
  auto explicit_out = a->to_out0(p.matmul(t.v).transpose(1, 2).reshape({2, 6, 8}));
  EXPECT_TRUE(torch::allclose(explicit_out, y0, 1e-5, 1e-6));
  // A batch row that does not exist is an error.
  Recorder bad;
  bad.cond_batch_index = 2;
  EXPECT_THROW(a->forward(x, torch::Tensor(), TapPoint{&bad}), vecset::Error);
}

TEST(UnitAttention, ChunkedCoreEqualsOneShot) {
  torch::manual_seed(9);
  auto q = torch::randn({2, 3, 50, 8}), k = torch::randn({2, 3, 40, 8}),
       v = torch::randn({2, 3, 40, 8});
  auto full = scaled_dot_product(q, k, v, 0.35);
  auto chunked = scaled_dot_product(q, k, v, 0.35, /*max_scores=*/2 * 3 * 40 * 7);
  // Chunks change the GEMMs' row counts, so BLAS kernels may round differently (AVX-512 OpenBLAS:
  // 3e-7 at most here): a few float ulps, not a bitwise match.
  EXPECT_TRUE(torch::allclose(full, chunked, 1e-6, 1e-6))
      << (full - chunked).abs().max().item<float>();
  auto ref = torch::softmax(q.matmul(k.transpose(-2, -1)) * 0.35, -1).matmul(v);
  EXPECT_TRUE(torch::allclose(full, ref, 1e-5, 1e-6));
}

}  // namespace
