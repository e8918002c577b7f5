#include "model/checkpoint.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <filesystem>
#include <fstream>

#include "bounded_memory.h"
#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "golden_util.h"
#include "io/safetensors.h"
#include "io/state_dict.h"
#include "model/dinov2.h"

namespace {

using namespace vecset::model;
using vecset::Error;
using vecset::ErrorCode;
namespace stdfs = std::filesystem;

std::string fresh_dir(const std::string& name) {
  auto d = stdfs::temp_directory_path() / "vecset_model_test" / name;
  stdfs::remove_all(d);
  stdfs::create_directories(d);
  return d.string();
}

TripoSGVAEConfig tiny_vae() {
  TripoSGVAEConfig c;
  c.latent_channels = 4;
  c.num_attention_heads = 2;
  c.width_encoder = 8;
  c.width_decoder = 12;
  c.num_layers_encoder = 1;
  c.num_layers_decoder = 1;
  c.embed_frequency = 2;
  return c;
}

// A model folder with a tiny VAE whose weights file holds `tensors`.
std::string write_vae_folder(const std::string& name,
                             const std::vector<std::pair<std::string, torch::Tensor>>& tensors,
                             const std::string& file = "diffusion_pytorch_model.safetensors") {
  const std::string root = fresh_dir(name);
  stdfs::create_directories(root + "/vae");
  vecset::fs::write_json_atomic(root + "/vae/config.json", tiny_vae().to_json());
  vecset::io::save_safetensors(root + "/vae/" + file, tensors);
  return root;
}

std::vector<std::pair<std::string, torch::Tensor>> tiny_state() {
  torch::manual_seed(4);
  TripoSGVAE vae(tiny_vae());
  return vecset::io::state_dict(*vae);
}

std::pair<ErrorCode, std::string> error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return {e.code(), e.what()};
  }
  return {static_cast<ErrorCode>(0), "did not throw"};  // 0: no code, so no expectation passes
}

TEST(UnitCheckpoint, LoadsAWrittenFolderStrictly) {
  auto state = tiny_state();
  const std::string root = write_vae_folder("ok", state);
  ModelFolder folder(root);
  auto vae = load_vae(folder);
  auto loaded = vecset::io::state_dict(*vae);
  ASSERT_EQ(loaded.size(), state.size());
  for (size_t i = 0; i < state.size(); ++i)
    EXPECT_TRUE(torch::equal(loaded[i].second, state[i].second)) << state[i].first;
  // Also under the other accepted file names.
  ModelFolder alt(write_vae_folder("alt", state, "model.safetensors"));
  EXPECT_NE(alt.weights_path(kVae).find("model.safetensors"), std::string::npos);
}

TEST(UnitCheckpoint, RejectsMissingExtraAndMisShapedKeys) {
  auto state = tiny_state();
  {
    auto s = state;
    const std::string gone = s[3].first;
    s.erase(s.begin() + 3);
    auto [code, msg] = error_of([&] { load_vae(ModelFolder(write_vae_folder("missing", s))); });
    EXPECT_EQ(code, ErrorCode::kCorrupt);
    EXPECT_NE(msg.find("missing: " + gone), std::string::npos) << msg;
  }
  {
    auto s = state;
    s.emplace_back("decoder.extra.weight", torch::zeros({2}));
    auto [code, msg] = error_of([&] { load_vae(ModelFolder(write_vae_folder("extra", s))); });
    EXPECT_EQ(code, ErrorCode::kCorrupt);
    EXPECT_NE(msg.find("unexpected: decoder.extra.weight"), std::string::npos) << msg;
  }
  {
    auto s = state;
    s[0].second = torch::zeros({s[0].second.size(0) + 1, s[0].second.size(1)});
    auto [code, msg] = error_of([&] { load_vae(ModelFolder(write_vae_folder("shape", s))); });
    EXPECT_EQ(code, ErrorCode::kCorrupt);
    EXPECT_NE(msg.find("mis-shaped: " + s[0].first), std::string::npos) << msg;
  }
}

TEST(UnitCheckpoint, TruncatedFileAndMissingPiecesAreClearErrors) {
  auto state = tiny_state();
  const std::string root = write_vae_folder("trunc", state);
  const std::string w = root + "/vae/diffusion_pytorch_model.safetensors";
  stdfs::resize_file(w, stdfs::file_size(w) - 16);
  auto [code, msg] = error_of([&] { load_vae(ModelFolder(root)); });
  EXPECT_EQ(code, ErrorCode::kCorrupt) << msg;

  EXPECT_EQ(error_of([] { ModelFolder f("/nonexistent/model"); }).first, ErrorCode::kNotFound);
  auto r2 = write_vae_folder("nodit", state);
  auto [c2, m2] = error_of([&] { load_transformer(ModelFolder(r2)); });
  EXPECT_EQ(c2, ErrorCode::kNotFound);
  EXPECT_NE(m2.find("transformer"), std::string::npos) << m2;

  stdfs::remove(r2 + "/vae/diffusion_pytorch_model.safetensors");
  auto [c3, m3] = error_of([&] { load_vae(ModelFolder(r2)); });
  EXPECT_EQ(c3, ErrorCode::kNotFound);
  EXPECT_NE(m3.find("model.safetensors"), std::string::npos) << m3;

  auto cfg = tiny_vae().to_json();
  cfg.erase("width_decoder");
  vecset::fs::write_json_atomic(r2 + "/vae/config.json", cfg);
  auto [c4, m4] = error_of([&] { ModelFolder(r2).vae_config(); });
  EXPECT_EQ(c4, ErrorCode::kCorrupt);
  EXPECT_NE(m4.find("width_decoder"), std::string::npos) << m4;
  EXPECT_NE(m4.find("config.json"), std::string::npos) << m4;
}

TEST(UnitCheckpoint, ManifestListsComponentsAndMissingFiles) {
  auto state = tiny_state();
  const std::string root = write_vae_folder("manifest", state);
  stdfs::create_directories(root + "/scheduler");
  vecset::fs::write_json_atomic(root + "/scheduler/scheduler_config.json", {{"shift", 1.0}});
  auto m = ModelFolder(root).manifest();
  const auto& c = m.at("components");
  EXPECT_TRUE(c.at("vae").at("present").get<bool>());
  int64_t n = 0;
  for (const auto& [k, t] : state) n += t.numel();
  EXPECT_EQ(c.at("vae").at("num_params").get<int64_t>(), n);
  EXPECT_EQ(c.at("vae").at("dtypes").at("F32").get<int64_t>(), int64_t(state.size()));
  EXPECT_EQ(c.at("vae").at("config").at("width_decoder").get<int64_t>(), 12);
  EXPECT_FALSE(c.at("transformer").at("present").get<bool>());
  EXPECT_TRUE(c.at("scheduler").at("present").get<bool>());
  auto missing = m.at("missing").get<std::vector<std::string>>();
  EXPECT_EQ(missing, (std::vector<std::string>{"transformer/", "image_encoder_dinov2/",
                                               "feature_extractor_dinov2/"}));
}

TEST(ParityCheckpoint, GoldenFolderLoadsWithWeightsSafetensors) {
  if (!vecset::testing::have_golden()) GTEST_SKIP();
  ModelFolder f(vecset::testing::golden_dir());
  auto dit = load_transformer(f);
  auto vae = load_vae(f);
  EXPECT_EQ(dit->config().width, 64);
  EXPECT_EQ(vae->config().width_decoder, 96);
  auto m = f.manifest();
  EXPECT_EQ(m.at("components").at("transformer").at("num_tensors").get<int64_t>(), 138);
  EXPECT_EQ(m.at("components").at("vae").at("num_tensors").get<int64_t>(), 109);
  EXPECT_EQ(m.at("components").at("transformer").at("num_params").get<int64_t>(),
            vecset::io::count_parameters(*dit));
}

// Configs that ask for 10^6 layers are refused by field, before a module is built; a config within
// the ranges whose layers need more bytes than its weights file has is refused before it is built
// (in a child whose memory may grow by 256 MB: 512 layers of width 1024 would take over 20 GB).
TEST(UnitCheckpoint, ConfigsAskingForHugeModelsAreRefusedBeforeBuilding) {
  nlohmann::json dit = {{"num_attention_heads", 4},
                        {"width", 64},
                        {"in_channels", 8},
                        {"num_layers", 1000000},
                        {"cross_attention_dim", 32}};
  VECSET_EXPECT_REFUSED_WITHIN(
      [&] { TripoSGDiT m(TripoSGDiTConfig::from_json(dit, "dit.json")); }, 256, ErrorCode::kCorrupt,
      "dit.json: config field \"num_layers\" is 1000000; expected 1 to 512");
  auto vae = tiny_vae().to_json();
  vae["num_layers_decoder"] = 1000000;
  VECSET_EXPECT_REFUSED_WITHIN([&] { TripoSGVAE m(TripoSGVAEConfig::from_json(vae, "vae.json")); },
                               256, ErrorCode::kCorrupt,
                               "config field \"num_layers_decoder\" is 1000000; expected 0 to 512");
  const nlohmann::json dino = {{"num_hidden_layers", 1000000}};
  VECSET_EXPECT_REFUSED_WITHIN([&] { Dinov2Model m(Dinov2Config::from_json(dino, "dino.json")); },
                               256, ErrorCode::kCorrupt,
                               "config field \"num_hidden_layers\" is 1000000; expected 0 to 512");
  dit["num_layers"] = 2;
  dit["width"] = 1 << 20;
  vecset::testing::expect_error([&] { TripoSGDiTConfig::from_json(dit, "dit.json"); },
                                ErrorCode::kCorrupt, "\"width\" is 1048576; expected 1 to 16384");

  if (!vecset::testing::have_golden()) GTEST_SKIP() << "no golden data";
  const std::string root = fresh_dir("huge_config");
  stdfs::remove_all(root);
  stdfs::copy(vecset::testing::golden_dir(), root, stdfs::copy_options::recursive);
  const std::string cfg = root + "/transformer/config.json";
  auto j = vecset::fs::read_json(cfg, "config");
  j["num_layers"] = 512;
  j["width"] = 1024;
  stdfs::permissions(cfg, stdfs::perms::owner_write, stdfs::perm_options::add);
  vecset::fs::write_json_atomic(cfg, j);
  VECSET_EXPECT_REFUSED_WITHIN([&] { load_transformer(ModelFolder(root)); }, 256, ErrorCode::kShape,
                               "the config needs at least 536870912 parameters (1073741824 bytes)");
}

}  // namespace
