// VecSet-Edit on latent token sets (paper §4.3 and Algorithm 1; official code: method doc §1-3).
//
//   EditParams::preset_params(Preset::kPaper | kOfficial, blocks)   the two parameter sets
//   edit_latents(dit, scheduler, V, cond_S, cond_E, mask_S, mask_E, params) -> EditResult
//       V [1, N, C] clean latents of the source mesh; cond_* [1, M, D] image embeddings of the
//       source view I_S and the edited view I_E; mask_* [P] patch masks (P = M - 1 image patches)
//
// Stages, one function each: analysis passes that stream attention statistics (seeding: cross
// attention on I_S; gating: self attention towards V_I), Editable Token Decomposition (eq. V_I,
// V_E, V_P), RePaint in token space (eq. repaint: the sampler's own img2img loop with a paste
// after every step) with Drift-aware Token Pruning (eq. pruning) at one step of it.
// Every random draw is seeded; the same inputs, seed and thread count give the same result.
#pragma once

#include <torch/torch.h>

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "edit/keep_source.h"
#include "edit/selection.h"
#include "model/dit.h"
#include "sampling/scheduler.h"

namespace vecset::edit {

enum class Preset { kPaper, kOfficial };
const char* preset_name(Preset p);
Preset parse_preset(const std::string& name);  // "paper" | "official"; kUsage otherwise

// One analysis pass: re-noise the clean latent to `strength` with its own seed and denoise it
// under one image while the observers record (its output latent is discarded).
struct AnalysisPass {
  double strength = 0.5;
  double guidance = 15.0;
  uint64_t noise_seed = 50;
  int num_steps = 0;  // steps of the pass's schedule (0: the edit loop's num_steps, as the authors)
  int steps_or(int edit_steps) const { return num_steps > 0 ? num_steps : edit_steps; }
};

struct EditParams {
  Preset preset = Preset::kOfficial;
  int num_steps = 50;
  AnalysisPass seeding_pass{0.5, 15.0, 50};
  AnalysisPass gating_pass{0.2, 7.5, 50};
  SeedingParams seeding;
  GatingParams gating;
  // RePaint: T_repaint as an img2img strength, CFG of the edit loop, noise seed.
  double repaint_strength = 0.9;
  double edit_guidance = 7.5;
  uint64_t edit_seed = 42;
  int duplicate_editable = 3;  // official: [V_P ; V_E ; V_E ; V_E]
  // V_P in the order the authors' list(set(range(N)) - set(V_E)) gives (python_set_difference)
  // instead of ascending. The order decides which row of RePaint's noise each preserved token
  // gets; same statistics either way. For parity runs (ParityEdit.*).
  bool python_set_order = false;
  // Drift-aware Token Pruning: at this step index of the edit loop (-1: never).
  int pruning_step = 5;
  bool pruning_maps_after_update = false;  // paper: maps of V_RP^(t - dt); official: of V_RP^(t)
  bool gate_condition_tokens = true;       // official: V_cond = Gating(Seeding(...), p)
  SeedingParams pruning_seeding;
  GatingParams pruning_gating;
  // DiT blocks observed (empty: all). Official: 0..19 of 21.
  std::vector<int> observed_blocks;
  // Ablations.
  bool use_gating = true;
  bool use_pruning = true;
  // Selection sanity: fail when |V_E| is 0 or above this fraction of N.
  double max_editable_fraction = 0.98;
  // Our addition: the source's own mesh outside the change region (edit/keep_source.h). Used by
  // run_edit on meshes; the latent edit does not read it.
  KeepSourceOptions keep_source;
  // Timing runs on random weights, whose attention selects arbitrarily: run_edit sets
  // `pinned_selection` to the tokens whose query points project inside the mask (no occlusion
  // test); the seeding and gating passes still run, and then their sets (the gating's reference
  // too) are that set, and the pruning step's forwards run but remove nothing. So the work is
  // that of an edit of the mask's size. Never for real edits.
  bool pin_mask_tokens = false;
  TokenSet pinned_selection;

  static EditParams preset_params(Preset preset, int num_dit_blocks);
  nlohmann::json to_json() const;
};

// Single parameters set on top of a preset, by the names of `vecset edit`'s options
// ("duplicate", "no-gating", ...): one table behind the flags of `vecset edit` and `bench run`.
struct ParamSpec {
  const char* name;  // option name without the leading "--"
  const char* help;
  bool flag;     // a switch (any value turns it on) rather than a number
  bool integer;  // a whole number
};
const std::vector<ParamSpec>& param_specs();
// Sets parameter `name` of `p` to `value`; kUsage naming the parameter for an unknown name, a
// fraction where an integer is expected or a value out of its range.
void set_param(EditParams& p, const std::string& name, double value);
// set_param for each (name, value), in name order.
void set_params(EditParams& p, const std::map<std::string, double>& values);
// The value of parameter `name` in `p` (switches: 1 when on), and the range set_param accepts;
// kUsage for an unknown name.
double get_param(const EditParams& p, const std::string& name);
std::pair<double, double> param_range(const std::string& name);
// Throws as set_param would, without a model at hand (checked on a preset of one block).
void check_params(Preset preset, const std::map<std::string, double>& values);

struct StageTiming {
  std::string stage;
  double seconds = 0;
};

struct EditResult {
  torch::Tensor latents;       // [1, N1, C]: preserved tokens first, then surviving editable ones
  TokenSet seeds;              // V_I (indices into the source tokens)
  TokenSet editable;           // V_E
  TokenSet preserved;          // V_P
  int64_t pruned = 0;          // editable copies removed at the pruning step
  TokenSet pruning_conflict;   // V_conflict (positions in the edit loop's token list)
  TokenSet pruning_condition;  // V_cond (positions)
  double seeding_threshold = 0, gating_threshold = 0;
  std::vector<std::vector<int>> seeding_layers;
  int dit_forwards = 0;             // batched forward calls (a CFG pair counts once)
  int64_t stats_bytes_peak = 0;     // statistics memory kept at once
  int64_t explicit_maps_bytes = 0;  // what keeping the observed maps would take (all passes)
  std::vector<StageTiming> timings;
  nlohmann::json report() const;
};

using EditProgress = std::function<void(const std::string& stage, int step, int total)>;

// Test hook for the parity tests against the authors' code (tests/edit/parity_edit_test.cpp): the
// random draws to use in place of the seeded ones, and what each stage computed. Internal: not
// part of include/vecset/. Every field is optional; an undefined draw means the seeded one.
struct EditProbe {
  // Draws, each the shape of the draw it replaces.
  torch::Tensor seeding_noise;  // [1, N, C]: the seeding pass's re-noising of V
  torch::Tensor gating_noise;   // [1, N, C]: the gating pass's
  torch::Tensor edit_noise;     // [1, N0, C]: RePaint's eps over [V_P ; V_E x dup]
  // Records.
  std::vector<CrossStats> seeding_stats;  // per (step, block) of the seeding pass
  SeedingResult seeding;
  std::vector<SelfStats> gating_stats;  // per (step, block) of the gating pass
  GatingResult gating;
  std::vector<int64_t> edit_tokens;         // source token of each row of [V_P ; V_E x dup]
  std::vector<torch::Tensor> step_latents;  // [1, N_i, C] after each step's paste
  std::vector<CrossStats> pruning_stats;    // the pruning step's cross statistics
  SeedingResult pruning_seeding;            // S' (positions)
  std::vector<SelfStats> pruning_conflict_stats, pruning_condition_stats;
  GatingResult pruning_conflict, pruning_condition;  // V_conflict, V_cond (positions)
  TokenSet pruning_removed;                          // positions removed at the pruning step
};

// Token selection alone (used by the edit and by the selection benchmarks).
struct Selection {
  SeedingResult seeding;
  GatingResult gating;
  TokenSet editable;
  int dit_forwards = 0;
  int64_t stats_bytes_peak = 0;
  int64_t explicit_maps_bytes = 0;
};
Selection select_tokens(model::TripoSGDiT& dit, const sampling::RectifiedFlowScheduler& scheduler,
                        const torch::Tensor& latents, const torch::Tensor& cond_source,
                        const torch::Tensor& mask_source, const EditParams& params,
                        const EditProgress& progress = {}, EditProbe* probe = nullptr);

// Drift-aware Token Pruning's set algebra (paper eq. pruning): the positions of the edit loop's
// token list [V_P ; V_E copies] to remove, V_E <- V_E \ (V_conflict \ V_cond), restricted to the
// editable positions [n_fixed, n_now). Empty (with a warning) when it would remove every one.
TokenSet pruned_tokens(const TokenSet& conflict, const TokenSet& condition, int64_t n_fixed,
                       int64_t n_now);

// The iteration order of CPython's list(set(range(n)) - set(removed)) (removed: sorted, unique,
// inside [0, n)), the authors' ordering of V_P: CPython's set (3.7 and later) re-stated for int
// keys (hash(k) = k): open addressing, 9 linear probes then perturbed probing, growth to the next
// power of two above 4x the entries when 3/5 full; the difference copies the left set and
// discards when it is more than 4x the right one, else inserts the survivors into a new set.
std::vector<int64_t> python_set_difference(int64_t n, const TokenSet& removed);

// RePaint's paste after step i of the loop (paper eq. repaint): the preserved rows (flex 0) take
// the source re-noised to the next timestep, (1 - sigma') x0 + sigma' eps, or x0 itself after the
// last step; the editable rows (flex 1) keep the sampler's update.
torch::Tensor repaint_paste(const sampling::RectifiedFlowScheduler& scheduler, int step,
                            int num_steps, const torch::Tensor& latents, const torch::Tensor& clean,
                            const torch::Tensor& noise, const torch::Tensor& flex);

// The whole edit. `editable_override` replaces token selection (oracle baselines, tests).
EditResult edit_latents(model::TripoSGDiT& dit, const sampling::RectifiedFlowScheduler& scheduler,
                        const torch::Tensor& latents, const torch::Tensor& cond_source,
                        const torch::Tensor& cond_edit, const torch::Tensor& mask_source,
                        const torch::Tensor& mask_edit, const EditParams& params,
                        const std::optional<TokenSet>& editable_override = std::nullopt,
                        const EditProgress& progress = {}, EditProbe* probe = nullptr);

}  // namespace vecset::edit
