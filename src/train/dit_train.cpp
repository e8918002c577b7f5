#include "train/dit_train.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "core/error.h"
#include "core/fs.h"
#include "core/log.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/checkpoint.h"
#include "toy/rng.h"
#include "toy/world.h"
#include "train/export.h"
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
          {"export_dtype", export_dtype}};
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
  log::Progress progress("encode latents", S * draws, 5.0);
  int64_t done = 0;
  for (int64_t d = 0; d < draws; ++d) {
    for (int64_t s = 0; s < S; s += 32) {
      std::vector<int64_t> idx;
      for (int64_t i = s; i < std::min<int64_t>(S, s + 32); ++i) idx.push_back(i);
      auto post = encode_shapes(vae, data, idx, surface_points, num_tokens,
                                toy::mix_seed(seed, static_cast<uint64_t>(d)));
      const int64_t n = static_cast<int64_t>(idx.size());
      set.mean.narrow(0, s, n).select(1, d).copy_(post.mean);
      set.logvar.narrow(0, s, n).select(1, d).copy_(post.logvar);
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
  return b;
}

torch::Tensor dit_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder,
                       const DitBatch& b) {
  auto cond = encoder.forward(b.pixels) * b.keep.view({-1, 1, 1});
  auto v = dit.forward(b.x_t, b.t, cond);
  return (v - b.target).pow(2).mean();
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
}

namespace {

ToyDataOptions options_like(const ToyData& data) {
  ToyDataOptions d;
  d.surface_points = static_cast<int>(data.surface.size(1));
  d.near_points = static_cast<int>(data.near.size(1));
  d.uniform_points = static_cast<int>(data.uniform.size(1));
  d.image_size = static_cast<int>(data.images.size(1));
  return d;
}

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
    if (it != st.metadata().end() && it->second == key) {
      LatentSet set;
      set.mean = st.load("mean");
      set.logvar = st.load("logvar");
      set.pixels = st.load("pixels");
      log::info("dit: reusing the encoded latents in ", path);
      return set;
    }
  }
  LatentSet set = encode_latent_set(vae, data, processor, o.latent_draws, o.surface_points,
                                    o.num_tokens, o.seed);
  io::save_safetensors(path, {{"mean", set.mean}, {"logvar", set.logvar}, {"pixels", set.pixels}},
                       {{"key", key}});
  return set;
}

double val_loss(model::TripoSGDiTImpl& dit, model::Dinov2ModelImpl& encoder, const LatentSet& val,
                uint64_t seed) {
  torch::NoGradGuard no_grad;
  const int64_t B = val.mean.size(0);
  auto x0 = val.mean.select(1, 0);
  double total = 0;
  int n = 0;
  auto cond = encoder.forward(val.pixels);
  for (double sigma : {0.1, 0.3, 0.5, 0.7, 0.9}) {
    auto gen =
        at::detail::createCPUGenerator(toy::mix_seed(seed, static_cast<uint64_t>(sigma * 10)));
    auto eps = torch::randn(x0.sizes(), gen);
    auto xt = (1 - sigma) * x0 + sigma * eps;
    auto t = torch::full({B}, sigma * 1000.0);
    auto v = dit.forward(xt, t, cond);
    total += (v - (x0 - eps)).pow(2).mean().item<double>();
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

}  // namespace

TrainSummary train_dit(const std::string& run_dir, const std::string& vae_model_dir,
                       const ToyData& data, DitTrainOptions o, bool resume) {
  VECSET_CHECK(o.steps > 0 && o.batch > 0 && o.checkpoint_every > 0 && o.log_every > 0,
               ErrorCode::kUsage,
               "train dit: steps, batch, checkpoint and log intervals must be > 0");
  VECSET_CHECK(data.size() > 0, ErrorCode::kUsage, "train dit: no training shapes");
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
  auto params = named_parameters(*dit, "transformer.");
  for (auto& p : named_parameters(*encoder, "image_encoder.")) params.push_back(p);
  AdamWOptions ao;
  ao.weight_decay = o.weight_decay;
  AdamW opt(params, ao);
  const std::vector<std::pair<std::string, torch::nn::Module*>> modules{
      {"transformer", dit.get()}, {"image_encoder", encoder.get()}};
  int64_t step = 0;
  double seconds_before = 0;
  if (resume && fs::exists(ckpt)) {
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
  LatentSet set =
      cached_latents(run_dir, vae_folder.weights_path(model::kVae), *vae, data, processor, o);
  {
    auto m = set.mean.select(1, 0);
    log::info("dit: latent mean ", m.mean().item<double>(), ", std ", m.std().item<double>(),
              ", posterior std ", (0.5 * set.logvar).exp().mean().item<double>());
  }
  ToyData val_data =
      sample_toy_shapes(toy::kEvalSeedBase + 900000, o.val_shapes, options_like(data));
  LatentSet val =
      encode_latent_set(*vae, val_data, processor, 1, o.surface_points, o.num_tokens, o.seed + 1);
  sampling::SchedulerConfig sched;
  if (vae_folder.has(model::kScheduler))
    sched = sampling::SchedulerConfig::load(vae_folder.config_path(model::kScheduler));

  LossLog lossl({"loss", "grad_norm", "val_mse"});
  lossl.load(csv, step);
  const auto t0 = std::chrono::steady_clock::now();
  auto now_s = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const int64_t start = step;
  double acc_loss = 0, acc_gn = 0, last_loss = NAN;
  int64_t acc_n = 0;
  dit->train();
  encoder->train();
  while (step < o.steps) {
    const double lr = lr_at(step, o.schedule());
    DitBatch batch = make_dit_batch(set, o, step_seed(o.seed, step, 1));
    opt.zero_grad();
    auto loss = dit_loss(*dit, *encoder, batch);
    loss.backward();
    const double gn = clip_grad_norm(params, o.grad_clip);
    opt.step(lr);
    ++step;
    last_loss = loss.item<double>();
    acc_loss += last_loss;
    acc_gn += gn;
    ++acc_n;
    const bool ckpt_now = step % o.checkpoint_every == 0 || step == o.steps;
    if (step % o.log_every == 0 || ckpt_now) {
      const double vl = ckpt_now ? val_loss(*dit, *encoder, val, o.seed + 7) : NAN;
      const double elapsed = now_s();
      lossl.add(step, lr, seconds_before + elapsed, {acc_loss / acc_n, acc_gn / acc_n, vl});
      const double per_step = elapsed / double(step - start);
      char buf[256];
      std::snprintf(buf, sizeof(buf), "[dit] step %lld/%lld loss %.4f lr %.2e %.2f s/step ETA %s",
                    static_cast<long long>(step), static_cast<long long>(o.steps), acc_loss / acc_n,
                    lr, per_step, format_duration(per_step * double(o.steps - step)).c_str());
      log::info(buf, ckpt_now ? " val_mse " + std::to_string(vl) : std::string());
      acc_loss = acc_gn = 0;
      acc_n = 0;
    }
    if (ckpt_now) {
      CheckpointMeta meta{"dit", step, seconds_before + now_s(), o.to_json()};
      save_checkpoint(ckpt, modules, opt, meta);
      dit->eval();
      encoder->eval();
      export_model(fs::join(run_dir, "model"), *vae, *dit, *encoder, proc_config, sched,
                   parse_export_dtype(o.export_dtype), o.num_tokens);
      dit->train();
      encoder->train();
      lossl.write(csv, png, {"loss", "val_mse"}, "DIT FLOW MSE");
    }
  }
  TrainSummary sum;
  sum.start_step = start;
  sum.steps = step;
  sum.seconds = now_s();
  sum.last_loss = last_loss;
  return sum;
}

}  // namespace vecset::train
