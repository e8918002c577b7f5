// ParityEdit.*: vecset's official preset against the authors' own VecSet-Edit code, stage by stage
// (encoding, conditions and patch mask, seeding, gating, the duplicated token list, every RePaint
// step, pruning, the final latents and their field), on the cases of tests/data/golden/vecset_edit
// (made by scripts/golden/vecset_edit_reference.py; README.md there).
//
// vecset is fed the cases' inputs (surface samples, camera, I_S, I_E and the mask as PNG files)
// and the reference's random draws (the FPS candidates, the posterior sample, the seeding,
// gating and RePaint noise; edit::EditProbe) and runs end to end through its own front end
// (rotation and x2, FPS, VAE, image processor, DINOv2, mask mapping). Token sets must be identical;
// tensors must lie within kSpread times the reference's own fp32-vs-fp64 difference of that tensor
// (reference_error_floor.json) plus kUlp.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "core/image.h"
#include "edit/vecset_edit.h"
#include "geometry/frame.h"
#include "io/safetensors.h"
#include "model/image_processor.h"
#include "model/vae.h"
#include "sampling/pipeline.h"

namespace {
using namespace vecset;

constexpr double kSpread = 4.0;  // tolerance = kSpread * fp32-vs-fp64 spread + kUlp
constexpr double kUlp = 1e-6;    // for tensors both precisions give alike (inputs, thresholds)
const std::vector<std::string> kCases = {"head_small", "side_large", "base_nodup"};

std::string golden_dir() {
  return std::string(VECSET_TEST_DATA) + "/golden/vecset_edit";
}

struct Reference {
  std::string name;
  std::map<std::string, torch::Tensor> t;
  nlohmann::json meta;   // strength, duplicate, elevation
  nlohmann::json floor;  // tensor -> max |fp32 - fp64| of the reference, or "equal" for indices

  const torch::Tensor& at(const std::string& k) const {
    auto it = t.find(k);
    if (it == t.end()) throw std::runtime_error(name + ": no reference tensor " + k);
    return it->second;
  }
  edit::TokenSet set(const std::string& k) const { return edit::to_token_set(at(k)); }
  double tol(const std::string& k) const {
    const auto& f = floor.at(k);
    return kSpread * (f.is_number() ? f.get<double>() : 0.0) + kUlp;
  }
};

Reference load_reference(const std::string& name) {
  Reference r;
  r.name = name;
  io::SafeTensors st(golden_dir() + "/" + name + "/reference.safetensors");
  for (const auto& n : st.names()) r.t[n] = st.load_raw(n);
  r.meta = nlohmann::json::parse(st.metadata().at("case"));
  std::ifstream f(golden_dir() + "/reference_error_floor.json");
  r.floor = nlohmann::json::parse(f).at(name);
  return r;
}

// vecset on one case, with what each stage computed.
struct Run {
  torch::Tensor surface, query_idx, mean, latent, cond_s, cond_e;
  model::PatchMask mask;
  edit::EditResult result;
  edit::EditProbe probe;
  torch::Tensor sdf;
  int start = 0;           // first schedule index of the seeding pass
  std::string edit_error;  // why the edit stopped (the probe keeps the stages before it)
};

sampling::Pipeline& pipeline() {
  static std::unique_ptr<sampling::Pipeline> pipe;
  if (!pipe) pipe = std::make_unique<sampling::Pipeline>(golden_dir() + "/model");
  return *pipe;
}

Run run_case(const Reference& ref) {
  torch::NoGradGuard ng;
  auto& pipe = pipeline();
  Run run;
  const std::string dir = golden_dir() + "/" + ref.name + "/";
  // The authors' frame: reference = Ry(az) Ry(-az) Rx(-el) mesh = Rx(-el) mesh, then x2.
  const float el = ref.at("camera")[1].item<float>();
  Eigen::Matrix3f R = geometry::vecset_edit_reference_rotation(el);
  auto Rt = torch::from_blob(R.data(), {3, 3}, torch::kFloat32).clone();  // column-major: R^T
  auto s = ref.at("surface");
  run.surface =
      torch::cat({s.slice(1, 0, 3).matmul(Rt) * geometry::kBenchScale, s.slice(1, 3, 6).matmul(Rt)},
                 1)
          .unsqueeze(0);
  auto& vae = pipe.vae();
  auto candidates = ref.at("draw.candidates");
  const int64_t T = ref.at("draw.posterior_eps").size(1);
  auto pos = model::TripoSGVAEImpl::fps_local(run.surface, candidates, T);  // [1, T]
  run.query_idx = candidates.index_select(0, pos[0]);
  auto post = vae->encode(run.surface, run.query_idx.unsqueeze(0));
  run.mean = post.mean;
  run.latent = post.sample_with(ref.at("draw.posterior_eps"));
  // Conditions, and the mask as `vecset edit` reads it (grey, > 0.5) on the reference's
  // full-frame patch grid.
  run.cond_s = pipe.encode_image(read_image(dir + "source.png"));
  run.cond_e = pipe.encode_image(read_image(dir + "edited.png"));
  Image m = to_grey(read_image(dir + "mask.png"));
  for (auto& v : m.data) v = v > 0.5f ? 1.f : 0.f;
  const int patch = static_cast<int>(pipe.image_encoder()->config().patch_size);
  run.mask = model::map_mask_to_patches(m, pipe.image_processor(), patch,
                                        model::MaskMapping::kFullFrame, 0.5f);
  auto mask = run.mask.selected.to(torch::kFloat32);
  // The edit: the official preset with the case's strength and duplication, the draws given.
  auto& dit = pipe.transformer();
  auto p = edit::EditParams::preset_params(edit::Preset::kOfficial,
                                           static_cast<int>(dit->blocks.size()));
  p.repaint_strength = ref.meta.at("strength").get<double>();
  p.duplicate_editable = ref.meta.at("duplicate").get<int>();
  p.python_set_order = true;  // V_P in the order of the authors' Python set difference
  run.probe.seeding_noise = ref.at("draw.seeding_noise");
  run.probe.gating_noise = ref.at("draw.gating_noise");
  run.probe.edit_noise = ref.at("draw.edit_noise");
  sampling::RectifiedFlowScheduler sched(pipe.scheduler_config());
  run.start = sampling::RectifiedFlowScheduler::img2img_start(p.num_steps, p.seeding_pass.strength);
  try {  // a selection unlike the reference's stops at the noise of another token count
    run.result = edit::edit_latents(dit, sched, run.latent, run.cond_s, run.cond_e, mask, mask, p,
                                    std::nullopt, {}, &run.probe);
    run.sdf = vae->decode(run.result.latents, ref.at("sdf.points").unsqueeze(0))[0].squeeze(-1);
  } catch (const std::exception& e) {
    run.edit_error = e.what();
  }
  return run;
}

struct CaseData {
  Reference ref;
  Run run;
};

// Each case runs once for all the tests of this file.
const CaseData& case_data(const std::string& name) {
  static std::map<std::string, std::unique_ptr<CaseData>> cache;
  auto& c = cache[name];
  if (!c) {
    auto d = std::make_unique<CaseData>();
    d->ref = load_reference(name);
    d->run = run_case(d->ref);
    c = std::move(d);
  }
  return *c;
}

bool have_golden() {
  return std::filesystem::exists(golden_dir() + "/" + kCases.front() + "/reference.safetensors");
}

// The largest difference of one stage over its tensors, printed at the end of the stage.
class Stage {
 public:
  Stage(std::string stage, std::string name) : stage_(std::move(stage)), name_(std::move(name)) {}
  ~Stage() {
    std::printf("[parity] %-8s %-11s %3d tensors %2d sets  max |diff| %.3g (%s, tol %.3g)\n",
                stage_.c_str(), name_.c_str(), tensors_, sets_, worst_, worst_what_.c_str(),
                worst_tol_);
  }
  void close(const torch::Tensor& got, const torch::Tensor& want, double tol,
             const std::string& what) {
    ++tensors_;
    ASSERT_EQ(got.sizes(), want.sizes()) << name_ << " " << what;
    const double d =
        got.numel()
            ? (got.to(torch::kFloat64) - want.to(torch::kFloat64)).abs().max().item<double>()
            : 0.0;
    EXPECT_LE(d, tol) << name_ << " " << what << ": max |vecset - reference| " << d;
    if (d >= worst_) {
      worst_ = d;
      worst_what_ = what;
      worst_tol_ = tol;
    }
  }
  void close(double got, double want, double tol, const std::string& what) {
    close(torch::tensor({got}, torch::kFloat64), torch::tensor({want}, torch::kFloat64), tol, what);
  }
  // Token sets, or (ordered) token lists: equal element for element.
  void same(const std::vector<int64_t>& got, const std::vector<int64_t>& want,
            const std::string& what) {
    ++sets_;
    EXPECT_EQ(got, want) << name_ << " " << what << " (" << got.size() << " vs " << want.size()
                         << " tokens)";
  }

 private:
  std::string stage_, name_;
  int tensors_ = 0, sets_ = 0;
  double worst_ = 0, worst_tol_ = 0;
  std::string worst_what_ = "-";
};

torch::Tensor sum_mass(const std::vector<edit::SelfStats>& stats) {
  auto s = torch::zeros_like(stats.at(0).mass);
  for (const auto& x : stats) s += x.mass;  // sum over blocks and steps (the authors' score)
  return s;
}

const edit::CrossStats& cross_at(const std::vector<edit::CrossStats>& stats, int step, int block) {
  for (const auto& c : stats)
    if (c.step == step && c.block == block) return c;
  throw std::runtime_error("no cross statistics for step " + std::to_string(step) + " block " +
                           std::to_string(block));
}

#define SKIP_WITHOUT_GOLDEN() \
  if (!have_golden()) GTEST_SKIP() << "no golden data in " << golden_dir()
// The stages after the selection need the edit to have run to its end.
#define SKIP_CASE_IF_THE_EDIT_STOPPED()                                                       \
  if (!run.edit_error.empty()) {                                                              \
    ADD_FAILURE() << case_name << ": the edit stopped before this stage: " << run.edit_error; \
    continue;                                                                                 \
  }

TEST(ParityEdit, EncodingEqualsTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    Stage st("encode", case_name);
    st.close(run.surface, ref.at("enc.surface"), ref.tol("enc.surface"), "enc.surface");
    // FPS picks the same rows (the reference's rows at vecset's indices, exactly).
    st.close(ref.at("enc.surface")[0].index_select(0, run.query_idx).slice(1, 0, 3),
             ref.at("enc.query_xyz"), 0.0, "enc.query_xyz");
    st.close(run.mean, ref.at("enc.posterior_mean"), ref.tol("enc.posterior_mean"),
             "enc.posterior_mean");
    st.close(run.latent, ref.at("enc.latent"), ref.tol("enc.latent"), "enc.latent");
  }
}

TEST(ParityEdit, ConditionsAndPatchMaskEqualTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    Stage st("images", case_name);
    st.close(run.cond_s, ref.at("cond.source"), ref.tol("cond.source"), "cond.source");
    st.close(run.cond_e, ref.at("cond.edited"), ref.tol("cond.edited"), "cond.edited");
    st.same(edit::to_token_set(run.mask.selected),
            edit::to_token_set(ref.at("mask.patches").to(torch::kBool)), "mask.patches");
  }
}

TEST(ParityEdit, SeedingEqualsTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    Stage st("seeding", case_name);
    const auto& P = run.probe;
    const auto& kl = ref.at("seeding.layer_kl");        // [S, 20]
    const auto& layers = ref.at("seeding.layers");      // [S, 8], by falling sharpness
    const auto& block = ref.at("seeding.block_score");  // [S, 8, N]
    ASSERT_EQ(P.seeding.layers_per_step.size(), static_cast<size_t>(kl.size(0)));
    for (int64_t s = 0; s < kl.size(0); ++s) {
      const int step = run.start + static_cast<int>(s);
      std::vector<double> d(kl.size(1));
      for (int64_t b = 0; b < kl.size(1); ++b) d[b] = cross_at(P.seeding_stats, step, b).layer_kl;
      st.close(torch::tensor(d, torch::kFloat64), kl[s], ref.tol("seeding.layer_kl"),
               "seeding.layer_kl[" + std::to_string(s) + "]");
      std::vector<int64_t> want(layers[s].data_ptr<int64_t>(),
                                layers[s].data_ptr<int64_t>() + layers.size(1));
      std::sort(want.begin(), want.end());
      const auto& got = P.seeding.layers_per_step[s];
      st.same(edit::TokenSet(got.begin(), got.end()), want,
              "seeding.layers[" + std::to_string(s) + "]");
      for (int64_t k = 0; k < layers.size(1); ++k) {
        const int b = static_cast<int>(layers[s][k].item<int64_t>());
        st.close(cross_at(P.seeding_stats, step, b).mask_kl, block[s][k],
                 ref.tol("seeding.block_score"),
                 "seeding.block_score[" + std::to_string(s) + "][" + std::to_string(b) + "]");
      }
    }
    st.close(P.seeding.score, ref.at("seeding.score"), ref.tol("seeding.score"), "seeding.score");
    st.close(P.seeding.threshold, ref.at("seeding.threshold").item<double>(),
             ref.tol("seeding.threshold"), "seeding.threshold");
    st.same(P.seeding.tokens, ref.set("seeding.tokens"), "seeding.tokens (V_I)");
    if (run.edit_error.empty())
      st.same(run.result.seeds, ref.set("seeding.tokens"), "EditResult::seeds");
  }
}

TEST(ParityEdit, GatingEqualsTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    Stage st("gating", case_name);
    const auto& P = run.probe;
    ASSERT_FALSE(P.gating_stats.empty());
    const double n = static_cast<double>(P.gating_stats.size());  // blocks x steps
    st.close(sum_mass(P.gating_stats), ref.at("gating.score"), ref.tol("gating.score"),
             "gating.score");
    st.close(P.gating.threshold * n, ref.at("gating.threshold").item<double>(),
             ref.tol("gating.threshold"), "gating.threshold");
    st.same(P.gating.tokens, ref.set("gating.tokens"), "gating.tokens (V_E)");
    if (run.edit_error.empty())
      st.same(run.result.editable, ref.set("gating.tokens"), "EditResult::editable");
  }
}

TEST(ParityEdit, DuplicatedTokenListEqualsTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    SKIP_CASE_IF_THE_EDIT_STOPPED();
    Stage st("tokens", case_name);
    const auto& want = ref.at("edit.tokens");
    st.same(run.probe.edit_tokens,
            std::vector<int64_t>(want.data_ptr<int64_t>(), want.data_ptr<int64_t>() + want.numel()),
            "[V_P ; V_E x dup], in order");
    st.same({static_cast<int64_t>(run.result.preserved.size())},
            {ref.at("edit.fixed")[0].item<int64_t>()}, "|V_P|");
  }
}

TEST(ParityEdit, RePaintStepsEqualTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    SKIP_CASE_IF_THE_EDIT_STOPPED();
    Stage st("repaint", case_name);
    const auto& steps = run.probe.step_latents;
    size_t n = 0;
    while (ref.t.count("repaint.step" + std::to_string(n))) ++n;
    ASSERT_EQ(steps.size(), n) << case_name << ": RePaint step count";
    for (size_t i = 0; i < n; ++i) {
      const std::string k = "repaint.step" + std::to_string(i);
      st.close(steps[i], ref.at(k), ref.tol(k), k);
    }
  }
}

TEST(ParityEdit, PruningEqualsTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    SKIP_CASE_IF_THE_EDIT_STOPPED();
    Stage st("pruning", case_name);
    const auto& P = run.probe;
    ASSERT_FALSE(P.pruning_stats.empty()) << case_name << ": pruning did not run";
    const auto& kl = ref.at("pruning.layer_kl");
    std::vector<double> d(kl.size(0));
    const int step = P.pruning_stats.front().step;
    for (int64_t b = 0; b < kl.size(0); ++b) d[b] = cross_at(P.pruning_stats, step, b).layer_kl;
    st.close(torch::tensor(d, torch::kFloat64), kl, ref.tol("pruning.layer_kl"),
             "pruning.layer_kl");
    const auto& got_layers = P.pruning_seeding.layers_per_step.at(0);
    st.same(edit::TokenSet(got_layers.begin(), got_layers.end()), ref.set("pruning.layers"),
            "pruning.layers");
    st.close(P.pruning_seeding.score, ref.at("pruning.seed_score"), ref.tol("pruning.seed_score"),
             "pruning.seed_score");
    st.same(P.pruning_seeding.tokens, ref.set("pruning.seed_tokens"), "pruning.seed_tokens (S')");
    st.close(sum_mass(P.pruning_conflict_stats), ref.at("pruning.conflict_score"),
             ref.tol("pruning.conflict_score"), "pruning.conflict_score");
    st.same(P.pruning_conflict.tokens, ref.set("pruning.conflict"), "V_conflict");
    st.close(sum_mass(P.pruning_condition_stats), ref.at("pruning.condition_score"),
             ref.tol("pruning.condition_score"), "pruning.condition_score");
    st.same(P.pruning_condition.tokens, ref.set("pruning.condition"), "V_cond");
    st.same(P.pruning_removed, ref.set("pruning.removed"), "pruned positions");
    EXPECT_EQ(run.result.pruned, ref.at("pruning.removed").numel());
  }
}

TEST(ParityEdit, FinalLatentsAndFieldEqualTheReference) {
  SKIP_WITHOUT_GOLDEN();
  for (const auto& case_name : kCases) {
    const auto& ref = case_data(case_name).ref;
    const auto& run = case_data(case_name).run;
    SKIP_CASE_IF_THE_EDIT_STOPPED();
    {
      Stage st("final", case_name);
      st.close(run.result.latents, ref.at("final.latents"), ref.tol("final.latents"),
               "final.latents");
    }
    Stage st("field", case_name);
    st.close(run.sdf, ref.at("sdf.values"), ref.tol("sdf.values"), "sdf.values");
  }
}

// The cases cover what the data promises: masks of different size and place, duplication on and
// off, pruning that removes tokens, strengths other than 0.7.
TEST(ParityEdit, TheCasesCoverTheVariants) {
  if (!have_golden()) GTEST_SKIP() << "no golden data in " << golden_dir();
  std::set<int> dups;
  std::set<double> strengths;
  std::set<int64_t> mask_sizes;
  int removing = 0;
  for (const auto& name : kCases) {
    const auto ref = load_reference(name);
    dups.insert(ref.meta.at("duplicate").get<int>());
    strengths.insert(ref.meta.at("strength").get<double>());
    mask_sizes.insert(ref.at("mask.patches").sum().item<int64_t>());
    removing += ref.at("pruning.removed").numel() > 0;
  }
  EXPECT_TRUE(dups.count(1) && dups.count(3));
  EXPECT_GE(mask_sizes.size(), 3u);
  EXPECT_GE(removing, 1);
  EXPECT_TRUE(std::any_of(strengths.begin(), strengths.end(), [](double s) { return s != 0.7; }));
}

// The authors order V_P as CPython iterates list(set(range(N)) - set(V_E)); the expected
// sequences are CPython 3.11's.
TEST(UnitEditParity, PythonSetDifferenceOrderIsCPythons) {
  const edit::TokenSet keep = {6, 10, 14, 23, 24, 32, 41, 43, 50, 51, 55, 57};
  EXPECT_EQ(edit::python_set_difference(64, edit::complement(keep, 64)),
            (std::vector<int64_t>{32, 6, 41, 10, 43, 14, 50, 51, 55, 23, 24, 57}));
  // Few removed (set_copy_and_difference) and many kept: ascending.
  std::vector<int64_t> all40;
  for (int64_t k = 0; k < 40; ++k)
    if (k != 3 && k != 7 && k != 30) all40.push_back(k);
  EXPECT_EQ(edit::python_set_difference(40, {3, 7, 30}), all40);
  EXPECT_EQ(edit::python_set_difference(20, {}).size(), 20u);
  EXPECT_TRUE(edit::python_set_difference(5, {0, 1, 2, 3, 4}).empty());
}

}  // namespace
