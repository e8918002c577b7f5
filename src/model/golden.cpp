#include "model/golden.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <set>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "model/dit.h"
#include "model/vae.h"

namespace vecset::model {

bool GoldenReport::ok() const {
  for (const auto& c : checks)
    if (!c.pass) return false;
  return !checks.empty();
}

std::vector<GoldenGroup> GoldenReport::groups() const {
  std::vector<GoldenGroup> out;
  std::map<std::string, size_t> at;
  for (const auto& c : checks) {
    auto it = at.find(c.group);
    if (it == at.end()) {
      it = at.emplace(c.group, out.size()).first;
      out.push_back({c.group, 0, c.tol, 0, 0});
    }
    auto& g = out[it->second];
    g.max_abs = std::max(g.max_abs, c.max_abs);
    g.count += 1;
    g.failed += c.pass ? 0 : 1;
  }
  return out;
}

void GoldenReport::append(const GoldenReport& other) {
  checks.insert(checks.end(), other.checks.begin(), other.checks.end());
  inputs.insert(inputs.end(), other.inputs.begin(), other.inputs.end());
  unchecked.insert(unchecked.end(), other.unchecked.begin(), other.unchecked.end());
}

double golden_tolerance(const std::string& group) {
  static const std::map<std::string, double> tol{
      {"vae.embed", 2e-5},  {"vae.encoder", 2e-5}, {"vae.posterior", 2e-5}, {"vae.decoder", 2e-5},
      {"vae.logits", 2e-5}, {"vae.probs", 1e-5},   {"vae.fps", 0.0},        {"dit.temb", 1e-5},
      {"dit.blocks", 5e-5}, {"dit.output", 5e-5},  {"dit.probs", 1e-5},     {"dit.cfg", 5e-4},
      {"dit.loop", 1e-3},   {"structure", 0.0}};
  auto it = tol.find(group);
  VECSET_CHECK(it != tol.end(), ErrorCode::kUsage, "unknown golden tolerance group ", group);
  return it->second;
}

namespace {

constexpr double kGoldenCfgScale = 7.0;
constexpr double kBf16PeakFraction = 1.0 / 32.0;  // a.cfg_noise_pred = out[0] + 7 (out[1] - out[0])

// Case files: tracks which keys were used, and compares tensors.
class CaseFile {
 public:
  CaseFile(const std::string& path, std::string label, const GoldenOptions& options)
      : st_(path),
        label_(std::move(label)),
        rtol_(options.rtol),
        bf16_(options.bf16 || options.bf16_rounded_fp32),
        rounded_(options.bf16_rounded_fp32 && !options.bf16) {}

  // The dtype the models compute in; the inputs that the pipeline casts to it (latents,
  // condition) come through model_input(), rounded to bf16 in the rounded-fp32 mode; points stay
  // float32 as in the pipeline.
  torch::ScalarType dtype() const {
    return bf16_ && !rounded_ ? torch::kBFloat16 : torch::kFloat32;
  }
  torch::Tensor model_input(const std::string& key) {
    auto t = input(key);
    return bf16_ ? t.to(torch::kBFloat16).to(dtype()) : t;
  }
  // A module built in dtype(); in the rounded-fp32 mode loaded in bf16 and then widened.
  template <typename M>
  M prepare(M module) const {
    if (rounded_) module->to(torch::kFloat32);
    return module;
  }
  torch::ScalarType load_dtype() const { return bf16_ ? torch::kBFloat16 : torch::kFloat32; }
  bool bf16() const { return bf16_; }

  bool has(const std::string& key) const { return st_.contains(key); }
  torch::Tensor input(const std::string& key, torch::ScalarType dtype = torch::kFloat32) {
    VECSET_CHECK(st_.contains(key), ErrorCode::kNotFound, st_.path(), ": missing case tensor ",
                 key);
    if (!used_.count(key)) report_.inputs.push_back(label_ + ":" + key);
    used_.insert(key);
    return st_.load(key, dtype);
  }
  // Compares when the file holds `key`; returns whether it did.
  bool check(const std::string& key, const torch::Tensor& ours, const std::string& group) {
    if (!st_.contains(key)) return false;
    used_.insert(key);
    GoldenCheck c;
    c.file = label_;
    c.name = key;
    c.group = group;
    c.tol = golden_tolerance(group);
    const bool integral =
        st_.info(key).dtype == io::DType::kI64 || st_.info(key).dtype == io::DType::kI32;
    auto golden = st_.load(key, integral ? torch::kInt64 : torch::kFloat64);
    if (!ours.defined() || ours.sizes() != golden.sizes()) {
      c.max_abs = std::numeric_limits<double>::infinity();
      c.note = str("shape ", ours.defined() ? io::shape_str(ours.sizes().vec()) : "(none)",
                   ", golden ", io::shape_str(golden.sizes().vec()));
    } else {
      auto a = ours.detach().to(torch::kCPU, torch::kFloat64);
      auto b = golden.to(torch::kFloat64);
      // In bf16 the tolerance is relative to the tensor's peak: 8 bf16 steps (2^-5) of the
      // largest golden magnitude, or the group's fp32 tolerance when that is larger.
      if (bf16_ && b.numel())
        c.tol = std::max(c.tol, kBf16PeakFraction * b.abs().max().item<double>());
      auto diff = (a - b).abs();
      c.max_abs = diff.numel() ? diff.max().item<double>() : 0.0;
      const bool finite = diff.numel() == 0 || torch::isfinite(diff).all().item<bool>();
      c.pass = finite && (diff <= c.tol + rtol_ * b.abs()).all().item<bool>();
      if (!finite) c.note = "non-finite values";
    }
    if (!c.pass && c.note.empty()) c.note = "above tolerance";
    report_.checks.push_back(c);
    return true;
  }
  std::set<std::string> prefixes() const {
    std::set<std::string> p;
    for (const auto& t : st_.tensors()) p.insert(t.name.substr(0, t.name.find('.')));
    return p;
  }
  GoldenReport finish() {
    for (const auto& t : st_.tensors())
      if (!used_.count(t.name)) report_.unchecked.push_back(label_ + ":" + t.name);
    return report_;
  }

 private:
  io::SafeTensors st_;
  std::string label_;
  double rtol_;
  bool bf16_, rounded_;
  std::set<std::string> used_;
  GoldenReport report_;
};

// Records explicit attention probabilities under the golden names, for the keys a file holds.
class ProbsRecorder : public AttentionObserver {
 public:
  ProbsRecorder(const CaseFile& file, std::string prefix, int decoder_cross_block)
      : file_(file), prefix_(std::move(prefix)), cross_block_(decoder_cross_block) {}
  void observe(const AttentionTap& tap) override {
    std::string base;
    if (tap.site == AttentionSite::kVaeDecoder && tap.block == cross_block_)
      base = "cross_attn_probs";
    else
      base = str("block", tap.block, ".", attention_kind_name(tap.kind), "_attn_probs");
    const std::string key = prefix_ + base;
    if (file_.has(key)) heads_[key].push_back(attention_probs(tap));  // [B, H, q, k]
    if (file_.has(key + "_mean")) means_[key + "_mean"].push_back(attention_probs_mean(tap));
  }
  // Chunks of one map are concatenated along the query axis.
  std::map<std::string, torch::Tensor> maps() const {
    std::map<std::string, torch::Tensor> out;
    for (const auto& [k, v] : heads_) out[k] = torch::cat(v, 2);
    for (const auto& [k, v] : means_) out[k] = torch::cat(v, 1);
    return out;
  }

 private:
  const CaseFile& file_;
  std::string prefix_;
  int cross_block_;
  std::map<std::string, std::vector<torch::Tensor>> heads_, means_;
};

std::string vae_group(const std::string& name) {
  if (name == "kv_embed" || name == "q_embed" || name == "query_points" || name == "query_embed")
    return "vae.embed";
  if (name == "moments") return "vae.posterior";
  if (name == "logits") return "vae.logits";
  return name == "out" || name.rfind("block", 0) == 0 ? "vae.encoder" : "vae.decoder";
}

}  // namespace

GoldenReport run_golden_vae(const std::string& dir, const GoldenOptions& options) {
  torch::NoGradGuard no_grad;
  ModelFolder folder(dir);
  CaseFile f(fs::join(folder.dir(kVae), "cases.safetensors"), "vae/cases.safetensors", options);
  TripoSGVAE vae = f.prepare(load_vae(folder, torch::TensorOptions().dtype(f.load_dtype())));
  const int L = static_cast<int>(vae->config().num_layers_decoder);

  torch::Tensor latent_sample;
  if (f.has("enc.surface")) {
    auto surface = f.input("enc.surface");                       // [B, Np, 6]
    auto choice = f.input("enc.rng_choice_idx", torch::kInt64);  // [4T]
    const int64_t B = surface.size(0), M = choice.size(0);
    // Tokens: ratio 1/4 of the candidates, as the reference FPS.
    const int64_t T = (M + 3) / 4;
    auto local = TripoSGVAEImpl::fps_local(surface, choice, T);  // [B, T]
    auto flat = (local + torch::arange(B, torch::kInt64).unsqueeze(1) * M).flatten();
    f.check("enc.fps_idx", flat, "vae.fps");
    auto query_idx = choice.index_select(0, local.flatten()).view({B, T});
    TensorTrace trace;
    ProbsRecorder probs(f, "enc.", -1);
    auto post = vae->encode(surface, query_idx, &probs, &trace);
    for (const auto& [name, t] : trace) f.check("enc." + name, t, vae_group(name));
    for (const auto& [name, t] : probs.maps()) f.check(name, t, "vae.probs");
    f.check("enc.posterior_mean", post.mean, "vae.posterior");
    f.check("enc.posterior_logvar", post.logvar, "vae.posterior");
    f.check("enc.posterior_std", post.std, "vae.posterior");
    if (f.has("enc.sample_eps")) {
      latent_sample = post.sample_with(f.input("enc.sample_eps").to(post.mean.scalar_type()));
      f.check("enc.latent_sample", latent_sample, "vae.posterior");
    }
  }
  for (const auto& p : f.prefixes()) {
    if (!f.has(p + ".latent") || !f.has(p + ".query_xyz")) continue;
    const std::string pre = p + ".";
    // The autoencode case decodes the encoder's sample: check that it is ours too.
    if (p == "ae" && latent_sample.defined())
      f.check(pre + "latent", latent_sample, "vae.posterior");
    auto latent = f.model_input(pre + "latent");
    auto xyz = f.input(pre + "query_xyz");  // float32, as the pipeline's query points
    TensorTrace trace;
    ProbsRecorder probs(f, pre, L);
    auto cache = vae->prepare(latent, &probs, &trace);
    const int64_t chunk =
        options.decode_chunk > 0 ? options.decode_chunk : std::max<int64_t>(1, xyz.size(1));
    vae->query(cache, xyz, chunk, &probs, &trace);
    for (const auto& [name, t] : trace) {
      const std::string g = name == "query_embed" ? "vae.embed"
                            : name == "logits"    ? "vae.logits"
                                                  : "vae.decoder";
      f.check(pre + name, t, g);
    }
    for (const auto& [name, t] : probs.maps()) f.check(name, t, "vae.probs");
  }
  return f.finish();
}

GoldenReport run_golden_transformer(const std::string& dir, const GoldenOptions& options) {
  torch::NoGradGuard no_grad;
  ModelFolder folder(dir);
  CaseFile f(fs::join(folder.dir(kTransformer), "cases.safetensors"),
             "transformer/cases.safetensors", options);
  TripoSGDiT dit =
      f.prepare(load_transformer(folder, torch::TensorOptions().dtype(f.load_dtype())));
  for (const auto& p : f.prefixes()) {
    const std::string pre = p + ".";
    if (f.has(pre + "hidden_states") && f.has(pre + "timestep") &&
        f.has(pre + "encoder_hidden_states")) {
      auto x = f.model_input(pre + "hidden_states");
      auto t = f.input(pre + "timestep");
      auto cond = f.model_input(pre + "encoder_hidden_states");
      TensorTrace trace;
      ProbsRecorder probs(f, pre, -1);
      auto out = dit->forward(x, t, cond, &probs, &trace);
      for (const auto& [name, v] : trace) {
        std::string g = "dit.blocks";
        if (name == "temb" || name == "temb_sinusoid") g = "dit.temb";
        if (name == "output") g = "dit.output";
        f.check(pre + name, v, g);
      }
      for (const auto& [name, v] : probs.maps()) f.check(name, v, "dit.probs");
      if (f.has(pre + "cfg_noise_pred") && out.size(0) == 2)
        f.check(pre + "cfg_noise_pred",
                out[0].unsqueeze(0) + kGoldenCfgScale * (out[1] - out[0]).unsqueeze(0), "dit.cfg");
    }
    if (f.has(pre + "latents_init")) {
      auto x = f.input(pre + "latents_init");          // [1, N, C]
      auto emb = f.model_input(pre + "image_embeds");  // [1, M, D]
      auto ts = f.input(pre + "timesteps");            // [S]
      auto sig = f.input(pre + "sigmas");              // [S + 1]
      const double g = f.input(pre + "guidance_scale").item<double>();
      auto cond = torch::cat({torch::zeros_like(emb), emb}, 0);  // [uncond; cond]
      for (int64_t i = 0; i < ts.size(0); ++i) {
        const std::string s = pre + "step" + std::to_string(i) + ".";
        auto t = ts[i];
        f.check(s + "t", t.reshape({1}), "dit.loop");
        auto xm = f.bf16() ? x.to(torch::kBFloat16).to(f.dtype()) : x;
        auto v = dit->forward(torch::cat({xm, xm}, 0), t.reshape({1}).expand({2}), cond)
                     .to(torch::kFloat32);
        auto guided = (v[0] + g * (v[1] - v[0])).unsqueeze(0);
        f.check(s + "noise_pred", guided, "dit.loop");
        x = x.to(torch::kFloat32) + (sig[i] - sig[i + 1]) * guided;
        f.check(s + "latents", x, "dit.loop");
      }
    }
  }
  return f.finish();
}

namespace {
void check_manifest(const std::string& path, const torch::nn::Module& module, GoldenReport& r) {
  auto m = fs::read_json(path, "golden manifest");
  GoldenCheck c;
  c.file = path.substr(path.find_last_of('/') + 1);
  c.name = "keys, shapes, num_params";
  c.group = "structure";
  auto ours = io::state_dict_shapes(module);
  const auto& tensors = m.at("tensors");
  std::string diff;
  if (ours.size() != tensors.size()) diff = str(ours.size(), " tensors, manifest ", tensors.size());
  for (size_t i = 0; diff.empty() && i < ours.size(); ++i) {
    const auto name = tensors[i].at("name").get<std::string>();
    const auto shape = tensors[i].at("shape").get<std::vector<int64_t>>();
    if (ours[i].name != name || ours[i].shape != shape)
      diff = str("tensor ", i, ": ", ours[i].name, " ", io::shape_str(ours[i].shape), ", manifest ",
                 name, " ", io::shape_str(shape));
  }
  const int64_t n = io::count_parameters(module);
  if (diff.empty() && n != m.at("num_params").get<int64_t>())
    diff = str(n, " parameters, manifest ", m.at("num_params").get<int64_t>());
  c.pass = diff.empty();
  c.max_abs = c.pass ? 0 : 1;
  c.note = diff;
  r.checks.push_back(c);
}
}  // namespace

GoldenReport run_golden_manifests(const std::string& dir) {
  GoldenReport r;
  const auto meta = torch::TensorOptions().device(torch::kMeta).dtype(torch::kFloat32);
  const std::string pv = fs::join(dir, "manifest-vae.json");
  if (fs::exists(pv)) {
    auto cfg = TripoSGVAEConfig::from_json(fs::read_json(pv, "golden manifest").at("config"), pv);
    TripoSGVAE vae(cfg, meta);
    check_manifest(pv, *vae, r);
  }
  const std::string pt = fs::join(dir, "manifest-transformer.json");
  if (fs::exists(pt)) {
    auto cfg = TripoSGDiTConfig::from_json(fs::read_json(pt, "golden manifest").at("config"), pt);
    TripoSGDiT dit(cfg, meta);
    check_manifest(pt, *dit, r);
  }
  return r;
}

GoldenReport run_golden(const std::string& dir, const GoldenOptions& options) {
  fs::require_dir(dir, "golden folder");
  GoldenReport r;
  bool any = false;
  if (fs::exists(fs::join(dir, "vae/cases.safetensors"))) {
    r.append(run_golden_vae(dir, options));
    any = true;
  }
  if (fs::exists(fs::join(dir, "transformer/cases.safetensors"))) {
    r.append(run_golden_transformer(dir, options));
    any = true;
  }
  auto m = run_golden_manifests(dir);
  any = any || !m.checks.empty();
  r.append(m);
  VECSET_CHECK(any, ErrorCode::kNotFound, dir,
               ": no vae/cases.safetensors, transformer/cases.safetensors or manifest-*.json");
  return r;
}

}  // namespace vecset::model
