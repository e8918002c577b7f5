// Whole-command tests of `vecset selftest golden` and `vecset inspect` (skipped when the program
// has not been built).
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <torch/torch.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.h"
#include "core/fs.h"
#include "golden_util.h"
#include "io/safetensors.h"
#include "io/state_dict.h"

namespace {

namespace stdfs = std::filesystem;
using vecset::testing::golden_dir;
using vecset::testing::have_golden;

using vecset::testing::CliRun;

constexpr double kDitOutputScale = 2.2e-5;

CliRun run(const std::string& args) {
  return vecset::testing::run_vecset(args);
}

class E2EModelCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!stdfs::exists(VECSET_BINARY)) GTEST_SKIP() << "no program at " << VECSET_BINARY;
    if (!have_golden()) GTEST_SKIP() << "no golden data";
  }
};

TEST_F(E2EModelCli, SelftestGoldenPassesOnTheGoldenFolder) {
  auto r = run("selftest golden " + golden_dir());
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("dit.output"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("vae.logits"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(" 0 failed"), std::string::npos) << r.out;
}

TEST_F(E2EModelCli, SelftestGoldenFailsOnATamperedWeight) {
  const std::string dir = vecset::testing::tampered_golden_copy(
      "vecset_golden_tampered", "vae",
      {{"decoder.proj_out.bias", [](torch::Tensor t) { return t + 1e-3; }}});
  auto r = run("selftest golden " + dir);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("logits"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("tensors outside tolerance"), std::string::npos) << r.out;
}

// The DiT's output scaled by 1 + kDitOutputScale: an error proportional to the values, of the size
// of the LayerNorm/RMSNorm eps mistakes (6e-5 to 7e-5 at the largest outputs). The absolute 5e-5
// catches it; a relative term of 1e-5 on top would let it through.
TEST_F(E2EModelCli, SelftestGoldenFailsOnADitOffByAnEpsSizedError) {
  const std::string dir = vecset::testing::tampered_golden_copy(
      "vecset_golden_tampered_dit", "transformer",
      {{"proj_out.weight", [](torch::Tensor t) { return t * (1 + kDitOutputScale); }},
       {"proj_out.bias", [](torch::Tensor t) { return t * (1 + kDitOutputScale); }}});
  auto r = run("selftest golden " + dir + " --all");
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.out.find("FAIL transformer/cases.safetensors:a.output"), std::string::npos) << r.out;
  // The VAE is untouched and passes.
  EXPECT_EQ(r.out.find("FAIL vae/"), std::string::npos) << r.out;
}

TEST_F(E2EModelCli, InspectLoadsAndWritesJson) {
  const auto json = (stdfs::temp_directory_path() / "vecset_inspect.json").string();
  stdfs::remove(json);
  auto r = run("inspect --model " + golden_dir() + " --load --json " + json);
  ASSERT_EQ(r.code, 0) << r.out;
  auto j = vecset::fs::read_json(json, "inspect json");
  const auto& c = j.at("components");
  EXPECT_TRUE(c.at("transformer").at("loaded").get<bool>());
  EXPECT_TRUE(c.at("vae").at("loaded").get<bool>());
  EXPECT_EQ(c.at("transformer").at("params").get<int64_t>(),
            c.at("transformer").at("num_params").get<int64_t>());
  EXPECT_GT(c.at("vae").at("params").get<int64_t>(), 0);
  EXPECT_FALSE(c.at("image_encoder_dinov2").at("present").get<bool>());
  EXPECT_NE(r.out.find("missing:"), std::string::npos) << r.out;

  const auto json2 = (stdfs::temp_directory_path() / "vecset_inspect_absent.json").string();
  stdfs::remove(json2);
  vecset::testing::expect_cli_failure(run("inspect --model /nonexistent/folder --json " + json2), 3,
                                      "/nonexistent/folder", {json2});
}

}  // namespace
