// The random-weight TripoSG folder of `vecset bench edit-time` (train/random_model.h): its
// decoder's field is the stated sphere; and the command end to end on the Edit3D-Bench sample
// data/chicken_racer (skipped when the program or the sample is absent): the whole edit through
// `vecset edit`'s path on the small random-weight model, with the work of the official preset.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "cli_run.h"
#include "core/fs.h"
#include "model/checkpoint.h"
#include "train/random_model.h"

namespace {

const std::string kSample = std::string(VECSET_SHARED_DIR) + "/data/chicken_racer";

TEST(UnitRandomModel, TheDecoderFieldIsTheStatedSphereAndTheFolderLoads) {
  const auto dir = (std::filesystem::temp_directory_path() / "vecset_random_model_test").string();
  std::filesystem::remove_all(dir);
  vecset::train::RandomModelOptions o;
  o.quick = true;
  o.sphere_radius = 0.6;
  const auto stamp = vecset::train::write_random_model(dir, o);
  EXPECT_GT(stamp["transformer_parameters"].get<int64_t>(), 0);
  vecset::model::ModelFolder folder(dir);
  torch::NoGradGuard ng;
  auto vae = vecset::model::load_vae(folder, torch::TensorOptions().dtype(torch::kFloat32));
  auto dit = vecset::model::load_transformer(folder, torch::TensorOptions());
  EXPECT_EQ(dit->config().cross_attention_dim, 128);
  // Any latent: the field depends on the query point alone, s (1/sqrt(1 + r^2) - 1/sqrt(1 + r0^2)),
  // s making the |field| < 0.95 shell o.sphere_band wide.
  const double s = vecset::train::sphere_field_scale(0.6, o.sphere_band);
  auto cache = vae->prepare(torch::randn({1, 512, 64}));
  const float band = static_cast<float>(o.sphere_band);
  const std::vector<float> radii = {
      0.0f,           0.3f, 0.55f, 0.65f, 0.9f, 0.6f - 2 * band, 0.6f + 2 * band, 0.6f - band / 2,
      0.6f + band / 2};
  std::vector<float> xyz;
  for (float r : radii) xyz.insert(xyz.end(), {r * 0.6f, -r * 0.8f, 0.0f});
  auto pts = torch::from_blob(xyz.data(), {1, int64_t(radii.size()), 3}, torch::kFloat32).clone();
  auto f = vae->query(cache, pts, 16).reshape({-1});
  for (size_t i = 0; i < radii.size(); ++i) {
    const double r = radii[i];
    const double expected = s * (1 / std::sqrt(1 + r * r) - 1 / std::sqrt(1 + 0.36));
    EXPECT_NEAR(f[i].item<double>(), expected, 2e-3 * s) << "r = " << r;
  }
  // Outside the shell the near-surface test fails, inside it holds (the shell is thin).
  EXPECT_GT(std::abs(f[5].item<double>()), 0.95);
  EXPECT_GT(std::abs(f[6].item<double>()), 0.95);
  EXPECT_LT(std::abs(f[7].item<double>()), 0.95);
  EXPECT_LT(std::abs(f[8].item<double>()), 0.95);
  // The same options: the folder is left as it is.
  const auto t = std::filesystem::last_write_time(dir + "/transformer/config.json");
  vecset::train::write_random_model(dir, o);
  EXPECT_EQ(std::filesystem::last_write_time(dir + "/transformer/config.json"), t);
  std::filesystem::remove_all(dir);
}

TEST(E2EBenchEditTime, AQuickRunTimesEveryStageOfTheOfficialEdit) {
  if (!vecset::fs::exists(VECSET_BINARY)) GTEST_SKIP() << "no " << VECSET_BINARY;
  if (!vecset::fs::exists(kSample + "/model.glb")) GTEST_SKIP() << "no " << kSample;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_bench_edit_time_test";
  std::filesystem::remove_all(dir);
  const std::string json = (dir / "t.json").string();
  const auto r =
      vecset::testing::run_vecset("bench edit-time --quick --sample " + kSample + " --work " +
                                  (dir / "work").string() + " --json " + json);
  ASSERT_EQ(r.code, 0) << r.out;
  const auto j = vecset::fs::read_json(json, "edit-time report");
  // Every stage ran and took time.
  for (const char* stage :
       {"images", "encode", "selection", "repaint", "decode", "keep_source", "texture"})
    EXPECT_GT(j["stage_seconds"].value(stage, 0.0), 0.0) << stage;
  // The official preset's forwards: seeding 50 steps from strength 0.5 (25), gating from 0.2
  // (10), the edit loop from 0.9 (45), and the pruning step's conditional-only forward (1).
  EXPECT_EQ(j["dit_forwards"].get<int>(), 81);
  // The pinned selection: the tokens behind the mask, every copy kept (no pruning removal).
  const int64_t n = j["source_tokens"].get<int64_t>(), e = j["editable_tokens"].get<int64_t>();
  EXPECT_EQ(n, 512);
  EXPECT_GT(e, 0);
  EXPECT_LT(e, n);
  EXPECT_EQ(j["tokens"]["output"].get<int64_t>(), (n - e) + 3 * e);
  EXPECT_EQ(j["tokens"]["pruned"].get<int64_t>(), 0);
  EXPECT_GT(j["decode"]["queries"].get<int64_t>(), 0);
  EXPECT_GT(j["peak_rss_mb"].get<double>(), 10.0);
  EXPECT_TRUE(j["dtype"] == "fp32" || j["dtype"] == "bf16") << j["dtype"];
  // The allocator policy the run had, as `vecset version` names it in the same environment.
  ASSERT_TRUE(j.contains("allocator"));
  EXPECT_EQ(j["allocator"].get<std::string>(), vecset::testing::program_allocator_policy());
  EXPECT_TRUE(std::filesystem::exists(dir / "work" / "edited.glb"));
  EXPECT_TRUE(std::filesystem::exists(dir / "work" / "model-quick" / "random_model.json"));

  // A folder that is not a sample is refused by name, before any model is written.
  const auto bad =
      vecset::testing::run_vecset("bench edit-time --quick --sample " + (dir / "nowhere").string() +
                                  " --work " + (dir / "work2").string());
  EXPECT_EQ(bad.code, 3) << bad.out;
  EXPECT_NE(bad.out.find("model.glb"), std::string::npos) << bad.out;
  EXPECT_FALSE(std::filesystem::exists(dir / "work2"));
  std::filesystem::remove_all(dir);
}

}  // namespace
