// The shipped vecset-tiny model (models/vecset-tiny): strict load through the model-folder
// reader, and behaviour on a held-out toy shape.
#include <gtest/gtest.h>

#include <filesystem>

#include "core/fs.h"
#include "model/checkpoint.h"
#include "model/image_processor.h"
#include "sampling/sampler.h"
#include "sampling/scheduler.h"
#include "toy/world.h"
#include "train/toy_data.h"
#include "train/vae_train.h"

namespace {

namespace stdfs = std::filesystem;
using namespace vecset;

const std::string kTiny = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";

TEST(UnitTinyModel, FolderIsCompleteAndSmall) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  model::ModelFolder folder(kTiny);
  auto manifest = folder.manifest();
  EXPECT_TRUE(manifest["missing"].empty()) << manifest["missing"].dump();
  uintmax_t bytes = 0;
  for (const auto& e : stdfs::recursive_directory_iterator(kTiny))
    if (e.is_regular_file()) bytes += e.file_size();
  EXPECT_LE(bytes, 25u * 1000 * 1000);
  EXPECT_TRUE(fs::exists(fs::join(kTiny, "MODEL_CARD.md")));
}

TEST(UnitTinyModel, LoadsStrictlyAndRunsOnAHeldOutShape) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  torch::NoGradGuard ng;
  model::ModelFolder folder(kTiny);
  auto vae = model::load_vae(folder);
  auto dit = model::load_transformer(folder);
  auto enc = model::load_image_encoder(folder);
  model::BitImageProcessor proc(
      model::BitImageProcessorConfig::load(folder.config_path(model::kFeatureExtractor)));
  auto sched = sampling::SchedulerConfig::load(folder.config_path(model::kScheduler));
  ASSERT_EQ(dit->config().in_channels, vae->config().latent_channels);
  ASSERT_EQ(dit->config().cross_attention_dim, enc->config().hidden_size);

  train::ToyDataOptions o;
  o.surface_points = 4096;
  o.near_points = 3000;
  o.uniform_points = 3000;
  o.image_size = static_cast<int>(enc->config().image_size);
  const uint64_t seed = toy::kEvalSeedBase + 4242;
  train::ToyData d = train::sample_toy_shapes(seed, 2, o);
  // VAE round trip: the decoded field has the sign of the truth away from the surface, and it is
  // this shape's latent that gives it (another shape's latent agrees clearly less).
  auto post = train::encode_shapes(*vae, d, {0, 1}, 2048, 256, seed);
  EXPECT_EQ(post.mean.sizes(), (std::vector<int64_t>{2, 256, vae->config().latent_channels}));
  auto agreement = [&](int latent, int shape) {
    auto q = d.uniform[shape].to(torch::kFloat32);  // [U, 4]
    auto field =
        vae->decode(post.mean.narrow(0, latent, 1), q.narrow(1, 0, 3).unsqueeze(0)).reshape({-1});
    auto sdf = q.select(1, 3);
    auto far = sdf.abs() > 0.03;
    return ((field > 0) == (sdf < 0)).masked_select(far).to(torch::kFloat32).mean().item<float>();
  };
  const float own = agreement(0, 0), other = agreement(1, 0);
  EXPECT_GT(own, 0.95f);
  EXPECT_GT(own, other + 0.02f) << "own " << own << ", other " << other;
  // The normalised latents are roughly standardised.
  const float s = post.mean.std().item<float>();
  EXPECT_GT(s, 0.5f);
  EXPECT_LT(s, 2.0f);

  // Image -> latents: a short guided sampling run produces finite latents of the right scale.
  Image img(o.image_size, o.image_size, 3);
  auto u8 = d.images[0].to(torch::kFloat32).div(255.f).contiguous();
  std::memcpy(img.data.data(), u8.data_ptr<float>(), img.data.size() * sizeof(float));
  auto cond = enc->forward(proc.preprocess(img));
  sampling::VelocityFn fn = [&](const torch::Tensor& x, const torch::Tensor& t,
                                const torch::Tensor& c) { return dit->forward(x, t, c); };
  sampling::FlowSampler sampler(fn, sampling::RectifiedFlowScheduler(sched));
  sampling::SamplerOptions so;
  so.num_steps = 8;
  so.guidance_scale = 3.0;
  so.num_tokens = 256;
  so.channels = vae->config().latent_channels;
  auto lat = sampler.sample(cond, so);
  EXPECT_TRUE(torch::isfinite(lat).all().item<bool>());
  EXPECT_GT(lat.std().item<float>(), 0.3f);
  EXPECT_LT(lat.std().item<float>(), 3.0f);
}

}  // namespace
