#include "train/dit_train.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <sstream>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "toy/rng.h"
#include "toy/world.h"
#include "train/ema.h"
#include "train/encoder_pretrain.h"
#include "train/export.h"
#include "train/image_tokens.h"
#include "train/run.h"

namespace vecset::train {

DitTrainOptions::DitTrainOptions()
    : dit(tiny_dit_config(16, tiny_dinov2_config().hidden_size)), encoder(tiny_dinov2_config()) {}

nlohmann::json DitTrainOptions::to_json() const {
  return {{"dit", dit.to_json()},
          {"encoder", dinov2_config_json(encoder)},
          {"image_size", image_size},
          {"num_tokens", num_tokens},
          {"surface_points", surface_points},
          {"latent_draws", latent_draws},
          {"batch", batch},
          {"lr", lr},
          {"warmup", warmup},
          {"min_lr_ratio", min_lr_ratio},
          {"weight_decay", weight_decay},
          {"grad_clip", grad_clip},
          {"cond_drop", cond_drop},
          {"logit_mean", logit_mean},
          {"logit_std", logit_std},
          {"seed", seed},
          {"steps", steps},
          {"checkpoint_every", checkpoint_every},
          {"log_every", log_every},
          {"val_shapes", val_shapes},
          {"export_dtype", export_dtype},
          {"pos_init", pos_init},
          {"ema_decay", ema_decay},
          {"schedule", schedule_kind},
          {"cooldown", cooldown},
          {"align_weight", align_weight},
          {"align_head", align_head},
          {"align_heads", align_heads},
          {"align_sigma_min", align_sigma_min},
          {"align_sigma_max", align_sigma_max},
          {"align_std", align_std},
          {"init_from", init_from},
          {"encoder_pretrain_steps", encoder_pretrain_steps},
          {"freeze_encoder", freeze_encoder}};
}

void DitTrainOptions::check() const {
  auto usage = [](bool ok, const std::string& field, const std::string& expected, auto value) {
    if (!ok) {
      std::ostringstream v;
      v << value;
      fail(ErrorCode::kUsage, "train dit: ", field, ": expected ", expected, ", got ", v.str());
    }
  };
  usage(pos_init == "normal" || pos_init == "sincos", "pos_init (--pos-init)",
        "'normal' or 'sincos'", pos_init);
  usage(ema_decay == 0 || (ema_decay > 0 && ema_decay < 1), "ema_decay (--ema-decay)",
        "0 (off) or a value in (0, 1)", ema_decay);
  usage(schedule_kind == "cosine" || schedule_kind == "constant", "schedule (--schedule)",
        "'cosine' or 'constant'", schedule_kind);
  usage(cooldown >= 0 && cooldown <= steps, "cooldown (--cooldown)",
        "0 .. steps (" + std::to_string(steps) + ")", cooldown);
  usage(align_weight >= 0, "align_weight (--align-weight)", ">= 0", align_weight);
  usage(align_head >= 0 && align_head < dit.num_attention_heads, "align_head (--align-head)",
        "0 .. " + std::to_string(dit.num_attention_heads - 1), align_head);
  usage(align_heads >= 1 && align_head + align_heads <= dit.num_attention_heads,
        "align_heads (--align-heads)",
        "1 .. " + std::to_string(dit.num_attention_heads - align_head) +
            " (heads from align_head on)",
        align_heads);
  usage(align_sigma_min >= 0 && align_sigma_min <= align_sigma_max && align_sigma_max <= 1,
        "align_sigma_min/max (--align-sigma)", "0 <= min <= max <= 1",
        std::to_string(align_sigma_min) + "/" + std::to_string(align_sigma_max));
  usage(align_std > 0, "align_std (--align-std)", "> 0 patches", align_std);
  usage(encoder_pretrain_steps >= 0, "encoder_pretrain_steps (--encoder-pretrain-steps)", ">= 0",
        encoder_pretrain_steps);
}

DitTrainOptions DitTrainOptions::from_json(const nlohmann::json& j) {
  DitTrainOptions o;
  try {
    o.dit = model::TripoSGDiTConfig::from_json(j.at("dit"), "dit train options");
    o.encoder = model::Dinov2Config::from_json(j.at("encoder"), "dit train options");
    o.image_size = j.at("image_size");
    o.num_tokens = j.at("num_tokens");
    o.surface_points = j.at("surface_points");
    o.latent_draws = j.at("latent_draws");
    o.batch = j.at("batch");
    o.lr = j.at("lr");
    o.warmup = j.at("warmup");
    o.min_lr_ratio = j.at("min_lr_ratio");
    o.weight_decay = j.at("weight_decay");
    o.grad_clip = j.at("grad_clip");
    o.cond_drop = j.at("cond_drop");
    o.logit_mean = j.at("logit_mean");
    o.logit_std = j.at("logit_std");
    o.seed = j.at("seed");
    o.steps = j.at("steps");
    o.checkpoint_every = j.at("checkpoint_every");
    o.log_every = j.at("log_every");
    o.val_shapes = j.at("val_shapes");
    o.export_dtype = j.at("export_dtype");
    // Fields added with the training aids; checkpoints written before them are the defaults.
    o.pos_init = j.value("pos_init", o.pos_init);
    o.ema_decay = j.value("ema_decay", o.ema_decay);
    o.schedule_kind = j.value("schedule", o.schedule_kind);
    o.cooldown = j.value("cooldown", o.cooldown);
    o.align_weight = j.value("align_weight", o.align_weight);
    o.align_head = j.value("align_head", o.align_head);
    o.align_heads = j.value("align_heads", o.align_heads);
    o.align_sigma_min = j.value("align_sigma_min", o.align_sigma_min);
    o.align_sigma_max = j.value("align_sigma_max", o.align_sigma_max);
    o.align_std = j.value("align_std", o.align_std);
    o.init_from = j.value("init_from", o.init_from);
    o.encoder_pretrain_steps = j.value("encoder_pretrain_steps", o.encoder_pretrain_steps);
    o.freeze_encoder = j.value("freeze_encoder", o.freeze_encoder);
  } catch (const nlohmann::json::exception& e) {
    fail(ErrorCode::kCorrupt, "dit train options: ", e.what());
  }
  return o;
}

torch::Tensor preprocess_images(const torch::Tensor& images_u8,
                                const model::BitImageProcessor& processor) {
  VECSET_CHECK(
      images_u8.dim() == 4 && images_u8.size(3) == 3 && images_u8.scalar_type() == torch::kUInt8,
      ErrorCode::kShape, "preprocess_images: expected [S, H, W, 3] uint8, got ", images_u8.sizes());
  std::vector<torch::Tensor> out;
  const int64_t S = images_u8.size(0);
  for (int64_t i = 0; i < S; ++i) {
    auto im = images_u8[i].contiguous();
    model::ImageU8 u(static_cast<int>(im.size(1)), static_cast<int>(im.size(0)), 3);
    std::memcpy(u.data.data(), im.data_ptr<uint8_t>(), u.data.size());
    out.push_back(processor.preprocess(u)[0]);
  }
  return torch::stack(out);
}

LatentSet encode_latent_set(model::TripoSGVAEImpl& vae, const ToyData& data,
                            const model::BitImageProcessor& processor, int64_t draws,
                            int64_t surface_points, int64_t num_tokens, uint64_t seed) {
  torch::NoGradGuard no_grad;
  const int64_t S = data.size(), C = vae.config().latent_channels;
  LatentSet set;
  set.mean = torch::empty({S, draws, num_tokens, C});
  set.logvar = torch::empty({S, draws, num_tokens, C});
  set.points = torch::empty({S, draws, num_tokens, 3});
  log::Progress progress("encode latents", S * draws, 5.0);
  int64_t done = 0;
  for (int64_t d = 0; d < draws; ++d) {
    for (int64_t s = 0; s < S; s += 32) {
      std::vector<int64_t> idx;
      for (int64_t i = s; i < std::min<int64_t>(S, s + 32); ++i) idx.push_back(i);
      torch::Tensor qpts;
      auto post = encode_shapes(vae, data, idx, surface_points, num_tokens,
                                toy::mix_seed(seed, static_cast<uint64_t>(d)), &qpts);
      const int64_t n = static_cast<int64_t>(idx.size());
      set.mean.narrow(0, s, n).select(1, d).copy_(post.mean);
      set.logvar.narrow(0, s, n).select(1, d).copy_(post.logvar);
      set.points.narrow(0, s, n).select(1, d).copy_(qpts);
      done += n;
      progress.step(done);
    }
  }
  set.pixels = preprocess_images(data.images, processor);
  return set;
}

DitBatch make_dit_batch(const LatentSet& set, const DitTrainOptions& o, uint64_t seed) {
  auto gen = at::detail::createCPUGenerator(toy::mix64(seed));
  const int64_t S = set.mean.size(0), D = set.mean.size(1), B = o.batch;
  auto idx = torch::randint(S, {B}, gen, torch::kInt64);
  auto draw = torch::randint(D, {B}, gen, torch::kInt64);
  auto flat = idx * D + draw;
  auto mean = set.mean.flatten(0, 1).index_select(0, flat);  // [B, T, C]
  auto logvar = set.logvar.flatten(0, 1).index_select(0, flat);
  auto x0 = mean + (0.5 * logvar).exp() * torch::randn(mean.sizes(), gen);
  auto sigma = torch::sigmoid(o.logit_mean + o.logit_std * torch::randn({B}, gen));
  auto eps = torch::randn(mean.sizes(), gen);
  auto s3 = sigma.view({B, 1, 1});
  DitBatch b;
  b.x_t = (1 - s3) * x0 + s3 * eps;
  b.t = sigma * 1000.0;
  b.target = x0 - eps;
  b.pixels = set.pixels.index_select(0, idx);
  b.keep = (torch::rand({B}, gen) >= o.cond_drop).to(torch::kFloat32);
  b.sigma = sigma;
  if (set.points.defined()) b.points = set.points.flatten(0, 1).index_select(0, flat);
  return b;
}

torch::Tensor alignment_targets(const torch::Tensor& points, const DitTrainOptions& o) {
  model::BitImageProcessor processor(tiny_processor_config(o.image_size));
  const auto geo = processor.geometry(o.image_size, o.image_size);
  const int p = static_cast<int>(o.encoder.patch_size);
  auto uv = project_to_patches(points, geo, o.image_size, p);
  return patch_targets(uv, geo.out_w / p, geo.out_h / p, o.align_std);
}

namespace {

// Cross-entropy between one head's cross-attention over the image patches and the tokens'
// target distributions, summed over the DiT blocks, on the batch rows in `rows`. The softmax
// runs over every key (CLS included), as the model attends; the targets cover the patches only.
class AlignmentLoss : public model::AttentionObserver {
 public:
  AlignmentLoss(torch::Tensor rows, torch::Tensor targets, int64_t head, int64_t heads)
      : rows_(std::move(rows)), targets_(targets.unsqueeze(1)), head_(head), heads_(heads) {}
  void observe(const model::AttentionTap& tap) override {
    if (tap.kind != model::AttentionKind::kCross || tap.site != model::AttentionSite::kTransformer)
      return;
    auto q = tap.q.index_select(0, rows_).narrow(1, head_, heads_);  // [R, H, 1 + T, d]
    auto k = tap.k.index_select(0, rows_).narrow(1, head_, heads_);  // [R, H, 1 + P, d]
    auto logp = torch::log_softmax(torch::matmul(q, k.transpose(2, 3)) * tap.scale, -1);
    auto lp = logp.narrow(2, 1, logp.size(2) - 1).narrow(3, 1, logp.size(3) - 1);  // [R, H, T, P]
    auto ce = -(targets_ * lp).sum(-1).mean();
    total_ = total_.defined() ? total_ + ce : ce;
    ++blocks_;
  }
  torch::Tensor mean() const { return total_ / double(std::max(1, blocks_)); }
  bool any() const { return blocks_ > 0; }

 private:
  torch::Tensor rows_, targets_, total_;  // targets_ [R, 1, T, P]
  int64_t head_, heads_;
  int blocks_ = 0;
};

}  // namespace

DitLoss dit_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder, const DitBatch& b,
                 const DitTrainOptions& o) {
  torch::Tensor cond;
  {
    c10::AutoGradMode grad(!o.freeze_encoder);  // a frozen encoder builds no graph
    cond = encoder.forward(b.pixels) * b.keep.view({-1, 1, 1});
  }
  DitLoss out;
  std::unique_ptr<AlignmentLoss> align;
  if (o.align_weight > 0) {
    VECSET_CHECK(b.points.defined() && b.sigma.defined(), ErrorCode::kUsage,
                 "dit_loss: the alignment loss needs the batch's query points and sigmas");
    auto gate = (b.keep > 0.5) & (b.sigma >= o.align_sigma_min) & (b.sigma <= o.align_sigma_max);
    auto rows = gate.nonzero().reshape({-1});
    if (rows.numel() > 0)
      align = std::make_unique<AlignmentLoss>(
          rows, alignment_targets(b.points.index_select(0, rows), o), o.align_head, o.align_heads);
  }
  auto v = dit.forward(b.x_t, b.t, cond, align.get());
  auto flow = (v - b.target).pow(2).mean();
  out.flow = flow.item<double>();
  out.total = flow;
  if (align && align->any()) {
    auto a = align->mean();
    out.align = a.item<double>();
    out.total = flow + o.align_weight * a;
  }
  return out;
}

namespace {

// The velocity MSE of x0 [B, T, C] noised to sigma with noise drawn from `noise_seed`, under
// the condition `cond` (no gradient).
double velocity_mse(model::TripoSGDiTImpl& dit, const torch::Tensor& x0, const torch::Tensor& cond,
                    double sigma, uint64_t noise_seed) {
  torch::NoGradGuard no_grad;
  auto eps = torch::randn(x0.sizes(), at::detail::createCPUGenerator(noise_seed));
  auto xt = (1 - sigma) * x0 + sigma * eps;
  auto t = torch::full({x0.size(0)}, sigma * 1000.0);
  return (dit.forward(xt, t, cond) - (x0 - eps)).pow(2).mean().item<double>();
}

}  // namespace

nlohmann::json ConditionGaps::to_json() const {
  return {{"mse_true", mse_true}, {"mse_permuted", mse_permuted}, {"mse_other", mse_other},
          {"mse_zero", mse_zero}, {"cond_gap", cond_gap()},       {"pos_gap", pos_gap()}};
}

ConditionGaps condition_gaps(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder,
                             const torch::Tensor& x0, const torch::Tensor& pixels,
                             const std::vector<double>& sigmas, uint64_t seed) {
  torch::NoGradGuard no_grad;
  const int64_t B = x0.size(0);
  VECSET_CHECK(B >= 2 && pixels.size(0) == B && !sigmas.empty(), ErrorCode::kUsage,
               "condition_gaps: needs >= 2 items with images and at least one sigma");
  const int64_t patch = encoder.config().patch_size;
  auto c_true = encoder.forward(pixels);
  auto c_perm = encoder.forward(permute_patches(pixels, patch, toy::mix_seed(seed, 5)));
  auto c_other = c_true.roll(-1, 0);  // item i gets the image of item i + 1
  auto c_zero = torch::zeros_like(c_true);
  ConditionGaps g{0, 0, 0, 0};
  for (double sigma : sigmas) {
    const uint64_t noise = toy::mix_seed(seed, static_cast<uint64_t>(std::llround(sigma * 1000)));
    g.mse_true += velocity_mse(dit, x0, c_true, sigma, noise);
    g.mse_permuted += velocity_mse(dit, x0, c_perm, sigma, noise);
    g.mse_other += velocity_mse(dit, x0, c_other, sigma, noise);
    g.mse_zero += velocity_mse(dit, x0, c_zero, sigma, noise);
  }
  const double n = double(sigmas.size());
  g.mse_true /= n;
  g.mse_permuted /= n;
  g.mse_other /= n;
  g.mse_zero /= n;
  return g;
}

void make_dit_modules(const DitTrainOptions& o, model::TripoSGDiT* dit,
                      model::Dinov2Model* encoder) {
  VECSET_CHECK(o.dit.cross_attention_dim == o.encoder.hidden_size, ErrorCode::kUsage,
               "dit: cross_attention_dim ", o.dit.cross_attention_dim,
               " must equal the image encoder width ", o.encoder.hidden_size);
  VECSET_CHECK(o.image_size % o.encoder.patch_size == 0, ErrorCode::kUsage, "dit: image size ",
               o.image_size, " is not a multiple of the patch size ", o.encoder.patch_size);
  torch::manual_seed(o.seed);
  *dit = model::TripoSGDiT(o.dit);
  *encoder = model::Dinov2Model(o.encoder);
  torch::NoGradGuard no_grad;
  // Zero output layer: the velocity starts at 0 (a common, stable start for flow models).
  (*dit)->proj_out->weight.zero_();
  (*dit)->proj_out->bias.zero_();
  // Smaller random tables than the fan-in default for the learned embeddings.
  (*encoder)->embeddings->position_embeddings.normal_(0.0, 0.02);
  (*encoder)->embeddings->cls_token.normal_(0.0, 0.02);
  if (o.pos_init == "sincos") {
    auto& table = (*encoder)->embeddings->position_embeddings;  // [1, 1 + n*n, D]
    table.copy_(sincos_position_table(o.encoder.grid(), o.encoder.hidden_size));
  }
}

namespace {

LatentSet cached_latents(const std::string& run_dir, const std::string& vae_weights,
                         model::TripoSGVAEImpl& vae, const ToyData& data,
                         const model::BitImageProcessor& processor, const DitTrainOptions& o) {
  const std::string path = fs::join(run_dir, "latents.safetensors");
  const std::string key = vae_weights + ":" +
                          std::to_string(fs::read_bytes(vae_weights, "vae").size()) + ":" +
                          std::to_string(data.size()) + ":" + std::to_string(data.seeds.front()) +
                          ":" + std::to_string(o.latent_draws) + ":" + std::to_string(o.seed);
  if (fs::exists(path)) {
    io::SafeTensors st(path);
    auto it = st.metadata().find("key");
    if (it != st.metadata().end() && it->second == key && st.contains("points")) {
      LatentSet set;
      set.mean = st.load("mean");
      set.logvar = st.load("logvar");
      set.pixels = st.load("pixels");
      set.points = st.load("points");
      log::info("dit: reusing the encoded latents in ", path);
      return set;
    }
  }
  LatentSet set = encode_latent_set(vae, data, processor, o.latent_draws, o.surface_points,
                                    o.num_tokens, o.seed);
  io::save_safetensors(
      path,
      {{"mean", set.mean}, {"logvar", set.logvar}, {"pixels", set.pixels}, {"points", set.points}},
      {{"key", key}});
  return set;
}

double val_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder, const LatentSet& val,
                uint64_t seed) {
  torch::NoGradGuard no_grad;
  auto x0 = val.mean.select(1, 0);
  double total = 0;
  int n = 0;
  auto cond = encoder.forward(val.pixels);
  for (double sigma : {0.1, 0.3, 0.5, 0.7, 0.9}) {
    total +=
        velocity_mse(dit, x0, cond, sigma, toy::mix_seed(seed, static_cast<uint64_t>(sigma * 10)));
    ++n;
  }
  return total / n;
}

void export_model(const std::string& root, model::TripoSGVAEImpl& vae, model::TripoSGDiTImpl& dit,
                  model::Dinov2ModelImpl& encoder, const model::BitImageProcessorConfig& proc,
                  const sampling::SchedulerConfig& sched, torch::ScalarType dtype,
                  int64_t num_tokens) {
  write_vae(root, vae, dtype, num_tokens);
  write_transformer(root, dit, dtype);
  write_image_encoder(root, encoder, dtype);
  write_feature_extractor(root, proc);
  write_scheduler(root, sched);
  write_model_index(root);
}

// Pre-trains the encoder on the training shapes' per-patch occupancy (train/encoder_pretrain.h).
void pretrain_on_occupancy(const std::string& run_dir, const ToyData& data, const LatentSet& set,
                           const DitTrainOptions& o, model::Dinov2ModelImpl& encoder) {
  EncoderPretrainOptions eo;
  eo.steps = o.encoder_pretrain_steps;
  const int grid = static_cast<int>(o.image_size / o.encoder.patch_size);
  const int64_t S = data.size();
  eo.val_shapes = std::min<int64_t>(eo.val_shapes, std::max<int64_t>(1, S / 4));
  auto targets = torch::empty({S, int64_t(grid) * grid, int64_t(eo.rays) * eo.rays * eo.depths},
                              torch::kUInt8);
  log::Progress progress("occupancy targets", S, 5.0);
  for (int64_t i = 0; i < S; ++i) {
    targets[i].copy_(patch_occupancy(toy::generate_shape(data.seeds[size_t(i)], data.world), grid,
                                     eo.rays, eo.depths));
    progress.step(i + 1);
  }
  const auto res = pretrain_encoder(encoder, set.pixels, targets, eo, toy::mix_seed(o.seed, 13));
  nlohmann::json j = res.to_json();
  j["steps"] = eo.steps;
  j["batch"] = eo.batch;
  j["lr"] = eo.lr;
  j["rays_per_patch_side"] = eo.rays;
  j["depth_samples"] = eo.depths;
  j["val_shapes"] = eo.val_shapes;
  fs::write_json_atomic(fs::join(run_dir, "encoder_pretrain.json"), j);
}

// Starts the DiT and encoder from a model folder's weights (configs must match the run's).
void init_from_folder(const std::string& dir, const DitTrainOptions& o, model::TripoSGDiTImpl& dit,
                      model::Dinov2ModelImpl& encoder) {
  model::ModelFolder folder(dir);
  auto t = model::load_transformer(folder);
  auto e = model::load_image_encoder(folder);
  VECSET_CHECK(t->config().to_json() == o.dit.to_json(), ErrorCode::kUsage,
               "train dit: --init-from ", dir, " has DiT config ", t->config().to_json().dump(),
               ", the run asks for ", o.dit.to_json().dump());
  copy_module_state(*t, dit);
  // The encoder is copied only where its shapes allow (another patch grid: a fresh encoder).
  if (dinov2_config_json(e->config()) == dinov2_config_json(o.encoder)) {
    copy_module_state(*e, encoder);
    log::info("dit: starting the DiT and the image encoder from the weights of ", dir);
  } else {
    log::warn("dit: --init-from ", dir, ": its image encoder (",
              dinov2_config_json(e->config()).dump(), ") differs from the run's (",
              dinov2_config_json(o.encoder).dump(),
              "); only the DiT starts from the folder, the encoder starts fresh");
  }
}

}  // namespace

TrainSummary train_dit(const std::string& run_dir, const std::string& vae_model_dir,
                       const ToyData& data, DitTrainOptions o, bool resume) {
  VECSET_CHECK(o.steps > 0 && o.batch > 0 && o.checkpoint_every > 0 && o.log_every > 0,
               ErrorCode::kUsage,
               "train dit: steps, batch, checkpoint and log intervals must be > 0");
  VECSET_CHECK(data.size() > 0, ErrorCode::kUsage, "train dit: no training shapes");
  o.check();
  fs::make_dirs(run_dir);
  const std::string ckpt = fs::join(run_dir, "checkpoint.safetensors");
  const std::string csv = fs::join(run_dir, "loss.csv"), png = fs::join(run_dir, "loss.png");
  VECSET_CHECK(resume || !fs::exists(ckpt), ErrorCode::kUsage, ckpt,
               " exists: pass --resume to continue it, or choose another output folder");
  model::ModelFolder vae_folder(vae_model_dir);
  auto vae = model::load_vae(vae_folder);
  o.dit.in_channels = vae->config().latent_channels;
  o.dit.cross_attention_dim = o.encoder.hidden_size;
  VECSET_CHECK(o.image_size == static_cast<int>(data.images.size(1)), ErrorCode::kUsage,
               "train dit: image size ", o.image_size, " differs from the data's ",
               data.images.size(1));
  o.encoder.image_size = o.image_size;
  const auto proc_config = tiny_processor_config(o.image_size);
  model::BitImageProcessor processor(proc_config);

  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model encoder{nullptr};
  make_dit_modules(o, &dit, &encoder);
  const bool fresh = !(resume && fs::exists(ckpt));
  if (fresh && !o.init_from.empty()) init_from_folder(o.init_from, o, *dit, *encoder);
  LatentSet set =
      cached_latents(run_dir, vae_folder.weights_path(model::kVae), *vae, data, processor, o);
  {
    auto m = set.mean.select(1, 0);
    log::info("dit: latent mean ", m.mean().item<double>(), ", std ", m.std().item<double>(),
              ", posterior std ", (0.5 * set.logvar).exp().mean().item<double>());
  }
  if (fresh && o.encoder_pretrain_steps > 0) pretrain_on_occupancy(run_dir, data, set, o, *encoder);
  auto params = named_parameters(*dit, "transformer.");
  if (!o.freeze_encoder)
    for (auto& p : named_parameters(*encoder, "image_encoder.")) params.push_back(p);
  AdamWOptions ao;
  ao.weight_decay = o.weight_decay;
  AdamW opt(params, ao);
  std::vector<std::pair<std::string, torch::nn::Module*>> modules{{"transformer", dit.get()},
                                                                  {"image_encoder", encoder.get()}};
  // The EMA lives in modules of the same architecture, so that it is checkpointed, evaluated and
  // exported like the raw weights.
  model::TripoSGDiT ema_dit{nullptr};
  model::Dinov2Model ema_encoder{nullptr};
  std::unique_ptr<ParameterEma> ema;
  if (o.ema_decay > 0) {
    make_dit_modules(o, &ema_dit, &ema_encoder);
    copy_module_state(*dit, *ema_dit);
    copy_module_state(*encoder, *ema_encoder);
    auto shadow = named_parameters(*ema_dit, "transformer.");
    if (!o.freeze_encoder)
      for (auto& p : named_parameters(*ema_encoder, "image_encoder.")) shadow.push_back(p);
    ema = std::make_unique<ParameterEma>(shadow, o.ema_decay);
    modules.emplace_back("ema.transformer", ema_dit.get());
    modules.emplace_back("ema.image_encoder", ema_encoder.get());
  }
  model::TripoSGDiTImpl& out_dit = ema ? *ema_dit : *dit;
  model::Dinov2ModelImpl& out_encoder = ema ? *ema_encoder : *encoder;
  int64_t step = 0;
  double seconds_before = 0;
  if (!fresh) {
    auto meta = load_checkpoint(ckpt, modules, &opt);
    VECSET_CHECK(meta.kind == "dit", ErrorCode::kUsage, ckpt, ": a ", meta.kind,
                 " checkpoint, not a dit one");
    auto saved = DitTrainOptions::from_json(meta.options);
    VECSET_CHECK(saved.dit.to_json() == o.dit.to_json(), ErrorCode::kUsage, ckpt,
                 ": the checkpoint has DiT config ", saved.dit.to_json().dump(),
                 ", the run asks for ", o.dit.to_json().dump());
    step = meta.step;
    seconds_before = meta.seconds;
    log::info("resuming the dit run ", run_dir, " at step ", step);
  }
  fs::write_json_atomic(fs::join(run_dir, "options.json"), o.to_json());
  log::info("dit: ", io::count_parameters(*dit), " transformer + ", io::count_parameters(*encoder),
            " image encoder parameters, ", data.size(), " training shapes, batch ", o.batch, ", ",
            o.steps, " steps");
  ToyData val_data =
      sample_toy_shapes(toy::kEvalSeedBase + 900000, o.val_shapes, data.options_like());
  LatentSet val =
      encode_latent_set(*vae, val_data, processor, 1, o.surface_points, o.num_tokens, o.seed + 1);
  sampling::SchedulerConfig sched;
  if (vae_folder.has(model::kScheduler))
    sched = sampling::SchedulerConfig::load(vae_folder.config_path(model::kScheduler));

  LossLog lossl({"loss", "grad_norm", "val_mse", "align", "mse_true", "mse_permuted", "mse_other",
                 "mse_zero"});
  lossl.load(csv, step);
  const auto t0 = std::chrono::steady_clock::now();
  auto now_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const int64_t start = step;
  double acc_loss = 0, acc_gn = 0, acc_align = 0, last_loss = NAN;
  int64_t acc_n = 0, acc_align_n = 0;
  auto train_mode = [&] {
    dit->train();
    if (o.freeze_encoder)
      encoder->eval();
    else
      encoder->train();
  };
  train_mode();
  while (step < o.steps) {
    const double lr = lr_at(step, o.schedule());
    DitBatch batch = make_dit_batch(set, o, step_seed(o.seed, step, 1));
    opt.zero_grad();
    auto loss = dit_loss(*dit, *encoder, batch, o);
    loss.total.backward();
    const double gn = clip_grad_norm(params, o.grad_clip);
    opt.step(lr);
    if (ema) ema->update(params, step);
    ++step;
    last_loss = loss.flow;
    acc_loss += last_loss;
    acc_gn += gn;
    if (std::isfinite(loss.align)) {
      acc_align += loss.align;
      ++acc_align_n;
    }
    ++acc_n;
    const bool ckpt_now = step % o.checkpoint_every == 0 || step == o.steps;
    if (step % o.log_every == 0 || ckpt_now) {
      double vl = NAN;
      ConditionGaps gaps;
      if (ckpt_now) {
        out_dit.eval();
        out_encoder.eval();
        vl = val_loss(out_dit, out_encoder, val, o.seed + 7);
        gaps = condition_gaps(out_dit, out_encoder, val.mean.select(1, 0), val.pixels, {0.5, 0.7},
                              o.seed + 11);
      }
      const double elapsed = now_s();
      const double align_mean = acc_align_n ? acc_align / double(acc_align_n) : NAN;
      lossl.add(step, lr, seconds_before + elapsed,
                {acc_loss / acc_n, acc_gn / acc_n, vl, align_mean, gaps.mse_true, gaps.mse_permuted,
                 gaps.mse_other, gaps.mse_zero});
      const double per_step = elapsed / double(step - start);
      char buf[256];
      std::snprintf(buf, sizeof(buf), "[dit] step %lld/%lld loss %.4f lr %.2e %.2f s/step ETA %s",
                    static_cast<long long>(step), static_cast<long long>(o.steps), acc_loss / acc_n,
                    lr, per_step, format_duration(per_step * double(o.steps - step)).c_str());
      std::string extra;
      if (std::isfinite(align_mean)) extra += " align " + std::to_string(align_mean);
      if (ckpt_now) {
        char g[160];
        std::snprintf(g, sizeof(g), " val_mse %.4f cond_gap %.4f pos_gap %.4f zero_gap %.4f", vl,
                      gaps.cond_gap(), gaps.pos_gap(), gaps.mse_zero - gaps.mse_true);
        extra += g;
      }
      log::info(buf, extra);
      acc_loss = acc_gn = acc_align = 0;
      acc_n = acc_align_n = 0;
    }
    if (ckpt_now) {
      CheckpointMeta meta{"dit", step, seconds_before + now_s(), o.to_json()};
      save_checkpoint(ckpt, modules, opt, meta);
      out_dit.eval();
      out_encoder.eval();
      export_model(fs::join(run_dir, "model"), *vae, out_dit, out_encoder, proc_config, sched,
                   parse_export_dtype(o.export_dtype), o.num_tokens);
      train_mode();
      lossl.write(csv, png, {"loss", "val_mse"}, "DIT FLOW MSE");
    }
  }
  return TrainSummary{start, step, now_s(), last_loss};
}

}  // namespace vecset::train
