#include "model/vae.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <set>

#include "core/error.h"
#include "core/fs.h"
#include "golden_util.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "model/golden.h"

namespace {

using namespace vecset::model;
using vecset::testing::expect_checks;
using vecset::testing::golden_dir;
using vecset::testing::have_golden;

const GoldenReport& vae_report() {
  static const GoldenReport r = run_golden_vae(golden_dir());
  return r;
}

class ParityVae : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_golden()) GTEST_SKIP() << "no golden data in " << golden_dir();
  }
};

TEST_F(ParityVae, EncoderEmbeddingsAndQuerySelection) {
  expect_checks(vae_report(), "enc.", "vae.embed");
  expect_checks(vae_report(), "enc.", "vae.fps");
}
TEST_F(ParityVae, EncoderBlocks) {
  expect_checks(vae_report(), "enc.", "vae.encoder");
}
TEST_F(ParityVae, PosteriorAndSampleWithGoldenEps) {
  expect_checks(vae_report(), "enc.", "vae.posterior");
  expect_checks(vae_report(), "ae.latent", "vae.posterior");
}
TEST_F(ParityVae, EncoderAttentionProbabilities) {
  expect_checks(vae_report(), "enc.", "vae.probs");
}
TEST_F(ParityVae, DecoderFromRandomLatent) {
  expect_checks(vae_report(), "dec.", "vae.embed");
  expect_checks(vae_report(), "dec.", "vae.decoder");
  expect_checks(vae_report(), "dec.", "vae.probs");
  expect_checks(vae_report(), "dec.", "vae.logits");
}
TEST_F(ParityVae, AutoencodeDecoder) {
  expect_checks(vae_report(), "ae.", "vae.embed");
  expect_checks(vae_report(), "ae.", "vae.decoder");
  expect_checks(vae_report(), "ae.", "vae.probs");
  expect_checks(vae_report(), "ae.", "vae.logits");
}
TEST_F(ParityVae, EveryTensorIsAnInputOrChecked) {
  const auto& r = vae_report();
  EXPECT_TRUE(r.unchecked.empty())
      << r.unchecked.size() << " unchecked, first " << (r.unchecked.empty() ? "" : r.unchecked[0]);
  // enc: surface, candidates, eps; dec: latent, query_xyz; ae: query_xyz (its latent is checked).
  EXPECT_EQ(r.inputs.size(), 6u);
  EXPECT_EQ(r.checks.size() + r.inputs.size(), 49u);  // every tensor of the file
}

class UnitVaePaths : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!have_golden()) GTEST_SKIP() << "no golden data in " << golden_dir();
    vae_ = load_vae(ModelFolder(golden_dir()));
    vecset::io::SafeTensors st(golden_dir() + "/vae/cases.safetensors");
    latent_ = st.load("dec.latent");
    xyz_ = st.load("dec.query_xyz");
    surface_ = st.load("enc.surface");
  }
  TripoSGVAE vae_{nullptr};
  torch::Tensor latent_, xyz_, surface_;
};

TEST_F(UnitVaePaths, ChunkedDecodeEqualsSingleChunk) {
  torch::NoGradGuard ng;
  auto one = vae_->decode(latent_, xyz_, xyz_.size(1));
  auto chunked = vae_->decode(latent_, xyz_, 37);
  EXPECT_LT((one - chunked).abs().max().item<double>(), 1e-5);
  EXPECT_EQ(one.sizes(), (std::vector<int64_t>{2, 256, 1}));
}

TEST_F(UnitVaePaths, CachedKeysAndValuesEqualRecomputation) {
  torch::NoGradGuard ng;
  auto cache = vae_->prepare(latent_);
  auto first = vae_->query(cache, xyz_, 100);
  auto second = vae_->query(cache, xyz_.flip({1}), 100).flip({1});
  auto fresh = vae_->decode(latent_, xyz_, 100);
  EXPECT_TRUE(torch::equal(first, fresh));
  EXPECT_LT((second - fresh).abs().max().item<double>(), 1e-5);
  // The cache is the output of the self-attention stack and the cross block's keys/values.
  EXPECT_EQ(cache.kv_cache.sizes(), (std::vector<int64_t>{2, 64, 96}));
  EXPECT_EQ(cache.k.sizes(), (std::vector<int64_t>{2, 4, 64, 24}));
}

TEST_F(UnitVaePaths, AdaptiveKvKeepingEveryTokenIsTheQueryAndItsAnswersComeBackInOrder) {
  torch::NoGradGuard ng;
  auto cache = vae_->prepare(latent_);
  AdaptiveKv all;
  all.group = 100;
  for (double keep : {0.0, 1.0}) {
    all.keep = keep;
    EXPECT_TRUE(torch::equal(vae_->query_adaptive(cache, xyz_, all), vae_->query(cache, xyz_, 100)))
        << "keep " << keep;
  }
  // One group probed by every point: the selection does not depend on the points' order, so the
  // answers, scattered back to the input order, are the same for the reversed points.
  AdaptiveKv one;
  one.keep = 1.0 / 3.0;
  one.group = xyz_.size(1);
  one.probe_stride = 1;
  one.bins = 1;
  const auto a = vae_->query_adaptive(cache, xyz_, one);
  const auto b = vae_->query_adaptive(cache, xyz_.flip({1}), one).flip({1});
  EXPECT_LT((a - b).abs().max().item<double>(), 1e-5);
  // Sub-volumes of 32 points, a third of the 64 tokens: an approximation of the golden field
  // (random weights: attention spread over many tokens, the selection's worst case). The field's
  // error relative to its spread, stated in docs/benchmarks.md.
  AdaptiveKv third;
  third.keep = 1.0 / 3.0;
  third.group = 32;
  third.probe_stride = 4;
  const auto full = vae_->query(cache, xyz_, 100);
  const auto approx = vae_->query_adaptive(cache, xyz_, third);
  ASSERT_EQ(approx.sizes(), full.sizes());
  const double err = (approx - full).abs().max().item<double>();
  const double spread = (full.max() - full.min()).item<double>();
  std::printf("adaptive KV, a third of 64 tokens: max |field error| %.4g, field range %.4g\n", err,
              spread);
  EXPECT_TRUE(std::isfinite(err));
  EXPECT_GT(err, 0.0);
  EXPECT_LT(err, spread);
  EXPECT_THROW(vae_->query_adaptive(cache, xyz_, AdaptiveKv{1.5}), vecset::Error);
}

TEST_F(UnitVaePaths, SeededQuerySelectionIsDeterministicAndDistinct) {
  auto a = vae_->select_queries(surface_, 32, 123);
  auto b = vae_->select_queries(surface_, 32, 123);
  auto c = vae_->select_queries(surface_, 32, 124);
  EXPECT_TRUE(torch::equal(a, b));
  EXPECT_FALSE(torch::equal(a, c));
  ASSERT_EQ(a.sizes(), (std::vector<int64_t>{2, 32}));
  for (int64_t i = 0; i < 2; ++i) {
    auto v = a[i].contiguous();
    std::set<int64_t> s(v.data_ptr<int64_t>(), v.data_ptr<int64_t>() + 32);
    EXPECT_EQ(s.size(), 32u);  // 128 distinct candidates, FPS picks distinct points
    EXPECT_GE(*s.begin(), 0);
    EXPECT_LT(*s.rbegin(), 512);
  }
  // Fewer points than 4T: candidates drawn with replacement, still valid indices.
  auto small = surface_.narrow(1, 0, 100);
  auto d = vae_->select_queries(small, 32, 1);
  EXPECT_LT(d.max().item<int64_t>(), 100);
  torch::NoGradGuard ng;
  auto post = vae_->encode(surface_, a);
  EXPECT_EQ(post.mean.sizes(), (std::vector<int64_t>{2, 32, 8}));
  EXPECT_TRUE(torch::equal(post.sample(7), post.sample(7)));
  EXPECT_FALSE(torch::equal(post.sample(7), post.sample(8)));
  EXPECT_TRUE(torch::equal(post.mode(), post.mean));
}

TEST(UnitVae, PosteriorClampsLogvar) {
  auto m = torch::tensor({{1.f, 2.f, -50.f, 30.f}});
  auto p = Posterior::from_moments(m);
  EXPECT_FLOAT_EQ(p.logvar[0][0].item<float>(), -30.f);
  EXPECT_FLOAT_EQ(p.logvar[0][1].item<float>(), 20.f);
  EXPECT_NEAR(p.std[0][1].item<double>(), std::exp(10.0), 1.0);
  auto s = p.sample_with(torch::tensor({{1.f, -1.f}}));
  EXPECT_NEAR(s[0][0].item<double>(), 1 + std::exp(-15.0), 1e-6);
}

TEST(UnitVaeStructure, ReleasedConfigMatchesTheManifestWithoutMemory) {
  const std::string p = golden_dir() + "/manifest-vae.json";
  if (!std::filesystem::exists(p)) GTEST_SKIP() << "no " << p;
  auto m = vecset::fs::read_json(p, "manifest");
  auto cfg = TripoSGVAEConfig::from_json(m.at("config"), p);
  TripoSGVAE vae(cfg, torch::TensorOptions().device(torch::kMeta));
  auto ours = vecset::io::state_dict_shapes(*vae);
  const auto& tensors = m.at("tensors");
  ASSERT_EQ(ours.size(), tensors.size());
  for (size_t i = 0; i < ours.size(); ++i) {
    EXPECT_EQ(ours[i].name, tensors[i].at("name").get<std::string>()) << i;
    EXPECT_EQ(ours[i].shape, tensors[i].at("shape").get<std::vector<int64_t>>()) << ours[i].name;
  }
  EXPECT_EQ(vecset::io::count_parameters(*vae), 242662017);
  EXPECT_EQ(vecset::io::count_parameters(*vae), m.at("num_params").get<int64_t>());
  for (const auto& prm : vae->parameters()) EXPECT_TRUE(prm.is_meta());
  // The golden runner's structural check agrees.
  auto r = run_golden_manifests(golden_dir());
  ASSERT_EQ(r.checks.size(), 2u);
  for (const auto& c : r.checks) EXPECT_TRUE(c.pass) << c.file << ": " << c.note;
}

}  // namespace
