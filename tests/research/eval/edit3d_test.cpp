// The Edit3D-Bench adapter on a one-sample tree built from data/chicken_racer (the benchmark's
// file names) and the shipped vecset-tiny model.
#include "eval/edit3d.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <cstring>
#include <filesystem>

#include "core/error.h"
#include "core/fs.h"
#include "eval/metrics.h"
#include "expect_error.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;

const std::string kChicken = std::string(VECSET_SHARED_DIR) + "/data/chicken_racer";
const std::string kTiny = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";

std::string bench_tree() {
  const auto root = stdfs::temp_directory_path() / "vecset_edit3d_test";
  stdfs::remove_all(root);
  const auto obj = root / "data" / "GSO" / "chicken_racer";
  stdfs::create_directories(obj / "source_model");
  stdfs::create_directories(obj / "prompt_1");
  stdfs::copy_file(kChicken + "/model.glb", obj / "source_model" / "model.glb");
  for (const char* f : {"2d_render.png", "2d_edit.png", "2d_mask.png", "3d_edit_region.glb"})
    stdfs::copy_file(kChicken + "/" + f, obj / "prompt_1" / f);
  fs::write_json_atomic((root / "data" / "metadata.json").string(),
                        nlohmann::json::array({{{"dataset", "GSO"},
                                                {"source_model", "chicken_racer"},
                                                {"prompt_1", "a chicken in a racing car"}}}));
  return root.string();
}

TEST(UnitEdit3d, MissingMetadataIsNamed) {
  vecset::testing::expect_error([] { eval::list_edit3d_samples("/nonexistent/edit3d"); },
                                ErrorCode::kNotFound, "metadata.json");
}

TEST(E2EEdit3d, WritesPredictionsInTheBenchmarkLayout) {
  ASSERT_TRUE(fs::is_dir(kTiny)) << kTiny;
  if (!fs::exists(kChicken + "/model.glb")) GTEST_SKIP() << "no sample data at " << kChicken;
  const std::string root = bench_tree();
  const auto samples = eval::list_edit3d_samples(root + "/data");
  ASSERT_EQ(samples.size(), 1u);
  EXPECT_EQ(samples[0].prompt_dir, "prompt_1");
  EXPECT_EQ(samples[0].prompt, "a chicken in a racing car");

  sampling::Pipeline pipe(kTiny);
  eval::Edit3dOptions o;
  o.data_root = root + "/data";
  o.out_root = root + "/exp";
  o.edit.params = edit::EditParams::preset_params(
      edit::Preset::kOfficial, static_cast<int>(pipe.transformer()->blocks.size()));
  o.edit.encode.surface_points = 20480;
  o.edit.extract.resolutions = sampling::resolution_ladder(64);
  o.edit.mask_patch_threshold = 0.25f;
  // Before any edit: a summary-only pass lists the sample as missing; shard 1 of 2 has none.
  auto look = o;
  look.run = false;
  EXPECT_EQ(eval::run_edit3d(pipe, look)["missing"].size(), 1u);
  look.shards = 2;
  look.shard = 1;
  EXPECT_EQ(eval::run_edit3d(pipe, look)["samples"].get<int>(), 0);
  const auto summary = eval::run_edit3d(pipe, o);
  EXPECT_TRUE(summary["missing"].empty());
  const std::string pred = root + "/exp/vecset-edit/GSO/chicken_racer/prompt_1";
  ASSERT_TRUE(fs::exists(pred + "/result.json"));
  const auto r = fs::read_json(pred + "/result.json", "result");
  ASSERT_FALSE(r.contains("error")) << r["error"];
  EXPECT_TRUE(fs::exists(pred + "/edit.glb"));
  ASSERT_TRUE(r["unedited_chamfer"].is_number());
  const double reported = r["unedited_chamfer"].get<double>();
  EXPECT_GT(reported, 0.0);
  EXPECT_EQ(summary["unedited_chamfer_samples"].get<int>(), 1);
  EXPECT_DOUBLE_EQ(summary["unedited_chamfer"].get<double>(), reported);
  // The figure is the benchmark's recipe on the files as written: the source against edit.glb
  // read back (its parts merged, so the samples differ a little from the in-memory mesh's).
  const auto source = io::read_mesh(kChicken + "/model.glb");
  const auto region = io::read_mesh(kChicken + "/3d_edit_region.glb");
  const double read_back =
      eval::unedited_chamfer(source, io::read_mesh(pred + "/edit.glb"), &region).chamfer;
  EXPECT_NEAR(read_back, reported, 0.1 * reported + 1e-4);
  // And it says the result resembles the source outside the region: identical meshes score 0,
  // and a sphere of the source's size at its centre scores far more than the result.
  EXPECT_EQ(eval::unedited_chamfer(source, source, &region).chamfer, 0.0);
  const auto box = geometry::bounds(source);
  const auto blob = geometry::make_icosphere(4, 0.5f * box.extent().maxCoeff(), box.center());
  const double unrelated = eval::unedited_chamfer(source, blob, &region).chamfer;
  std::printf("unedited Chamfer %.5f (read back %.5f); a sphere of the source's size: %.5f\n",
              reported, read_back, unrelated);
  EXPECT_LT(reported, 0.5 * unrelated);
  // The source is kept outside the change region; the chicken is textured, so edit.glb holds the
  // kept part with its own UVs and image and the added part with vertex colours.
  ASSERT_TRUE(r.contains("keep_source"));
  if (!r["keep_source"]["region_empty"].get<bool>()) {
    const auto glb = fs::read_bytes(pred + "/edit.glb", "edit.glb");
    uint32_t len = 0;
    std::memcpy(&len, glb.data() + 12, 4);
    const auto j = nlohmann::json::parse(std::string(glb.begin() + 20, glb.begin() + 20 + len));
    ASSERT_EQ(j["meshes"][0]["primitives"].size(), 2u);
    EXPECT_TRUE(j["meshes"][0]["primitives"][0]["attributes"].contains("TEXCOORD_0"));
    EXPECT_EQ(j["images"].size(), 1u);
    EXPECT_GT(r["keep_source"]["source_faces_kept"].get<int64_t>(), 0);
  }
  EXPECT_TRUE(summary["errors"].empty());
  // A second run reuses the result instead of editing again.
  const auto again = eval::run_edit3d(pipe, o);
  EXPECT_EQ(again["unedited_chamfer"], summary["unedited_chamfer"]);
}

}  // namespace
