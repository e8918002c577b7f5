// Training on micro configs: loss decreases on a fixed batch (overfit checks), the latent
// normalisation fold is an exact reparametrisation, resumed runs equal uninterrupted ones, and
// exported folders load strictly through the model-folder reader.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "io/safetensors.h"
#include "model/checkpoint.h"
#include "train/dit_train.h"
#include "train/export.h"
#include "train/run.h"
#include "train/toy_data.h"
#include "train/vae_train.h"

namespace {

namespace stdfs = std::filesystem;
using namespace vecset;
using namespace vecset::train;

std::string tmp_dir(const std::string& name) {
  auto d = stdfs::temp_directory_path() / ("vecset_train_" + name);
  stdfs::remove_all(d);
  stdfs::create_directories(d);
  return d.string();
}

const ToyData& micro_data() {
  static const ToyData d = [] {
    ToyDataOptions o;
    o.seed_begin = 100;
    o.count = 3;
    o.surface_points = 512;
    o.near_points = 384;
    o.uniform_points = 256;
    o.image_size = 32;
    o.mesh_resolution = 32;
    return generate_toy_data(o);
  }();
  return d;
}

VaeTrainOptions micro_vae() {
  VaeTrainOptions o;
  o.config.latent_channels = 4;
  o.config.num_attention_heads = 2;
  o.config.width_encoder = 32;
  o.config.width_decoder = 32;
  o.config.num_layers_encoder = 0;
  o.config.num_layers_decoder = 1;
  o.config.embed_frequency = 4;
  o.num_tokens = 16;
  o.surface_points = 128;
  o.queries = 256;
  o.batch = 2;
  o.lr = 3e-3;
  o.warmup = 2;
  o.val_shapes = 2;
  o.stats_shapes = 3;
  o.log_every = 1;
  return o;
}

DitTrainOptions micro_dit() {
  DitTrainOptions o;
  o.dit.width = 32;
  o.dit.num_layers = 3;
  o.dit.num_attention_heads = 2;
  o.encoder.hidden_size = 16;
  o.encoder.num_hidden_layers = 1;
  o.encoder.num_attention_heads = 2;
  o.encoder.patch_size = 8;
  o.encoder.image_size = 32;
  o.dit.cross_attention_dim = 16;
  o.dit.in_channels = 4;
  o.image_size = 32;
  o.num_tokens = 16;
  o.surface_points = 128;
  o.latent_draws = 1;
  o.batch = 3;
  o.lr = 3e-3;
  o.warmup = 2;
  o.val_shapes = 2;
  o.log_every = 1;
  return o;
}

TEST(UnitToyData, ShapesComeFromTheTrainingRangeAndCacheRoundTrips) {
  const ToyData& d = micro_data();
  ASSERT_EQ(d.size(), 3);
  EXPECT_EQ(d.seeds[0], 100u);
  EXPECT_EQ(d.surface.sizes(), (std::vector<int64_t>{3, 512, 6}));
  EXPECT_EQ(d.images.sizes(), (std::vector<int64_t>{3, 32, 32, 3}));
  // Normals are unit, surface points lie in the fitted frame.
  auto s = d.surface.to(torch::kFloat32);
  auto n = s.narrow(2, 3, 3).norm(2, 2);
  EXPECT_LT((n - 1).abs().max().item<float>(), 2e-3f);
  EXPECT_LE(s.narrow(2, 0, 3).abs().max().item<float>(), 0.91f);
  // Evaluation seeds are refused for training data.
  ToyDataOptions bad;
  bad.seed_begin = 1000000000;
  bad.count = 1;
  EXPECT_THROW(generate_toy_data(bad), Error);
  // A cache folder holds the same values.
  ToyDataOptions o;
  o.seed_begin = 100;
  o.count = 2;
  o.surface_points = 512;
  o.near_points = 384;
  o.uniform_points = 256;
  o.image_size = 32;
  o.mesh_resolution = 32;
  o.shard_size = 1;
  const std::string dir = tmp_dir("cache");
  write_toy_data(dir, o);
  ToyData back = read_toy_data(dir);
  ASSERT_EQ(back.size(), 2);
  EXPECT_TRUE(torch::equal(back.surface, d.surface.narrow(0, 0, 2)));
  EXPECT_TRUE(torch::equal(back.images, d.images.narrow(0, 0, 2)));
  EXPECT_EQ(back.families[1], d.families[1]);
}

TEST(UnitToyData, TheTurnIsPartOfTheDataAndItsValidationShapes) {
  ToyDataOptions o;
  o.seed_begin = 200;
  o.count = 2;
  o.surface_points = 256;
  o.near_points = 96;
  o.uniform_points = 64;
  o.image_size = 32;
  o.mesh_resolution = 32;
  o.shard_size = 2;
  o.max_yaw_deg = 180.f;
  o.min_tilt_deg = -10.f;
  o.max_tilt_deg = 40.f;
  const std::string dir = tmp_dir("turned");
  write_toy_data(dir, o);
  const ToyData d = read_toy_data(dir);
  EXPECT_EQ(d.world.max_yaw_deg, 180.f);
  EXPECT_EQ(d.world.max_tilt_deg, 40.f);
  const ToyDataOptions like = d.options_like();
  EXPECT_EQ(like.min_tilt_deg, -10.f);
  EXPECT_EQ(like.surface_points, 256);
  // The surface points are those of the turned shape (its analytic SDF is zero there).
  const toy::Shape shape = toy::generate_shape(200, d.world);
  auto s = d.surface[0].to(torch::kFloat32).contiguous();
  const float* p = s.data_ptr<float>();
  double worst = 0;
  for (int i = 0; i < 256; ++i)
    worst = std::max<double>(worst,
                             std::fabs(shape.sdf(toy::Vec3(p[6 * i], p[6 * i + 1], p[6 * i + 2]))));
  EXPECT_LT(worst, 2e-3);  // float16 storage
  // Another turn in the same folder is refused; an index written before the turn options existed
  // reads as the front world of v1-v2.2.
  ToyDataOptions other = o;
  other.max_yaw_deg = 34.f;
  vecset::testing::expect_error([&] { write_toy_data(dir, other); }, ErrorCode::kUsage,
                                "other options");
  auto j = o.to_json();
  j.erase("max_yaw_deg");
  j.erase("min_tilt_deg");
  j.erase("max_tilt_deg");
  const ToyDataOptions old = ToyDataOptions::from_json(j, "old index");
  EXPECT_EQ(old.max_yaw_deg, 34.f);
  EXPECT_EQ(old.max_tilt_deg, 0.f);
}

TEST(UnitVaeTrain, BatchTargetsAreTheTruncatedFieldPositiveInside) {
  auto o = micro_vae();
  auto b = make_vae_batch(micro_data(), o, 5);
  EXPECT_EQ(b.surface.sizes(), (std::vector<int64_t>{2, 128, 6}));
  EXPECT_EQ(b.query_idx.sizes(), (std::vector<int64_t>{2, 16}));
  EXPECT_EQ(b.points.sizes(), (std::vector<int64_t>{2, 256, 3}));
  EXPECT_LE(b.target.abs().max().item<float>(), 1.f);
  // Uniform queries are mostly outside (target -1), near ones straddle the surface.
  auto near = b.target.squeeze(-1).masked_select(b.near);
  EXPECT_GT((near > 0).to(torch::kFloat32).mean().item<float>(), 0.2f);
  EXPECT_LT((near > 0).to(torch::kFloat32).mean().item<float>(), 0.8f);
  auto again = make_vae_batch(micro_data(), o, 5);
  EXPECT_TRUE(torch::equal(b.points, again.points));
  EXPECT_TRUE(torch::equal(b.query_idx, again.query_idx));
}

TEST(UnitVaeTrain, OverfitsAFixedBatch) {
  auto o = micro_vae();
  auto vae = make_vae(o);
  vae->train();
  const std::vector<int64_t> shapes{0, 1};
  auto batch = make_vae_batch(micro_data(), o, 11, &shapes);
  auto params = named_parameters(*vae);
  AdamW opt(params);
  double first = 0, last = 0;
  for (int s = 0; s < 80; ++s) {
    opt.zero_grad();
    auto L = vae_loss(*vae, batch, o, step_generator(0, s, 2), true);
    L.loss.backward();
    clip_grad_norm(params, 1.0);
    opt.step(3e-3);
    if (s == 0) first = L.l1;
    last = L.l1;
  }
  // The trivial "all outside" predictor has L1 ~ 0.5 on this mix; the model must beat it clearly.
  EXPECT_LT(last, 0.6 * first) << "first " << first << " last " << last;
  EXPECT_LT(last, 0.3);
}

TEST(UnitLatentFold, IsAnExactReparametrisation) {
  auto o = micro_vae();
  auto vae = make_vae(o);
  vae->eval();
  torch::NoGradGuard ng;
  auto st = latent_stats(*vae, micro_data(), o, 3);
  auto folded = clone_vae(*vae);
  fold_latent_normalisation(*folded, st);
  auto b = make_vae_batch(micro_data(), o, 3);
  auto p0 = vae->encode(b.surface, b.query_idx);
  auto p1 = folded->encode(b.surface, b.query_idx);
  // z' = (z - m) / s and logvar' = logvar - 2 log s.
  EXPECT_TRUE(torch::allclose(p1.mean, (p0.mean - st.mean) / st.std, 1e-4, 1e-5));
  EXPECT_TRUE(torch::allclose(p1.logvar, p0.logvar - 2 * st.std.log(), 1e-4, 1e-5));
  // Decoding the folded latent gives the original field.
  auto f0 = vae->decode(p0.mean, b.points);
  auto f1 = folded->decode(p1.mean, b.points);
  EXPECT_TRUE(torch::allclose(f0, f1, 1e-4, 1e-5)) << (f0 - f1).abs().max().item<float>();
  // Over the statistics shapes the folded latents are standardised per channel.
  auto st1 = latent_stats(*folded, micro_data(), o, 3);
  EXPECT_LT(st1.mean.abs().max().item<float>(), 1e-3f);
  EXPECT_LT((st1.std - 1).abs().max().item<float>(), 1e-3f);
}

TEST(UnitVaeTrain, ResumedRunEqualsUninterruptedRunAndExportLoadsStrictly) {
  auto o = micro_vae();
  o.steps = 4;
  o.checkpoint_every = 2;
  const std::string a = tmp_dir("vae_a"), b = tmp_dir("vae_b");
  train_vae(a, micro_data(), o, false);
  auto half = o;
  half.steps = 2;
  train_vae(b, micro_data(), half, false);
  EXPECT_THROW(train_vae(b, micro_data(), o, false), Error);  // refuses to overwrite
  train_vae(b, micro_data(), o, true);
  io::SafeTensors ca(fs::join(a, "checkpoint.safetensors")),
      cb(fs::join(b, "checkpoint.safetensors"));
  ASSERT_EQ(ca.names(), cb.names());
  for (const auto& n : ca.names()) EXPECT_TRUE(torch::equal(ca.load(n), cb.load(n))) << n;
  EXPECT_EQ(read_checkpoint_meta(fs::join(b, "checkpoint.safetensors")).step, 4);
  EXPECT_TRUE(fs::exists(fs::join(b, "loss.png")));
  // loss.csv: header + 4 rows (the resumed run kept rows 1-2 and added 3-4).
  auto csv = fs::read_text(fs::join(b, "loss.csv"), "csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 5);
  model::ModelFolder folder(fs::join(a, "model"));
  auto vae = model::load_vae(folder);
  EXPECT_EQ(vae->config().latent_channels, 4);
}

TEST(UnitDitTrain, OverfitsAFixedBatchAndExportsAFullModelFolder) {
  auto vo = micro_vae();
  vo.steps = 2;
  vo.checkpoint_every = 2;
  const std::string vrun = tmp_dir("dit_vae");
  train_vae(vrun, micro_data(), vo, false);
  auto o = micro_dit();
  // Overfit: a fixed batch (fixed noise, t and condition) must be fitted.
  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model enc{nullptr};
  make_dit_modules(o, &dit, &enc);
  model::ModelFolder vf(fs::join(vrun, "model"));
  auto vae = model::load_vae(vf);
  model::BitImageProcessor proc(tiny_processor_config(32));
  auto set = encode_latent_set(*vae, micro_data(), proc, 1, o.surface_points, o.num_tokens, 0);
  EXPECT_EQ(set.mean.sizes(), (std::vector<int64_t>{3, 1, 16, 4}));
  EXPECT_EQ(set.pixels.sizes(), (std::vector<int64_t>{3, 3, 32, 32}));
  auto batch = make_dit_batch(set, o, 4);
  auto params = named_parameters(*dit, "t.");
  for (auto& p : named_parameters(*enc, "e.")) params.push_back(p);
  AdamW opt(params);
  double first = 0, last = 0;
  for (int s = 0; s < 60; ++s) {
    opt.zero_grad();
    auto loss = dit_loss(*dit, *enc, batch, o);
    loss.total.backward();
    clip_grad_norm(params, 1.0);
    opt.step(3e-3);
    if (s == 0) first = loss.flow;
    last = loss.flow;
  }
  EXPECT_LT(last, 0.5 * first) << "first " << first << " last " << last;

  // The trainer end to end: 2 updates, then a strict load of every component.
  o.steps = 2;
  o.checkpoint_every = 2;
  const std::string run = tmp_dir("dit_run");
  train_dit(run, fs::join(vrun, "model"), micro_data(), o, false);
  model::ModelFolder folder(fs::join(run, "model"));
  EXPECT_TRUE(folder.missing_files(model::kTransformer).empty());
  auto t = model::load_transformer(folder);
  auto e = model::load_image_encoder(folder);
  auto v = model::load_vae(folder);
  auto pc = model::BitImageProcessorConfig::load(folder.config_path(model::kFeatureExtractor));
  EXPECT_EQ(pc.crop_h, 32);
  EXPECT_EQ(t->config().in_channels, 4);
  torch::NoGradGuard ng;
  auto cond = e->forward(set.pixels.narrow(0, 0, 1));
  EXPECT_EQ(cond.sizes(), (std::vector<int64_t>{1, 1 + 16, 16}));
  auto out = t->forward(torch::randn({1, 16, 4}), torch::full({1}, 500.0), cond);
  EXPECT_EQ(out.sizes(), (std::vector<int64_t>{1, 16, 4}));
  EXPECT_TRUE(torch::isfinite(out).all().item<bool>());
}

// A micro VAE run shared by the DiT tests below.
const std::string& micro_vae_model() {
  static const std::string dir = [] {
    auto vo = micro_vae();
    vo.steps = 2;
    vo.checkpoint_every = 2;
    const std::string vrun = tmp_dir("dit_aids_vae");
    train_vae(vrun, micro_data(), vo, false);
    return fs::join(vrun, "model");
  }();
  return dir;
}

TEST(UnitDitTrain, ConditionGapsVanishWhenTheImagesCarryNoDifference) {
  auto o = micro_dit();
  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model enc{nullptr};
  make_dit_modules(o, &dit, &enc);
  torch::NoGradGuard ng;
  // A random DiT does read its condition: perturb its cross-attention output so it matters.
  for (auto& p : dit->named_parameters())
    if (p.key().find("attn2.to_out") != std::string::npos) p.value().normal_(0, 0.5);
  dit->proj_out->weight.normal_(0, 0.5);
  auto x0 = torch::randn({3, 16, 4});
  auto pixels = torch::randn({3, 3, 32, 32});
  auto g = condition_gaps(*dit, *enc, x0, pixels, {0.5, 0.7}, 1);
  EXPECT_GT(std::abs(g.cond_gap()), 1e-6);
  EXPECT_GT(std::abs(g.pos_gap()), 1e-6);
  EXPECT_GT(std::abs(g.mse_zero - g.mse_true), 1e-6);
  // The same image for every item: "another shape's image" is the true one.
  auto same = pixels.narrow(0, 0, 1).expand({3, 3, 32, 32}).contiguous();
  auto g_same = condition_gaps(*dit, *enc, x0, same, {0.5}, 1);
  EXPECT_NEAR(g_same.cond_gap(), 0.0, 1e-9);
  // Images made of one repeated 8x8 tile: permuting the tiles changes nothing.
  auto tiled = torch::randn({3, 3, 8, 8}).repeat({1, 1, 4, 4});
  auto g_tiled = condition_gaps(*dit, *enc, x0, tiled, {0.5}, 1);
  EXPECT_NEAR(g_tiled.pos_gap(), 0.0, 1e-9);
}

TEST(UnitDitTrain, AlignmentLossTeachesTheHeadToAttendToTheTokensPatch) {
  auto o = micro_dit();
  o.align_weight = 1.0;
  o.align_sigma_min = 0.0;
  o.align_sigma_max = 1.0;
  o.cond_drop = 0.0;
  model::TripoSGDiT dit{nullptr};
  model::Dinov2Model enc{nullptr};
  make_dit_modules(o, &dit, &enc);
  model::ModelFolder vf(micro_vae_model());
  auto vae = model::load_vae(vf);
  model::BitImageProcessor proc(tiny_processor_config(32));
  auto set = encode_latent_set(*vae, micro_data(), proc, 1, o.surface_points, o.num_tokens, 0);
  ASSERT_EQ(set.points.sizes(), (std::vector<int64_t>{3, 1, 16, 3}));
  auto batch = make_dit_batch(set, o, 4);
  auto targets = alignment_targets(batch.points, o);  // [3, 16, 16]
  EXPECT_EQ(targets.sizes(), (std::vector<int64_t>{3, 16, 16}));
  auto params = named_parameters(*dit, "t.");
  for (auto& p : named_parameters(*enc, "e.")) params.push_back(p);
  AdamW opt(params);
  double first = NAN, last = NAN;
  for (int s = 0; s < 60; ++s) {
    opt.zero_grad();
    auto loss = dit_loss(*dit, *enc, batch, o);
    ASSERT_TRUE(std::isfinite(loss.align));
    loss.total.backward();
    clip_grad_norm(params, 1.0);
    opt.step(3e-3);
    if (s == 0) first = loss.align;
    last = loss.align;
  }
  // The cross-entropy of a uniform head is log(17) + ... ~ 2.8; a trained head gets close to the
  // targets' own entropy.
  const double target_entropy = -(targets * (targets + 1e-12).log()).sum(-1).mean().item<double>();
  EXPECT_LT(last, first - 0.5) << "first " << first << " last " << last;
  EXPECT_LT(last - target_entropy, 0.5 * (first - target_entropy));
  // Several heads: the term is the mean of each head's own term.
  torch::NoGradGuard no_grad;
  const int64_t heads = o.dit.num_attention_heads;
  ASSERT_GE(heads, 2);
  double sum = 0;
  for (int64_t h = 0; h < heads; ++h) {
    auto one = o;
    one.align_head = h;
    sum += dit_loss(*dit, *enc, batch, one).align;
  }
  auto all = o;
  all.align_heads = heads;
  EXPECT_NEAR(dit_loss(*dit, *enc, batch, all).align, sum / double(heads), 1e-5);
  // Outside the noise gate the term is off.
  o.align_sigma_min = o.align_sigma_max = 1.0;  // no row has sigma exactly 1
  EXPECT_TRUE(std::isnan(dit_loss(*dit, *enc, batch, o).align));
}

TEST(UnitDitTrain, RunWithEveryAidResumesBitForBitAndExportsTheEma) {
  auto o = micro_dit();
  o.steps = 4;
  o.checkpoint_every = 2;
  o.pos_init = "sincos";
  o.ema_decay = 0.5;
  o.schedule_kind = "constant";
  o.cooldown = 2;
  o.align_weight = 0.1;
  o.export_dtype = "f32";
  const std::string a = tmp_dir("dit_aids_a"), b = tmp_dir("dit_aids_b");
  train_dit(a, micro_vae_model(), micro_data(), o, false);
  auto half = o;
  half.steps = 2;
  train_dit(b, micro_vae_model(), micro_data(), half, false);
  train_dit(b, micro_vae_model(), micro_data(), o, true);
  io::SafeTensors ca(fs::join(a, "checkpoint.safetensors")),
      cb(fs::join(b, "checkpoint.safetensors"));
  ASSERT_EQ(ca.names(), cb.names());
  for (const auto& n : ca.names()) EXPECT_TRUE(torch::equal(ca.load(n), cb.load(n))) << n;
  // The exported transformer is the EMA, not the raw weights.
  io::SafeTensors exported(fs::join(a, "model/transformer/diffusion_pytorch_model.safetensors"));
  const std::string key = "proj_out.weight";
  EXPECT_TRUE(torch::equal(exported.load(key), ca.load("ema.transformer." + key)));
  EXPECT_FALSE(torch::equal(exported.load(key), ca.load("transformer." + key)));
  // The log carries the gaps at checkpoints.
  auto csv = fs::read_text(fs::join(a, "loss.csv"), "csv");
  EXPECT_NE(csv.find("mse_permuted"), std::string::npos);
  // Bad aid settings are usage errors naming the field.
  auto bad = o;
  bad.pos_init = "learned";
  vecset::testing::expect_error(
      [&] { train_dit(tmp_dir("dit_aids_bad"), micro_vae_model(), micro_data(), bad, false); },
      ErrorCode::kUsage, "pos_init");
}

TEST(UnitDitTrain, InitFromStartsAtTheFoldersWeights) {
  auto o = micro_dit();
  o.steps = 1;
  o.checkpoint_every = 1;
  o.export_dtype = "f32";
  const std::string a = tmp_dir("dit_init_a"), b = tmp_dir("dit_init_b");
  train_dit(a, micro_vae_model(), micro_data(), o, false);
  // With a zero learning rate nothing moves, so b's export is a's.
  auto from = o;
  from.lr = 0.0;
  from.seed = 99;  // another random initialisation, overwritten by the folder's weights
  from.init_from = fs::join(a, "model");
  train_dit(b, micro_vae_model(), micro_data(), from, false);
  for (const char* file : {"transformer/diffusion_pytorch_model.safetensors",
                           "image_encoder_dinov2/model.safetensors"}) {
    io::SafeTensors ta(fs::join(a, std::string("model/") + file)),
        tb(fs::join(b, std::string("model/") + file));
    for (const auto& n : ta.names()) EXPECT_TRUE(torch::equal(ta.load(n), tb.load(n))) << n;
  }
  // Another patch grid: the DiT still starts from the folder, the encoder starts fresh.
  auto finer = from;
  finer.encoder.patch_size = o.encoder.patch_size / 2;
  const std::string c2 = tmp_dir("dit_init_patch");
  train_dit(c2, micro_vae_model(), micro_data(), finer, false);
  {
    io::SafeTensors ta(fs::join(a, "model/transformer/diffusion_pytorch_model.safetensors")),
        tb(fs::join(c2, "model/transformer/diffusion_pytorch_model.safetensors"));
    for (const auto& n : ta.names()) EXPECT_TRUE(torch::equal(ta.load(n), tb.load(n))) << n;
    io::SafeTensors ea(fs::join(a, "model/image_encoder_dinov2/model.safetensors")),
        eb(fs::join(c2, "model/image_encoder_dinov2/model.safetensors"));
    EXPECT_NE(ea.info("embeddings.position_embeddings").shape,
              eb.info("embeddings.position_embeddings").shape);
  }
  // A folder of another architecture is refused.
  auto wide = from;
  wide.dit.width = 48;
  vecset::testing::expect_error(
      [&] { train_dit(tmp_dir("dit_init_c"), micro_vae_model(), micro_data(), wide, false); },
      ErrorCode::kUsage, "--init-from");
}

TEST(UnitDitTrain, FrozenPretrainedEncoderStaysAsPretrained) {
  auto o = micro_dit();
  o.steps = 1;
  o.checkpoint_every = 1;
  o.export_dtype = "f32";
  o.encoder_pretrain_steps = 5;
  o.freeze_encoder = true;
  const std::string run = tmp_dir("dit_frozen");
  train_dit(run, micro_vae_model(), micro_data(), o, false);
  const std::string enc_file = fs::join(run, "model/image_encoder_dinov2/model.safetensors");
  const std::string dit_file =
      fs::join(run, "model/transformer/diffusion_pytorch_model.safetensors");
  io::SafeTensors e1(enc_file);
  auto pos1 = e1.load("embeddings.position_embeddings");
  auto proj1 = io::SafeTensors(dit_file).load("proj_out.weight");
  auto pre = nlohmann::json::parse(fs::read_text(fs::join(run, "encoder_pretrain.json"), "json"));
  EXPECT_EQ(pre.at("steps").get<int>(), 5);
  // The pre-training moved the encoder away from its initialisation.
  model::TripoSGDiT dit0{nullptr};
  model::Dinov2Model enc0{nullptr};
  make_dit_modules(o, &dit0, &enc0);
  EXPECT_FALSE(torch::equal(pos1, enc0->embeddings->position_embeddings.detach()));
  // Further DiT updates change the DiT, not the encoder.
  o.steps = 3;
  train_dit(run, micro_vae_model(), micro_data(), o, true);
  EXPECT_TRUE(torch::equal(io::SafeTensors(enc_file).load("embeddings.position_embeddings"), pos1));
  EXPECT_FALSE(torch::equal(io::SafeTensors(dit_file).load("proj_out.weight"), proj1));
}

}  // namespace
