#include "edit/vecset_edit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <memory>
#include <numeric>
#include <string>

#include "core/clock.h"
#include "core/error.h"
#include "core/log.h"
#include "sampling/sampler.h"

namespace vecset::edit {
namespace {

// Counts DiT forwards and routes the observer to the conditional row of the batch.
struct DitRunner {
  model::TripoSGDiT& dit;
  int forwards = 0;
  torch::ScalarType dtype() const { return dit->proj_in->weight.scalar_type(); }

  // The DiT as the sampler's velocity function under guidance g; the observer that `*observer`
  // points to when the DiT runs (none when null) sees the conditional row only.
  sampling::VelocityFn velocity(double g, model::AttentionObserver* const* observer) {
    return [this, g, observer](const torch::Tensor& x, const torch::Tensor& t,
                               const torch::Tensor& cond) {
      ++forwards;
      model::AttentionObserver* o = observer ? *observer : nullptr;
      if (o) o->cond_batch_index = g > 1.0 ? 1 : 0;
      // The latents and the condition in the DiT's dtype; the velocity back in float32 (the
      // sampler and RePaint's arithmetic stay float32, as the pipeline's sampler does).
      const auto dt = dtype();
      return dit->forward(x.to(dt), t, cond.to(dt), o).to(torch::kFloat32);
    };
  }

  // Guided velocity v = v_u + g (v_c - v_u) (TripoSG CFG, all-zero unconditional embedding: the
  // sampler's own guided_velocity); `observer` (optional) sees the conditional row only.
  torch::Tensor guided(const torch::Tensor& x, float t, const torch::Tensor& cond, double g,
                       model::AttentionObserver* observer) {
    torch::NoGradGuard ng;
    return sampling::guided_velocity(velocity(g, &observer), x, t, cond, g);
  }

  // A conditional-only forward for statistics (the cond row of a CFG batch sees the same maps).
  // Nothing reads its velocity, so it stops after the last block `plan` observes.
  void observe_only(const torch::Tensor& x, float t, const torch::Tensor& cond,
                    model::AttentionObserver* observer, const ObservePlan& plan) {
    torch::NoGradGuard ng;
    ++forwards;
    observer->cond_batch_index = 0;
    const int64_t last = plan.blocks.empty() ? -1 : *plan.blocks.rbegin();
    dit->observe(x.to(dtype()),
                 torch::full({x.size(0)}, t, torch::TensorOptions().device(x.device())),
                 cond.to(dtype()), observer, last);
  }
};

ObservePlan plan_of(const EditParams& p) {
  ObservePlan plan;
  plan.blocks.insert(p.observed_blocks.begin(), p.observed_blocks.end());
  return plan;
}

// Analysis pass (method doc §1.3): x = scale_noise(V, eps_seed, t_start), then the img2img loop
// under `cond` while the observers record. `set_step` tells them the step index.
void analysis_pass(DitRunner& runner, sampling::RectifiedFlowScheduler sched,
                   const torch::Tensor& V, const torch::Tensor& cond, const AnalysisPass& pass,
                   int num_steps, model::AttentionObserver* observer,
                   const std::function<void(int)>& set_step, const std::string& stage,
                   const EditProgress& progress, const torch::Tensor& given_noise) {
  sched.set_timesteps(num_steps);
  const int start = sampling::RectifiedFlowScheduler::img2img_start(num_steps, pass.strength);
  VECSET_CHECK(start < num_steps, ErrorCode::kUsage, stage, ": strength ", pass.strength,
               " leaves no denoising step");
  sched.set_begin_index(start);
  torch::Tensor noise = given_noise;
  if (noise.defined())
    VECSET_CHECK(noise.sizes() == V.sizes(), ErrorCode::kShape, stage, ": the given noise is ",
                 noise.sizes(), ", the latents ", V.sizes());
  else
    noise = sampling::seeded_noise(V.sizes(), pass.noise_seed, V.options());
  auto x = sched.scale_noise(V, sched.timestep(start), noise.to(V.options()));
  log::Progress prog(stage, num_steps - start);
  for (int i = start; i < num_steps; ++i) {
    set_step(i);
    auto v = runner.guided(x, sched.timestep(i), cond, pass.guidance, observer);
    x = sched.step(v, i, x);
    prog.step(i - start + 1);
    if (progress) progress(stage, i - start + 1, num_steps - start);
  }
}

void check_selection(const TokenSet& tokens, int64_t n, double max_fraction, const char* what) {
  if (tokens.empty())
    fail(ErrorCode::kInvalidInput, what,
         " selected no token: the mask may not cover the object in the source view, or the "
         "thresholds are too strict");
  if (static_cast<double>(tokens.size()) > max_fraction * static_cast<double>(n))
    fail(ErrorCode::kInvalidInput, what, " selected ", tokens.size(), " of ", n,
         " tokens (nearly everything): the mask may cover most of the object; a local edit needs "
         "a smaller mask");
}

torch::Tensor index_tensor(const TokenSet& s, const torch::Device& device) {
  return torch::tensor(std::vector<int64_t>(s.begin(), s.end()), torch::kInt64).to(device);
}

// The RePaint loop's per-token state over the token list [V_P ; V_E x dup].
struct RepaintTokens {
  torch::Tensor x0;    // [1, N0, C] clean values
  torch::Tensor eps;   // [1, N0, C] the loop's fixed noise
  torch::Tensor flex;  // [1, N0, 1] 1 on editable copies, 0 on V_P
};

// The observers of the pruning step: cross attention to I_E and self-attention mass on V_P.
struct PruningMaps {
  std::unique_ptr<CrossStatsObserver> cross;
  std::unique_ptr<SelfMassObserver> self_fixed;
  std::unique_ptr<ObserverFanout> fan;
  // Fresh observers; returns the one to report to.
  model::AttentionObserver* arm(const torch::Tensor& mask_E, const TokenSet& fixed_pos,
                                const ObservePlan& plan, double kl_eps) {
    cross = std::make_unique<CrossStatsObserver>(mask_E, plan, kl_eps);
    self_fixed =
        std::make_unique<SelfMassObserver>(fixed_pos.empty() ? TokenSet{0} : fixed_pos, plan);
    fan = std::make_unique<ObserverFanout>(
        std::vector<model::AttentionObserver*>{cross.get(), self_fixed.get()});
    return fan.get();
  }
};

// Drift-aware Token Pruning (eq. pruning): V_E <- V_E \ (V_conflict \ V_cond), with
// V_cond = Gating(Seeding(V_RP, I_E, M_I)) and V_conflict = Gating(self-attention mass on V_P),
// from the maps recorded at (x_maps, t_maps). Returns the positions to remove of the n_now.
TokenSet prune_drifted(DitRunner& runner, const PruningMaps& maps, const TokenSet& fixed_pos,
                       const torch::Tensor& x_maps, float t_maps, const torch::Tensor& cond_E,
                       const EditParams& p, int64_t n_now, EditResult& r, EditProbe* probe) {
  const auto seeding_e = token_seeding(maps.cross->stats(), p.pruning_seeding);
  TokenSet cond_set = seeding_e.tokens;
  if (probe) {
    probe->pruning_stats = maps.cross->stats();
    probe->pruning_seeding = seeding_e;
  }
  if (p.gate_condition_tokens && !cond_set.empty()) {
    SelfMassObserver self_cond(cond_set, plan_of(p));
    runner.observe_only(x_maps, t_maps, cond_E, &self_cond, plan_of(p));
    auto gated = token_gating(self_cond.stats(), seeding_e.tokens, p.pruning_gating);
    cond_set = gated.tokens;
    if (probe) {
      probe->pruning_condition_stats = self_cond.stats();
      probe->pruning_condition = gated;
    }
    r.stats_bytes_peak = std::max(r.stats_bytes_peak, self_cond.bytes());
    r.explicit_maps_bytes += self_cond.explicit_bytes();
  }
  auto conflict_gating = token_gating(maps.self_fixed->stats(), fixed_pos, p.pruning_gating);
  auto conflict = conflict_gating.tokens;
  if (probe) {
    probe->pruning_conflict_stats = maps.self_fixed->stats();
    probe->pruning_conflict = conflict_gating;
  }
  r.stats_bytes_peak = std::max(r.stats_bytes_peak, maps.cross->bytes() + maps.self_fixed->bytes());
  r.explicit_maps_bytes += maps.cross->explicit_bytes() + maps.self_fixed->explicit_bytes();
  auto remove = pruned_tokens(conflict, cond_set, static_cast<int64_t>(fixed_pos.size()), n_now);
  r.pruning_conflict = conflict;
  r.pruning_condition = cond_set;
  r.pruned = static_cast<int64_t>(remove.size());
  if (probe) probe->pruning_removed = remove;
  return remove;
}
}  // namespace

const char* preset_name(Preset p) {
  return p == Preset::kPaper ? "paper" : "official";
}

Preset parse_preset(const std::string& name) {
  if (name == "paper") return Preset::kPaper;
  if (name == "official") return Preset::kOfficial;
  fail(ErrorCode::kUsage, "--preset must be 'paper' or 'official', got '", name, "'");
}

EditParams EditParams::preset_params(Preset preset, int num_dit_blocks) {
  EditParams p;
  p.preset = preset;
  if (preset == Preset::kOfficial) {
    // Method doc §1.1-§3: blocks 0..L-2 observed, per-step top-8, KL-restricted-to-mask seed
    // score, bottom-p gating, x3 duplication, strength 0.9, CFG 15 (seeding) and 7.5, pruning at
    // edit step 5 on the maps of that step's own forward.
    for (int b = 0; b < std::max(1, num_dit_blocks - 1); ++b) p.observed_blocks.push_back(b);
    p.seeding = {SelectionRule::kOfficial, 8, 0.2, 0.2, 0.7, 1.0};
    p.gating = {SelectionRule::kOfficial, 0.5, 0.5, 1.0, 0.1};
    p.pruning_seeding = {SelectionRule::kOfficial, 8, 0.2, 0.1, 0.7, 1.0, 1e-9};
    p.pruning_gating = {SelectionRule::kOfficial, 0.1, 0.5, 1.0, 0.1};
    p.seeding_pass = {0.5, 15.0, 50};
    p.gating_pass = {0.2, 7.5, 50};
    p.repaint_strength = 0.9;
    p.edit_guidance = 7.5;
    p.duplicate_editable = 3;
    p.pruning_step = 5;
    p.pruning_maps_after_update = false;
    p.gate_condition_tokens = true;
  } else {
    // Paper §4 and App. B/D: masked attention mass, global top-K informative layers (K = 8),
    // tau = alpha * mean(Top10%) with alpha_I = 0.7 and alpha_A = 0.5 read as fractions (the
    // literal alpha/100 is alpha_scale = 0.01), T_repaint 0.7, T_pruning 0.6 (step 5 of the
    // 35-step loop), CFG 10 everywhere, pruning on the maps of V_RP^(t - dt), no duplication.
    p.seeding = {SelectionRule::kPaper, 8, 0.1, 0.2, 0.7, 1.0};
    p.gating = {SelectionRule::kPaper, 0.5, 0.5, 1.0, 0.1};
    p.pruning_seeding = p.seeding;
    p.pruning_gating = p.gating;
    p.seeding_pass = {0.5, 10.0, 50};
    p.gating_pass = {0.2, 10.0, 50};
    p.repaint_strength = 0.7;
    p.edit_guidance = 10.0;
    p.duplicate_editable = 1;
    p.pruning_step = 5;
    p.pruning_maps_after_update = true;
    p.gate_condition_tokens = false;
  }
  return p;
}

nlohmann::json EditParams::to_json() const {
  auto seed_json = [](const SeedingParams& s) {
    return nlohmann::json{{"rule", s.rule == SelectionRule::kPaper ? "paper" : "official"},
                          {"top_k_layers", s.top_k_layers},
                          {"top_fraction", s.top_fraction},
                          {"beta", s.beta},
                          {"alpha", s.alpha},
                          {"alpha_scale", s.alpha_scale},
                          {"kl_eps", s.kl_eps}};
  };
  auto gate_json = [](const GatingParams& g) {
    return nlohmann::json{{"rule", g.rule == SelectionRule::kPaper ? "paper" : "official"},
                          {"cut_off_p", g.cut_off_p},
                          {"alpha", g.alpha},
                          {"alpha_scale", g.alpha_scale},
                          {"top_fraction", g.top_fraction}};
  };
  auto pass_json = [this](const AnalysisPass& a) {
    return nlohmann::json{{"strength", a.strength},
                          {"guidance", a.guidance},
                          {"noise_seed", a.noise_seed},
                          {"num_steps", a.steps_or(num_steps)}};
  };
  return {{"preset", preset_name(preset)},
          {"num_steps", num_steps},
          {"seeding_pass", pass_json(seeding_pass)},
          {"gating_pass", pass_json(gating_pass)},
          {"seeding", seed_json(seeding)},
          {"gating", gate_json(gating)},
          {"repaint_strength", repaint_strength},
          {"edit_guidance", edit_guidance},
          {"edit_seed", edit_seed},
          {"duplicate_editable", duplicate_editable},
          {"python_set_order", python_set_order},
          {"pin_mask_tokens", pin_mask_tokens},
          {"pruning_step", pruning_step},
          {"pruning_maps_after_update", pruning_maps_after_update},
          {"gate_condition_tokens", gate_condition_tokens},
          {"pruning_seeding", seed_json(pruning_seeding)},
          {"pruning_gating", gate_json(pruning_gating)},
          {"observed_blocks", observed_blocks},
          {"use_gating", use_gating},
          {"use_pruning", use_pruning},
          {"max_editable_fraction", max_editable_fraction},
          {"keep_source", keep_source.to_json()}};
}

namespace {

struct ParamEntry {
  ParamSpec spec;
  double min, max;
  std::function<void(EditParams&, double)> set;
  std::function<double(const EditParams&)> get;  // switches: 1 when on
};

const std::vector<ParamEntry>& param_table() {
  constexpr double kBig = 1e9;
  static const std::vector<ParamEntry> table = {
      {{"steps", "diffusion steps of the schedule", false, true},
       1,
       10000,
       [](EditParams& p, double v) { p.num_steps = static_cast<int>(v); },
       [](const EditParams& p) { return static_cast<double>(p.num_steps); }},
      {{"strength", "RePaint start T_repaint (img2img strength)", false, false},
       1e-6,
       1,
       [](EditParams& p, double v) { p.repaint_strength = v; },
       [](const EditParams& p) { return static_cast<double>(p.repaint_strength); }},
      {{"guidance", "CFG scale of the edit loop", false, false},
       0,
       kBig,
       [](EditParams& p, double v) { p.edit_guidance = v; },
       [](const EditParams& p) { return static_cast<double>(p.edit_guidance); }},
      {{"seeding-steps", "diffusion steps of the seeding pass's schedule", false, true},
       1,
       10000,
       [](EditParams& p, double v) { p.seeding_pass.num_steps = static_cast<int>(v); },
       [](const EditParams& p) {
         return static_cast<double>(p.seeding_pass.steps_or(p.num_steps));
       }},
      {{"gating-steps", "diffusion steps of the gating pass's schedule", false, true},
       1,
       10000,
       [](EditParams& p, double v) { p.gating_pass.num_steps = static_cast<int>(v); },
       [](const EditParams& p) {
         return static_cast<double>(p.gating_pass.steps_or(p.num_steps));
       }},
      {{"seeding-guidance", "CFG scale of the seeding pass", false, false},
       0,
       kBig,
       [](EditParams& p, double v) { p.seeding_pass.guidance = v; },
       [](const EditParams& p) { return static_cast<double>(p.seeding_pass.guidance); }},
      {{"gating-p", "official gating cut-off p", false, false},
       1e-6,
       1,
       [](EditParams& p, double v) { p.gating.cut_off_p = v; },
       [](const EditParams& p) { return static_cast<double>(p.gating.cut_off_p); }},
      {{"seeding-beta", "official seeding threshold multiplier", false, false},
       0,
       kBig,
       [](EditParams& p, double v) { p.seeding.beta = v; },
       [](const EditParams& p) { return static_cast<double>(p.seeding.beta); }},
      {{"alpha-scale", "paper thresholds: 1 = alpha as a fraction, 0.01 = literal alpha/100", false,
        false},
       1e-9,
       kBig,
       [](EditParams& p, double v) { p.seeding.alpha_scale = p.gating.alpha_scale = v; },
       [](const EditParams& p) { return static_cast<double>(p.seeding.alpha_scale); }},
      {{"duplicate", "copies of the editable tokens in the edit loop", false, true},
       1,
       64,
       [](EditParams& p, double v) { p.duplicate_editable = static_cast<int>(v); },
       [](const EditParams& p) { return static_cast<double>(p.duplicate_editable); }},
      {{"top-k-layers", "informative DiT blocks used for seeding", false, true},
       1,
       1000,
       [](EditParams& p, double v) {
         p.seeding.top_k_layers = p.pruning_seeding.top_k_layers = static_cast<int>(v);
       },
       [](const EditParams& p) { return static_cast<double>(p.seeding.top_k_layers); }},
      {{"pruning-step", "edit-loop step of the pruning (-1: never)", false, true},
       -1,
       10000,
       [](EditParams& p, double v) {
         p.pruning_step = static_cast<int>(v);
         if (p.pruning_step < 0) p.use_pruning = false;
       },
       [](const EditParams& p) {
         return static_cast<double>((p.use_pruning ? p.pruning_step : -1));
       }},
      {{"no-gating", "ablation: editable tokens = seeds", true, false},
       -kBig,
       kBig,
       [](EditParams& p, double) { p.use_gating = false; },
       [](const EditParams& p) { return static_cast<double>(!p.use_gating); }},
      {{"pin-mask-tokens",
        "timing on random weights only: the selection's passes run, then the editable set is the "
        "tokens whose query points project inside the mask",
        true, false},
       -kBig,
       kBig,
       [](EditParams& p, double) { p.pin_mask_tokens = true; },
       [](const EditParams& p) { return static_cast<double>(p.pin_mask_tokens); }},
      {{"no-pruning", "ablation: skip drift-aware pruning", true, false},
       -kBig,
       kBig,
       [](EditParams& p, double) { p.use_pruning = false; },
       [](const EditParams& p) { return static_cast<double>(!p.use_pruning); }},
      {{"no-keep-source",
        "return the whole decoded mesh instead of keeping the source outside "
        "the edit (the paper's output)",
        true, false},
       -kBig,
       kBig,
       [](EditParams& p, double) { p.keep_source.enabled = false; },
       [](const EditParams& p) { return static_cast<double>(!p.keep_source.enabled); }},
      {{"no-keep-hidden",
        "keep source: let the edit also replace source parts hidden behind the first solid the "
        "mask's rays cross",
        true, false},
       -kBig,
       kBig,
       [](EditParams& p, double) { p.keep_source.keep_hidden = false; },
       [](const EditParams& p) { return static_cast<double>(!p.keep_source.keep_hidden); }},
      {{"keep-tau", "keep source: change threshold in the model frame (+-1 box)", false, false},
       1e-6,
       1,
       [](EditParams& p, double v) { p.keep_source.tau = static_cast<float>(v); },
       [](const EditParams& p) { return static_cast<double>(p.keep_source.tau); }},
      {{"keep-margin", "keep source: voxels the change region grows by", false, true},
       0,
       64,
       [](EditParams& p, double v) { p.keep_source.margin = static_cast<int>(v); },
       [](const EditParams& p) { return static_cast<double>(p.keep_source.margin); }},
  };
  return table;
}

}  // namespace

const std::vector<ParamSpec>& param_specs() {
  static const std::vector<ParamSpec> specs = [] {
    std::vector<ParamSpec> s;
    for (const auto& e : param_table()) s.push_back(e.spec);
    return s;
  }();
  return specs;
}

void set_param(EditParams& p, const std::string& name, double value) {
  for (const auto& e : param_table()) {
    if (name != e.spec.name) continue;
    VECSET_CHECK(std::isfinite(value) && value >= e.min && value <= e.max, ErrorCode::kUsage,
                 "edit parameter ", name, ": ", value, " is out of range [", e.min, ", ", e.max,
                 "]");
    VECSET_CHECK(!e.spec.integer || value == std::floor(value), ErrorCode::kUsage,
                 "edit parameter ", name, ": expected an integer, got ", value);
    e.set(p, value);
    return;
  }
  std::string known;
  for (const auto& e : param_table())
    known += (known.empty() ? "" : ", ") + std::string(e.spec.name);
  fail(ErrorCode::kUsage, "unknown edit parameter '", name, "' (known: ", known, ")");
}

void set_params(EditParams& p, const std::map<std::string, double>& values) {
  for (const auto& [name, value] : values) set_param(p, name, value);
}

double get_param(const EditParams& p, const std::string& name) {
  for (const auto& e : param_table())
    if (name == e.spec.name) return e.get(p);
  fail(ErrorCode::kUsage, "unknown edit parameter '", name, "'");
}

std::pair<double, double> param_range(const std::string& name) {
  for (const auto& e : param_table())
    if (name == e.spec.name) return {e.min, e.max};
  fail(ErrorCode::kUsage, "unknown edit parameter '", name, "'");
}

void check_params(Preset preset, const std::map<std::string, double>& values) {
  auto p = EditParams::preset_params(preset, 1);
  set_params(p, values);
}

nlohmann::json EditResult::report() const {
  nlohmann::json t = nlohmann::json::object();
  double total = 0;
  for (const auto& s : timings) {
    t[s.stage] = s.seconds;
    total += s.seconds;
  }
  t["total"] = total;
  return {{"tokens",
           {{"source", static_cast<int64_t>(editable.size() + preserved.size())},
            {"seeds", seeds.size()},
            {"editable", editable.size()},
            {"preserved", preserved.size()},
            {"pruning_conflict", pruning_conflict.size()},
            {"pruning_condition", pruning_condition.size()},
            {"pruned", pruned},
            {"output", latents.defined() ? latents.size(1) : 0}}},
          {"thresholds", {{"seeding", seeding_threshold}, {"gating", gating_threshold}}},
          {"seeding_layers", seeding_layers},
          {"dit_forwards", dit_forwards},
          {"statistics_bytes_peak", stats_bytes_peak},
          {"explicit_maps_bytes", explicit_maps_bytes},
          {"seconds", t}};
}

Selection select_tokens(model::TripoSGDiT& dit, const sampling::RectifiedFlowScheduler& scheduler,
                        const torch::Tensor& V, const torch::Tensor& cond_S,
                        const torch::Tensor& mask_S, const EditParams& p,
                        const EditProgress& progress, EditProbe* probe) {
  VECSET_CHECK(V.dim() == 3 && V.size(0) == 1, ErrorCode::kShape, "latents must be [1, N, C], got ",
               V.sizes());
  const int64_t N = V.size(1);
  DitRunner runner{dit};
  Selection sel;
  // Mask-guided Token Seeding (eq. a_M, a~_M, V_I): cross attention on I_S.
  {
    CrossStatsObserver cross(mask_S, plan_of(p), p.seeding.kl_eps);
    analysis_pass(
        runner, scheduler, V, cond_S, p.seeding_pass, p.seeding_pass.steps_or(p.num_steps), &cross,
        [&](int s) { cross.set_step(s); }, "seeding", progress,
        probe ? probe->seeding_noise : torch::Tensor());
    sel.seeding = token_seeding(cross.stats(), p.seeding);
    if (!p.pinned_selection.empty()) sel.seeding.tokens = p.pinned_selection;  // timing runs
    if (probe) {
      probe->seeding_stats = cross.stats();
      probe->seeding = sel.seeding;
    }
    sel.stats_bytes_peak = std::max(sel.stats_bytes_peak, cross.bytes());
    sel.explicit_maps_bytes += cross.explicit_bytes();
  }
  check_selection(sel.seeding.tokens, N, p.max_editable_fraction, "token seeding");
  // Attention-aligned Token Gating (eq. a_self, a~_self, V_A) with V_ref = V_I.
  if (p.use_gating) {
    SelfMassObserver self(sel.seeding.tokens, plan_of(p));
    analysis_pass(
        runner, scheduler, V, cond_S, p.gating_pass, p.gating_pass.steps_or(p.num_steps), &self,
        [&](int s) { self.set_step(s); }, "gating", progress,
        probe ? probe->gating_noise : torch::Tensor());
    sel.gating = token_gating(self.stats(), sel.seeding.tokens, p.gating);
    if (probe) {
      probe->gating_stats = self.stats();
      probe->gating = sel.gating;
    }
    sel.stats_bytes_peak = std::max(sel.stats_bytes_peak, self.bytes());
    sel.explicit_maps_bytes += self.explicit_bytes();
    sel.editable = p.pinned_selection.empty() ? sel.gating.tokens : p.pinned_selection;
  } else {
    sel.editable = sel.seeding.tokens;
  }
  check_selection(sel.editable, N, p.max_editable_fraction, "token selection");
  sel.dit_forwards = runner.forwards;
  return sel;
}

TokenSet pruned_tokens(const TokenSet& conflict, const TokenSet& condition, int64_t n_fixed,
                       int64_t n_now) {
  // V_E <- V_E \ (V_conflict \ V_cond), over the editable positions [n_fixed, n_now).
  TokenSet flex_pos(static_cast<size_t>(std::max<int64_t>(0, n_now - n_fixed)));
  std::iota(flex_pos.begin(), flex_pos.end(), n_fixed);
  auto remove = set_intersection(flex_pos, set_difference(conflict, condition));
  if (!flex_pos.empty() && remove.size() == flex_pos.size()) {
    log::warn("pruning would remove every editable token; keeping them");
    remove.clear();
  }
  return remove;
}

namespace {

// CPython's set table for non-negative int keys (hash(k) = k; Objects/setobject.c).
class PySetTable {
 public:
  PySetTable() : table_(kMinSize, kEmpty), mask_(kMinSize - 1) {}

  void add(int64_t key) {  // set_add_entry (no dummies on this path)
    size_t i = static_cast<size_t>(key) & mask_;
    size_t perturb = static_cast<size_t>(key);
    while (true) {
      const int probes = i + kLinearProbes <= mask_ ? kLinearProbes : 0;
      for (int j = 0; j <= probes; ++j) {
        const int64_t k = table_[i + j];
        if (k == kEmpty) {
          table_[i + j] = key;
          ++fill_;
          ++used_;
          if (fill_ * 5 >= mask_ * 3) resize(used_ > 50000 ? used_ * 2 : used_ * 4);
          return;
        }
        if (k == key) return;
      }
      perturb >>= kPerturbShift;
      i = (i * 5 + 1 + perturb) & mask_;
    }
  }
  void discard(int64_t key) {  // set_discard_entry: the slot becomes a dummy
    for (auto& k : table_)
      if (k == key) {
        k = kDummy;
        --used_;
        return;
      }
  }
  // set_merge of `other` into this empty set (set_copy).
  void copy_from(const PySetTable& other) {
    if ((fill_ + other.used_) * 5 >= mask_ * 3) resize((used_ + other.used_) * 2);
    if (mask_ == other.mask_ && other.fill_ == other.used_) {
      table_ = other.table_;
    } else {
      for (int64_t k : other.table_)
        if (k >= 0) insert_clean(table_, mask_, k);
    }
    fill_ = used_ = other.used_;
  }
  std::vector<int64_t> order() const {  // set_next: table order, active entries
    std::vector<int64_t> out;
    for (int64_t k : table_)
      if (k >= 0) out.push_back(k);
    return out;
  }

 private:
  static constexpr size_t kMinSize = 8;
  static constexpr size_t kLinearProbes = 9;
  static constexpr int kPerturbShift = 5;
  static constexpr int64_t kEmpty = -1, kDummy = -2;

  static void insert_clean(std::vector<int64_t>& table, size_t mask, int64_t key) {
    size_t i = static_cast<size_t>(key) & mask;
    size_t perturb = static_cast<size_t>(key);
    while (true) {
      if (table[i] == kEmpty) {
        table[i] = key;
        return;
      }
      if (i + kLinearProbes <= mask)
        for (size_t j = 1; j <= kLinearProbes; ++j)
          if (table[i + j] == kEmpty) {
            table[i + j] = key;
            return;
          }
      perturb >>= kPerturbShift;
      i = (i * 5 + 1 + perturb) & mask;
    }
  }
  void resize(size_t minused) {  // set_table_resize
    size_t size = kMinSize;
    while (size <= minused) size <<= 1;
    std::vector<int64_t> fresh(size, kEmpty);
    for (int64_t k : table_)
      if (k >= 0) insert_clean(fresh, size - 1, k);
    table_ = std::move(fresh);
    mask_ = size - 1;
    fill_ = used_;
  }

  std::vector<int64_t> table_;
  size_t mask_;
  size_t fill_ = 0, used_ = 0;
};

}  // namespace

std::vector<int64_t> python_set_difference(int64_t n, const TokenSet& removed) {
  PySetTable all;  // set(range(n))
  for (int64_t k = 0; k < n; ++k) all.add(k);
  const auto other = static_cast<size_t>(removed.size());
  PySetTable result;
  if ((static_cast<size_t>(n) >> 2) > other) {  // set_copy_and_difference
    result.copy_from(all);
    for (int64_t k : removed) result.discard(k);
  } else {
    for (int64_t k : all.order())
      if (!std::binary_search(removed.begin(), removed.end(), k)) result.add(k);
  }
  return result.order();
}

torch::Tensor repaint_paste(const sampling::RectifiedFlowScheduler& sched, int i, int num_steps,
                            const torch::Tensor& x, const torch::Tensor& x0,
                            const torch::Tensor& eps, const torch::Tensor& flex) {
  // V_P^(t - dt) = (1 - sigma') V_P + sigma' eps_P; clean V_P after the last step.
  auto y = (i + 1 < num_steps) ? sched.scale_noise(x0, sched.timestep(i + 1), eps) : x0;
  return flex * x + (1 - flex) * y;
}

EditResult edit_latents(model::TripoSGDiT& dit, const sampling::RectifiedFlowScheduler& scheduler,
                        const torch::Tensor& V, const torch::Tensor& cond_S,
                        const torch::Tensor& cond_E, const torch::Tensor& mask_S,
                        const torch::Tensor& mask_E, const EditParams& p,
                        const std::optional<TokenSet>& editable_override,
                        const EditProgress& progress, EditProbe* probe) {
  torch::NoGradGuard ng;
  VECSET_CHECK(V.dim() == 3 && V.size(0) == 1, ErrorCode::kShape, "latents must be [1, N, C], got ",
               V.sizes());
  VECSET_CHECK(p.duplicate_editable >= 1, ErrorCode::kUsage, "duplicate_editable must be >= 1");
  const int64_t N = V.size(1);
  const auto dev = V.device();
  EditResult r;
  DitRunner runner{dit};

  // Editable Token Decomposition: V_I = Seeding(V, I_S, M_I), V_E = Gating(V, V_I), V_P = V \ V_E.
  auto t0 = Clock::now();
  if (editable_override) {
    r.editable = *editable_override;
    check_selection(r.editable, N, 1.0, "the given editable set");
  } else {
    Selection sel = select_tokens(dit, scheduler, V, cond_S, mask_S, p, progress, probe);
    r.seeds = sel.seeding.tokens;
    r.seeding_threshold = sel.seeding.threshold;
    r.gating_threshold = sel.gating.threshold;
    r.seeding_layers = sel.seeding.layers_per_step;
    r.editable = sel.editable;
    r.dit_forwards += sel.dit_forwards;
    r.stats_bytes_peak = sel.stats_bytes_peak;
    r.explicit_maps_bytes = sel.explicit_maps_bytes;
  }
  r.preserved = complement(r.editable, N);
  r.timings.push_back({"selection", seconds_since(t0)});

  // RePaint in token space (eq. repaint): the sampler's img2img loop over the token list
  // [V_P ; V_E x dup] from x_T = (1 - s) x0 + s eps, the preserved rows pasted back after every
  // step (repaint_paste) and, at one step, drift-aware pruning (prune_drifted).
  t0 = Clock::now();
  const int64_t nP = static_cast<int64_t>(r.preserved.size());
  // The preserved rows: ascending, or in the authors' Python set order.
  const std::vector<int64_t> preserved_rows =
      p.python_set_order ? python_set_difference(N, r.editable)
                         : std::vector<int64_t>(r.preserved.begin(), r.preserved.end());
  std::vector<torch::Tensor> parts{
      V.index_select(1, torch::tensor(preserved_rows, torch::kInt64).to(dev))};
  for (int d = 0; d < p.duplicate_editable; ++d)
    parts.push_back(V.index_select(1, index_tensor(r.editable, dev)));
  RepaintTokens tok;
  tok.x0 = torch::cat(parts, 1);  // [1, N0, C] clean values
  tok.flex = torch::zeros({1, tok.x0.size(1), 1}, V.options());
  tok.flex.slice(1, nP).fill_(1.0);  // 1 on editable copies

  sampling::RectifiedFlowScheduler sched = scheduler;  // the paste's noise levels
  sched.set_timesteps(p.num_steps);
  const int start =
      sampling::RectifiedFlowScheduler::img2img_start(p.num_steps, p.repaint_strength);
  VECSET_CHECK(start < p.num_steps, ErrorCode::kUsage, "repaint strength ", p.repaint_strength,
               " leaves no denoising step");
  // One fixed noise eps for the whole loop (eps_P of Algorithm 1).
  if (probe && probe->edit_noise.defined()) {
    VECSET_CHECK(probe->edit_noise.sizes() == tok.x0.sizes(), ErrorCode::kShape,
                 "the given edit noise is ", probe->edit_noise.sizes(), ", the token list ",
                 tok.x0.sizes());
    tok.eps = probe->edit_noise.to(tok.x0.options());
  } else {
    tok.eps = sampling::seeded_noise(tok.x0.sizes(), p.edit_seed, tok.x0.options());
  }
  if (probe) {
    probe->edit_tokens = preserved_rows;
    for (int d = 0; d < p.duplicate_editable; ++d)
      probe->edit_tokens.insert(probe->edit_tokens.end(), r.editable.begin(), r.editable.end());
  }
  TokenSet fixed_pos(nP);
  std::iota(fixed_pos.begin(), fixed_pos.end(), 0);

  PruningMaps maps;                              // armed for the pruning step's forward
  model::AttentionObserver* observer = nullptr;  // what the DiT reports to in this step
  torch::Tensor x_before;
  auto pruning_at = [&](int step) { return p.use_pruning && step == p.pruning_step; };
  auto before_step = [&](const sampling::StepState& st) {
    observer = nullptr;
    if (pruning_at(st.step) && !p.pruning_maps_after_update)
      observer = maps.arm(mask_E, fixed_pos, plan_of(p), p.pruning_seeding.kl_eps);
    x_before = st.latents;
  };
  auto after_step = [&](sampling::StepState& st) {
    observer = nullptr;
    const int i = st.schedule_index;
    auto x = st.latents;  // V^(t - dt) = V^(t) + (sigma_i - sigma_{i+1}) u  (all tokens)
    auto paste = [&]() { x = repaint_paste(sched, i, p.num_steps, x, tok.x0, tok.eps, tok.flex); };
    if (pruning_at(st.step) && nP > 0) {
      auto tp = Clock::now();
      torch::Tensor x_maps = x_before;
      float t_maps = sched.timestep(i);
      if (p.pruning_maps_after_update) {
        paste();  // V_RP^(t - dt)
        x_maps = x;
        t_maps = i + 1 < p.num_steps ? sched.timestep(i + 1) : 0.f;
        runner.observe_only(x_maps, t_maps, cond_E,
                            maps.arm(mask_E, fixed_pos, plan_of(p), p.pruning_seeding.kl_eps),
                            plan_of(p));
      }
      auto remove =
          prune_drifted(runner, maps, fixed_pos, x_maps, t_maps, cond_E, p, x.size(1), r, probe);
      if (!p.pinned_selection.empty()) {  // timing runs keep the mask's tokens
        remove.clear();
        r.pruned = 0;
      }
      if (!remove.empty()) {
        auto keep = index_tensor(complement(remove, x.size(1)), dev);
        x = x.index_select(1, keep);
        tok.x0 = tok.x0.index_select(1, keep);
        tok.eps = tok.eps.index_select(1, keep);
        tok.flex = tok.flex.index_select(1, keep);
      }
      r.timings.push_back({"pruning", seconds_since(tp)});
      if (!p.pruning_maps_after_update) paste();
    } else {
      paste();
    }
    st.latents = x;
    if (probe) probe->step_latents.push_back(x.clone());
    st.progress_note = "tokens " + std::to_string(x.size(1));
    if (progress) progress("edit", st.step + 1, st.num_steps);
  };
  sampling::SamplerOptions so;
  so.num_steps = p.num_steps;
  so.guidance_scale = p.edit_guidance;
  so.progress_stage = "edit";
  sampling::FlowSampler sampler(runner.velocity(p.edit_guidance, &observer), scheduler);
  const auto x = sampler.sample_img2img(cond_E, tok.x0, p.repaint_strength, so, tok.eps, after_step,
                                        before_step);
  r.latents = x;
  r.dit_forwards += runner.forwards;
  r.timings.push_back({"repaint", seconds_since(t0)});
  return r;
}

}  // namespace vecset::edit
