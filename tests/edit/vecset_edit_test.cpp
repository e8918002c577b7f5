#include "edit/vecset_edit.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"
#include "expect_error.h"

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
