#include "train/vae_train.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "toy/rng.h"
#include "toy/world.h"
#include "train/ema.h"
#include "train/export.h"
#include "train/run.h"

namespace vecset::train {

VaeTrainOptions::VaeTrainOptions() : config(tiny_vae_config()) {}

nlohmann::json VaeTrainOptions::to_json() const {
  return {{"config", config.to_json()},
          {"num_tokens", num_tokens},
          {"surface_points", surface_points},
          {"queries", queries},
          {"near_fraction", near_fraction},
          {"truncation", truncation},
          {"kl_weight", kl_weight},
          {"logvar_bias_init", logvar_bias_init},
          {"batch", batch},
          {"lr", lr},
          {"warmup", warmup},
          {"min_lr_ratio", min_lr_ratio},
          {"weight_decay", weight_decay},
          {"grad_clip", grad_clip},
          {"seed", seed},
          {"steps", steps},
          {"checkpoint_every", checkpoint_every},
          {"log_every", log_every},
          {"val_shapes", val_shapes},
          {"stats_shapes", stats_shapes},
          {"export_dtype", export_dtype},
          {"init_from", init_from}};
}

VaeTrainOptions VaeTrainOptions::from_json(const nlohmann::json& j) {
  VaeTrainOptions o;
  try {
    o.config = model::TripoSGVAEConfig::from_json(j.at("config"), "vae train options");
    o.num_tokens = j.at("num_tokens");
    o.surface_points = j.at("surface_points");
    o.queries = j.at("queries");
    o.near_fraction = j.at("near_fraction");
    o.truncation = j.at("truncation");
    o.kl_weight = j.at("kl_weight");
    o.logvar_bias_init = j.at("logvar_bias_init");
    o.batch = j.at("batch");
    o.lr = j.at("lr");
    o.warmup = j.at("warmup");
    o.min_lr_ratio = j.at("min_lr_ratio");
    o.weight_decay = j.at("weight_decay");
    o.grad_clip = j.at("grad_clip");
    o.seed = j.at("seed");
    o.steps = j.at("steps");
    o.checkpoint_every = j.at("checkpoint_every");
    o.log_every = j.at("log_every");
    o.val_shapes = j.at("val_shapes");
    o.stats_shapes = j.at("stats_shapes");
    o.export_dtype = j.at("export_dtype");
    o.init_from = j.value("init_from", std::string());
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, "vae train options: ", e.what());
  }
  return o;
}

namespace {
// k distinct indices of [0, n) (a random permutation prefix).
torch::Tensor subset(int64_t n, int64_t k, torch::Generator& gen) {
  VECSET_CHECK(k <= n, ErrorCode::kUsage, "training: asked for ", k, " of ", n, " samples");
  return torch::randperm(n, gen, torch::kInt64).narrow(0, 0, k);
}
}  // namespace

VaeBatch make_vae_batch(const ToyData& data, const VaeTrainOptions& o, uint64_t seed,
                        const std::vector<int64_t>* shapes) {
  const int64_t B = shapes ? static_cast<int64_t>(shapes->size()) : o.batch;
  VECSET_CHECK(B > 0 && data.size() > 0, ErrorCode::kUsage, "vae batch: no data");
  const int64_t Np = o.surface_points, Q = o.queries;
  const int64_t Qn = std::min<int64_t>(Q, std::llround(Q * o.near_fraction)), Qu = Q - Qn;
  toy::Rng rng(seed);
  auto gen = at::detail::createCPUGenerator(toy::mix64(seed));
  std::vector<torch::Tensor> surf, pts, val, near;
  for (int64_t b = 0; b < B; ++b) {
    const int64_t s = shapes ? (*shapes)[b] : rng.index(static_cast<int>(data.size()));
    surf.push_back(data.surface[s].index_select(0, subset(data.surface.size(1), Np, gen)));
    auto nq = data.near[s].index_select(0, subset(data.near.size(1), Qn, gen));
    auto uq = data.uniform[s].index_select(0, subset(data.uniform.size(1), Qu, gen));
    auto q = torch::cat({nq, uq}, 0).to(torch::kFloat32);  // [Q, 4]
    pts.push_back(q.narrow(1, 0, 3));
    val.push_back(q.narrow(1, 3, 1));
    near.push_back(torch::cat({torch::ones({Qn}, torch::kBool), torch::zeros({Qu}, torch::kBool)}));
  }
  VaeBatch batch;
  batch.surface = torch::stack(surf).to(torch::kFloat32);
  batch.points = torch::stack(pts).contiguous();
  batch.target = (-torch::stack(val) / o.truncation).clamp(-1.0, 1.0);
  batch.near = torch::stack(near);
  // Tokens as at inference: FPS over 4T random candidates (TripoSGVAE::fps_local), one candidate
  // draw per item so that items do not share token positions.
  batch.query_idx = torch::empty({B, o.num_tokens}, torch::kInt64);
  for (int64_t b = 0; b < B; ++b) {
    auto cand = subset(Np, std::min<int64_t>(Np, 4 * o.num_tokens), gen);
    auto local = model::TripoSGVAEImpl::fps_local(batch.surface.narrow(0, b, 1), cand,
                                                  o.num_tokens);  // [1, T]
    batch.query_idx[b].copy_(cand.index_select(0, local[0]));
  }
  return batch;
}

VaeLoss vae_loss(model::TripoSGVAEImpl& vae, const VaeBatch& b, const VaeTrainOptions& o,
                 torch::Generator gen, bool sample) {
  model::Posterior post = vae.encode(b.surface, b.query_idx);
  torch::Tensor z = post.mean;
  if (sample) z = post.sample_with(torch::randn(post.mean.sizes(), gen));
  auto cache = vae.prepare(z);
  auto pred = vae.query(cache, b.points, /*chunk=*/1 << 20);  // [B, Q, 1]
  auto l1 = (pred - b.target).abs().mean();
  auto kl = 0.5 * (post.mean.pow(2) + post.std.pow(2) - 1.0 - post.logvar).mean();
  VaeLoss out;
  out.loss = l1 + o.kl_weight * kl;
  torch::NoGradGuard no_grad;
  auto agree = (pred.squeeze(-1) > 0) == (b.target.squeeze(-1) > 0);  // [B, Q]
  out.l1 = l1.item<double>();
  out.kl = kl.item<double>();
  out.sign_acc = agree.to(torch::kFloat32).mean().item<double>();
  out.near_sign_acc = agree.masked_select(b.near).to(torch::kFloat32).mean().item<double>();
  return out;
}

model::TripoSGVAE make_vae(const VaeTrainOptions& o) {
  torch::manual_seed(o.seed);
  model::TripoSGVAE vae(o.config);
  torch::NoGradGuard no_grad;
  const int64_t C = o.config.latent_channels;
  vae->quant->bias.narrow(0, C, C).fill_(o.logvar_bias_init);
  return vae;
}

nlohmann::json LatentStats::to_json() const {
  auto vec = [](const torch::Tensor& t) {
    auto c = t.to(torch::kFloat64).contiguous();
    return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
  };
  return {{"mean", vec(mean)}, {"std", vec(std)}};
}

model::Posterior encode_shapes(model::TripoSGVAEImpl& vae, const ToyData& data,
                               const std::vector<int64_t>& idx, int64_t np, int64_t num_tokens,
                               uint64_t seed, torch::Tensor* query_points) {
  std::vector<torch::Tensor> surf, qidx;
  for (int64_t s : idx) {
    auto gen = at::detail::createCPUGenerator(toy::mix_seed(seed, static_cast<uint64_t>(s)));
    auto one = data.surface[s].index_select(0, subset(data.surface.size(1), np, gen));
    surf.push_back(one.to(torch::kFloat32));
    qidx.push_back(vae.select_queries(surf.back().unsqueeze(0), num_tokens,
                                      toy::mix_seed(seed ^ 0x51u, static_cast<uint64_t>(s)))[0]);
  }
  auto surface = torch::stack(surf);
  auto query_idx = torch::stack(qidx);
  if (query_points) {
    *query_points = torch::gather(surface.narrow(2, 0, 3), 1,
                                  query_idx.unsqueeze(-1).expand({surface.size(0), num_tokens, 3}));
  }
  return vae.encode(surface, query_idx);
}

LatentStats latent_stats(model::TripoSGVAEImpl& vae, const ToyData& data, const VaeTrainOptions& o,
                         int64_t shapes) {
  torch::NoGradGuard no_grad;
  const int64_t n = std::min<int64_t>(shapes, data.size());
  VECSET_CHECK(n > 0, ErrorCode::kUsage, "latent stats: no shapes");
  std::vector<torch::Tensor> means;
  for (int64_t s = 0; s < n; s += 16) {
    std::vector<int64_t> idx;
    for (int64_t i = s; i < std::min<int64_t>(n, s + 16); ++i) idx.push_back(i);
    auto post = encode_shapes(vae, data, idx, o.surface_points, o.num_tokens, o.seed + 12345);
    means.push_back(post.mean.reshape({-1, post.mean.size(-1)}));
  }
  auto all = torch::cat(means, 0).to(torch::kFloat64);  // [n T, C]
  LatentStats st;
  st.mean = all.mean(0).to(torch::kFloat32);
  st.std = all.std(0).clamp_min(1e-6).to(torch::kFloat32);
  return st;
}

void fold_latent_normalisation(model::TripoSGVAEImpl& vae, const LatentStats& st) {
  torch::NoGradGuard no_grad;
  const int64_t C = vae.config().latent_channels;
  VECSET_CHECK(st.mean.numel() == C && st.std.numel() == C, ErrorCode::kShape,
               "latent normalisation: stats for ", st.mean.numel(), " channels, the VAE has ", C);
  auto m = st.mean.to(torch::kFloat64), s = st.std.to(torch::kFloat64);
  auto qw = vae.quant->weight, qb = vae.quant->bias;  // [2C, We], [2C]
  auto wm = qw.narrow(0, 0, C), bm = qb.narrow(0, 0, C), blv = qb.narrow(0, C, C);
  wm.copy_(wm.to(torch::kFloat64) / s.unsqueeze(1));
  bm.copy_((bm.to(torch::kFloat64) - m) / s);
  blv.copy_(blv.to(torch::kFloat64) - 2.0 * s.log());
  auto pw = vae.post_quant->weight, pb = vae.post_quant->bias;  // [Wd, C], [Wd]
  auto pw64 = pw.to(torch::kFloat64);
  pb.copy_(pb.to(torch::kFloat64) + pw64.matmul(m));
  pw.copy_(pw64 * s.unsqueeze(0));
}

model::TripoSGVAE clone_vae(model::TripoSGVAEImpl& vae) {
  model::TripoSGVAE copy(vae.config());
  torch::NoGradGuard no_grad;
  auto src = vae.named_parameters(true);
  for (auto& item : copy->named_parameters(true)) item.value().copy_(src[item.key()]);
  auto bsrc = vae.named_buffers(true);
  for (auto& item : copy->named_buffers(true)) item.value().copy_(bsrc[item.key()]);
  copy->eval();
  return copy;
}

namespace {

void export_vae(const std::string& run_dir, model::TripoSGVAEImpl& vae, const ToyData& data,
                const VaeTrainOptions& o) {
  auto stats = latent_stats(vae, data, o, o.stats_shapes);
  auto copy = clone_vae(vae);
  fold_latent_normalisation(*copy, stats);
  write_vae(fs::join(run_dir, "model"), *copy, parse_export_dtype(o.export_dtype), o.num_tokens);
  fs::write_json_atomic(fs::join(run_dir, "latent_stats.json"), stats.to_json());
}

}  // namespace

TrainSummary train_vae(const std::string& run_dir, const ToyData& data, const VaeTrainOptions& o,
                       bool resume) {
  VECSET_CHECK(o.steps > 0 && o.batch > 0 && o.checkpoint_every > 0 && o.log_every > 0,
               ErrorCode::kUsage,
               "train vae: steps, batch, checkpoint and log intervals must be > 0");
  VECSET_CHECK(data.size() > 0, ErrorCode::kUsage, "train vae: no training shapes");
  fs::make_dirs(run_dir);
  const std::string ckpt = fs::join(run_dir, "checkpoint.safetensors");
  const std::string csv = fs::join(run_dir, "loss.csv"), png = fs::join(run_dir, "loss.png");
  VECSET_CHECK(resume || !fs::exists(ckpt), ErrorCode::kUsage, ckpt,
               " exists: pass --resume to continue it, or choose another output folder");
  auto vae = make_vae(o);
  vae->train();
  auto params = named_parameters(*vae, "vae.");
  AdamWOptions ao;
  ao.weight_decay = o.weight_decay;
  AdamW opt(params, ao);
  int64_t step = 0;
  double seconds_before = 0;
  if (resume && fs::exists(ckpt)) {
    auto meta = load_checkpoint(ckpt, {{"vae", vae.get()}}, &opt);
    VECSET_CHECK(meta.kind == "vae", ErrorCode::kUsage, ckpt, ": a ", meta.kind,
                 " checkpoint, not a vae one");
    auto saved = VaeTrainOptions::from_json(meta.options);
    VECSET_CHECK(saved.config.to_json() == o.config.to_json(), ErrorCode::kUsage, ckpt,
                 ": the checkpoint has VAE config ", saved.config.to_json().dump(),
                 ", the run asks for ", o.config.to_json().dump());
    step = meta.step;
    seconds_before = meta.seconds;
    log::info("resuming the vae run ", run_dir, " at step ", step);
  } else if (!o.init_from.empty()) {
    model::ModelFolder folder(o.init_from);
    auto from = model::load_vae(folder);
    VECSET_CHECK(from->config().to_json() == o.config.to_json(), ErrorCode::kUsage,
                 "train vae: --init-from ", o.init_from, " has VAE config ",
                 from->config().to_json().dump(), ", the run asks for ", o.config.to_json().dump());
    copy_module_state(*from, *vae);
    log::info("vae: starting from the weights of ", o.init_from);
  }
  const std::vector<std::string> cols{"loss",     "l1",        "kl",     "sign_acc",
                                      "near_acc", "grad_norm", "val_l1", "val_near_acc"};
  LossLog lossl(cols);
  lossl.load(csv, step);
  fs::write_json_atomic(fs::join(run_dir, "options.json"), o.to_json());
  log::info("vae: ", io::count_parameters(*vae), " parameters, ", data.size(),
            " training shapes, batch ", o.batch, ", ", o.steps, " steps");
  // Held-out validation shapes (never trained on), fixed query draws.
  ToyData val = sample_toy_shapes(toy::kEvalSeedBase + 900000, o.val_shapes, data.options_like());
  std::vector<int64_t> val_idx;
  for (int64_t i = 0; i < val.size(); ++i) val_idx.push_back(i);
  const VaeBatch val_batch = make_vae_batch(val, o, toy::mix_seed(o.seed, 999), &val_idx);

  const auto t0 = std::chrono::steady_clock::now();
  auto now_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const int64_t start = step;
  double acc[6] = {0, 0, 0, 0, 0, 0};
  int64_t acc_n = 0;
  double last_loss = NAN;
  while (step < o.steps) {
    const double lr = lr_at(step, o.schedule());
    VaeBatch batch = make_vae_batch(data, o, step_seed(o.seed, step, 1));
    opt.zero_grad();
    VaeLoss L = vae_loss(*vae, batch, o, step_generator(o.seed, step, 2), /*sample=*/true);
    L.loss.backward();
    const double gn = clip_grad_norm(params, o.grad_clip);
    opt.step(lr);
    ++step;
    const double v[6] = {L.loss.item<double>(), L.l1, L.kl, L.sign_acc, L.near_sign_acc, gn};
    for (int k = 0; k < 6; ++k) acc[k] += v[k];
    ++acc_n;
    last_loss = v[0];
    const bool ckpt_now = step % o.checkpoint_every == 0 || step == o.steps;
    if (step % o.log_every == 0 || ckpt_now) {
      double val_l1 = NAN, val_acc = NAN;
      if (ckpt_now) {
        torch::NoGradGuard no_grad;
        vae->eval();
        VaeLoss V = vae_loss(*vae, val_batch, o, step_generator(o.seed, step, 3), false);
        vae->train();
        val_l1 = V.l1;
        val_acc = V.near_sign_acc;
      }
      std::vector<double> row;
      for (int k = 0; k < 6; ++k) row.push_back(acc[k] / double(acc_n));
      row.push_back(val_l1);
      row.push_back(val_acc);
      const double elapsed = now_s();
      lossl.add(step, lr, seconds_before + elapsed, row);
      const double per_step = elapsed / double(step - start);
      char buf[256];
      std::snprintf(buf, sizeof(buf),
                    "[vae] step %lld/%lld loss %.4f l1 %.4f kl %.3g near_acc %.3f lr %.2e "
                    "%.2f s/step ETA %s",
                    static_cast<long long>(step), static_cast<long long>(o.steps), row[0], row[1],
                    row[2], row[4], lr, per_step,
                    format_duration(per_step * double(o.steps - step)).c_str());
      log::info(buf, ckpt_now ? " val_l1 " + std::to_string(val_l1) : std::string());
      for (auto& a : acc) a = 0;
      acc_n = 0;
    }
    if (ckpt_now) {
      CheckpointMeta meta{"vae", step, seconds_before + now_s(), o.to_json()};
      save_checkpoint(ckpt, {{"vae", vae.get()}}, opt, meta);
      vae->eval();
      export_vae(run_dir, *vae, data, o);
      vae->train();
      lossl.write(csv, png, {"l1", "val_l1"}, "VAE L1");
    }
  }
  return TrainSummary{start, step, now_s(), last_loss};
}

}  // namespace vecset::train
