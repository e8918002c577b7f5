#include "edit/vecset_edit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "expect_error.h"
#include "sampling/sampler.h"

namespace {
using namespace vecset;

struct TinySetup {
  model::TripoSGDiT dit{nullptr};
  sampling::RectifiedFlowScheduler scheduler;
  torch::Tensor V, cond_s, cond_e, mask;
  TinySetup() {
    torch::manual_seed(11);
    model::TripoSGDiTConfig cfg;
    cfg.num_attention_heads = 2;
    cfg.width = 32;
    cfg.in_channels = 4;
    cfg.num_layers = 3;
    cfg.cross_attention_dim = 16;
    dit = model::TripoSGDiT(cfg);
    dit->eval();
    V = torch::randn({1, 24, 4});
    cond_s = torch::randn({1, 10, 16});  // CLS + 9 patches (3x3)
    cond_e = torch::randn({1, 10, 16});
    mask = torch::zeros({9});
    mask.index_put_({torch::tensor({0, 1, 3})}, 1.0);
  }
  edit::EditParams params(edit::Preset preset) const {
    auto p = edit::EditParams::preset_params(preset, 3);
    p.num_steps = 10;
    p.pruning_step = 1;
    p.max_editable_fraction = 1.0;
    return p;
  }
};

TEST(UnitVecsetEdit, PreservedTokensComeBackExactlyAndSeedIsDeterministic) {
  TinySetup s;
  for (auto preset : {edit::Preset::kOfficial, edit::Preset::kPaper}) {
    auto p = s.params(preset);
    auto r1 = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
    auto r2 = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
    ASSERT_FALSE(r1.editable.empty());
    EXPECT_TRUE(torch::equal(r1.latents, r2.latents)) << edit::preset_name(preset);
    const int64_t nP = static_cast<int64_t>(r1.preserved.size());
    EXPECT_EQ(nP + static_cast<int64_t>(r1.editable.size()), 24);
    // RePaint ends on the clean preserved tokens (eq. repaint at t = 0).
    auto kept = s.V.index_select(1, torch::tensor(r1.preserved));
    EXPECT_TRUE(torch::equal(r1.latents.slice(1, 0, nP), kept)) << edit::preset_name(preset);
    // Token count: preserved + duplicated editable - pruned.
    EXPECT_EQ(r1.latents.size(1),
              nP + p.duplicate_editable * static_cast<int64_t>(r1.editable.size()) - r1.pruned);
    // Seeds are a subset of the token range and the report counts them.
    auto rep = r1.report();
    EXPECT_EQ(rep["tokens"]["editable"].get<size_t>(), r1.editable.size());
    EXPECT_GT(rep["dit_forwards"].get<int>(), 0);
  }
}

TEST(UnitVecsetEdit, DifferentSeedsGiveDifferentEdits) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  auto a = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
  p.edit_seed = 43;
  auto b = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
  const int64_t nP = static_cast<int64_t>(a.preserved.size());
  ASSERT_EQ(a.editable, b.editable);  // selection does not use the edit seed
  EXPECT_FALSE(torch::allclose(a.latents.slice(1, nP, nP + 1), b.latents.slice(1, nP, nP + 1)));
}

TEST(UnitVecsetEdit, ForwardCountMatchesThePlan) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  p.use_pruning = false;
  auto r = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
  // seeding: 10 - int(10 - 5) = 5 steps; gating: 2 steps; edit: 9 steps.
  EXPECT_EQ(r.dit_forwards, 5 + 2 + 9);
  p.use_pruning = true;  // + one cond-only forward to gate V_cond
  auto q = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p);
  EXPECT_EQ(q.dit_forwards, 5 + 2 + 9 + (q.pruning_condition.empty() ? 0 : 1));
}

TEST(UnitVecsetEdit, OracleOverrideSkipsSelection) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  p.use_pruning = false;
  p.duplicate_editable = 1;
  auto r = edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p,
                              edit::TokenSet{3, 4, 5});
  EXPECT_EQ(r.editable, (edit::TokenSet{3, 4, 5}));
  EXPECT_EQ(r.dit_forwards, 9);
  EXPECT_EQ(r.latents.size(1), 24);
}

// The edit loop conditions on the edited view I_E alone: another source view changes nothing
// once the tokens are chosen, another edited view changes the editable tokens, and the editable
// tokens do not come back as the source's.
TEST(UnitVecsetEdit, TheLoopFollowsTheEditedViewAndNotTheSourceView) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  p.use_pruning = false;
  p.duplicate_editable = 1;
  const edit::TokenSet chosen{3, 4, 5, 9};
  auto run = [&](const torch::Tensor& cond_s, const torch::Tensor& cond_e) {
    return edit::edit_latents(s.dit, s.scheduler, s.V, cond_s, cond_e, s.mask, s.mask, p, chosen)
        .latents;
  };
  torch::manual_seed(5);
  const auto other_source = torch::randn({1, 10, 16});
  const auto other_edit = torch::randn({1, 10, 16});
  const auto base = run(s.cond_s, s.cond_e);
  EXPECT_TRUE(torch::equal(run(other_source, s.cond_e), base));
  const int64_t nP = 24 - static_cast<int64_t>(chosen.size());
  const auto editable = base.slice(1, nP);
  const auto moved = run(s.cond_s, other_edit).slice(1, nP);
  EXPECT_GT((moved - editable).abs().max().item<float>(), 1e-3f);
  const auto source_rows =
      s.V.index_select(1, torch::tensor(std::vector<int64_t>(chosen.begin(), chosen.end())));
  EXPECT_GT((editable - source_rows).abs().max().item<float>(), 1e-3f);
}

// The RePaint loop restated from the paper's equations with the DiT as a black-box velocity:
// x_T = (1 - s) x0 + s eps over [V_P ; V_E]; each step v = v_u + g (v_c - v_u),
// x <- x + (sigma_i - sigma_{i+1}) v, then the preserved rows <- (1 - sigma_{i+1}) x0 +
// sigma_{i+1} eps (x0 after the last step).
TEST(UnitVecsetEdit, TheEditLoopIsRePaintInTokenSpace) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  p.use_pruning = false;
  p.duplicate_editable = 1;
  const edit::TokenSet chosen{2, 7, 8, 15, 20};
  const auto r =
      edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, s.mask, s.mask, p, chosen);

  torch::NoGradGuard ng;
  const auto preserved = edit::complement(chosen, 24);
  auto idx = [](const edit::TokenSet& t) {
    return torch::tensor(std::vector<int64_t>(t.begin(), t.end()));
  };
  const auto x0 =
      torch::cat({s.V.index_select(1, idx(preserved)), s.V.index_select(1, idx(chosen))}, 1);
  const int64_t nP = static_cast<int64_t>(preserved.size());
  auto sched = s.scheduler;
  sched.set_timesteps(p.num_steps);
  const int start =
      sampling::RectifiedFlowScheduler::img2img_start(p.num_steps, p.repaint_strength);
  const auto eps = sampling::seeded_noise(x0.sizes(), p.edit_seed, x0.options());
  const float n_train = static_cast<float>(s.scheduler.config().num_train_timesteps);
  auto noised = [&](int i) {
    const float sig = sched.timestep(i) / n_train;
    return (1 - sig) * x0 + sig * eps;
  };
  auto x = noised(start);
  for (int i = start; i < p.num_steps; ++i) {
    const auto t = torch::full({1}, sched.timestep(i));
    const auto v_c = s.dit->forward(x, t, s.cond_e);
    const auto v_u = s.dit->forward(x, t, torch::zeros_like(s.cond_e));
    const auto v = v_u + p.edit_guidance * (v_c - v_u);
    x = x + (sched.sigma(i) - sched.sigma(i + 1)) * v;
    const auto y = i + 1 < p.num_steps ? noised(i + 1) : x0;
    x = torch::cat({y.slice(1, 0, nP), x.slice(1, nP)}, 1);
  }
  ASSERT_EQ(r.latents.sizes(), x.sizes());
  EXPECT_TRUE(torch::allclose(r.latents, x, 1e-4, 1e-5))
      << "max difference " << (r.latents - x).abs().max().item<float>();
}

// Drift-aware pruning's set algebra on hand-made sets: V_E <- V_E \ (V_conflict \ V_cond) over the
// editable positions only.
TEST(UnitPruning, RemovesTheEditableTokensThatConflictAndAreNotConditioned) {
  // Token list [V_P: 0..3 ; V_E copies: 4..9].
  EXPECT_EQ(edit::pruned_tokens({1, 4, 5, 7, 9}, {5, 9}, 4, 10), (edit::TokenSet{4, 7}));
  // Conflicting preserved positions are never removed.
  EXPECT_EQ(edit::pruned_tokens({0, 1, 2, 3}, {}, 4, 10), (edit::TokenSet{}));
  // No conflict: nothing removed; everything conditioned: nothing removed.
  EXPECT_EQ(edit::pruned_tokens({}, {4}, 4, 10), (edit::TokenSet{}));
  EXPECT_EQ(edit::pruned_tokens({4, 5, 6}, {4, 5, 6}, 4, 10), (edit::TokenSet{}));
  // Removing every editable token is refused (the edit would have nothing left to change).
  EXPECT_EQ(edit::pruned_tokens({4, 5, 6, 7, 8, 9}, {}, 4, 10), (edit::TokenSet{}));
  EXPECT_EQ(edit::pruned_tokens({4, 5, 6, 7, 8}, {}, 4, 10), (edit::TokenSet{4, 5, 6, 7, 8}));
}

TEST(UnitVecsetEdit, EmptyMaskIsRejectedClearly) {
  TinySetup s;
  auto p = s.params(edit::Preset::kOfficial);
  vecset::testing::expect_error(
      [&] {
        edit::edit_latents(s.dit, s.scheduler, s.V, s.cond_s, s.cond_e, torch::zeros({9}), s.mask,
                           p);
      },
      ErrorCode::kInvalidInput, "selected no token");
}

// Single parameters on top of a preset (the flags of `vecset edit` and `bench run`).
TEST(UnitEditParams, SetParamChangesOneFieldAndChecksItsValue) {
  auto p = edit::EditParams::preset_params(edit::Preset::kOfficial, 21);
  ASSERT_EQ(p.duplicate_editable, 3);
  edit::set_param(p, "duplicate", 1);
  EXPECT_EQ(p.duplicate_editable, 1);
  edit::set_param(p, "strength", 0.75);
  EXPECT_DOUBLE_EQ(p.repaint_strength, 0.75);
  edit::set_param(p, "alpha-scale", 0.01);
  EXPECT_DOUBLE_EQ(p.seeding.alpha_scale, 0.01);
  EXPECT_DOUBLE_EQ(p.gating.alpha_scale, 0.01);
  EXPECT_TRUE(p.use_pruning);
  edit::set_param(p, "pruning-step", -1);
  EXPECT_FALSE(p.use_pruning);
  EXPECT_TRUE(p.use_gating);
  edit::set_param(p, "no-gating", 1);
  EXPECT_FALSE(p.use_gating);
  EXPECT_TRUE(p.keep_source.enabled);
  edit::set_param(p, "no-keep-source", 1);
  EXPECT_FALSE(p.keep_source.enabled);
  edit::set_param(p, "keep-margin", 3);
  EXPECT_EQ(p.keep_source.margin, 3);
  // The rest of the preset is untouched.
  const auto ref = edit::EditParams::preset_params(edit::Preset::kOfficial, 21);
  EXPECT_EQ(p.edit_guidance, ref.edit_guidance);
  EXPECT_EQ(p.seeding.beta, ref.seeding.beta);

  vecset::testing::expect_error([&] { edit::set_param(p, "duplicate", 1.5); }, ErrorCode::kUsage,
                                "duplicate: expected an integer");
  vecset::testing::expect_error([&] { edit::set_param(p, "strength", 1.5); }, ErrorCode::kUsage,
                                "strength: 1.5 is out of range");
  vecset::testing::expect_error([&] { edit::set_param(p, "guidance", NAN); }, ErrorCode::kUsage,
                                "guidance");
  vecset::testing::expect_error([&] { edit::set_param(p, "keep-tau", 0); }, ErrorCode::kUsage,
                                "keep-tau: 0 is out of range");
  vecset::testing::expect_error([&] { edit::set_param(p, "dup", 1); }, ErrorCode::kUsage,
                                "unknown edit parameter 'dup' (known: steps,");
  // Every listed parameter can be set (1 is in range for each).
  for (const auto& s : edit::param_specs())
    EXPECT_NO_THROW(edit::set_param(p, s.name, 1)) << s.name;
}

}  // namespace
