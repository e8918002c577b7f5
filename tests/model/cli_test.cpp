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
  const auto dir = stdfs::temp_directory_path() / "vecset_golden_tampered";
  stdfs::remove_all(dir);
  stdfs::copy(golden_dir(), dir, stdfs::copy_options::recursive);
  const std::string w = (dir / "vae" / "weights.safetensors").string();
  std::vector<std::pair<std::string, torch::Tensor>> tensors;
  {
    vecset::io::SafeTensors st(w);
    for (const auto& name : st.names()) {
      auto t = st.load(name);
      if (name == "decoder.proj_out.bias") t = t + 1e-3;
      tensors.emplace_back(name, t);
    }
  }
  stdfs::permissions(w, stdfs::perms::owner_write, stdfs::perm_options::add);
  vecset::io::save_safetensors(w, tensors);
  auto r = run("selftest golden " + dir.string());
  EXPECT_NE(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("FAIL"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("logits"), std::string::npos) << r.out;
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

  auto bad = run("inspect --model /nonexistent/folder");
  EXPECT_EQ(bad.code, 3) << bad.out;  // not found
}

}  // namespace
