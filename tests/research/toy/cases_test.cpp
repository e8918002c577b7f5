#include "toy/cases.h"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>

#include "cli_run.h"
#include "core/error.h"
#include "core/fs.h"
#include "expect_error.h"
#include "io/mesh_io.h"

namespace {
using namespace vecset::toy;
namespace stdfs = std::filesystem;

std::string tmp_dir(const std::string& name) {
  auto dir = stdfs::temp_directory_path() / "vecset_toy_test" / name;
  stdfs::remove_all(dir);
  stdfs::create_directories(dir);
  return dir.string();
}

CaseOptions fast() {
  CaseOptions o;
  o.mesh_resolution = 64;
  return o;
}

const ToyCase& shared_case() {
  static const ToyCase c = make_toy_case(kEvalSeedBase + 3, fast());
  return c;
}

TEST(UnitToyCases, ViewsDifferOnlyInsideTheMask) {
  const ToyCase& c = shared_case();
  ASSERT_EQ(c.source_view.width, 64);
  ASSERT_EQ(c.edited_view.width, 64);
  int masked = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      masked += c.mask.at(x, y, 0) > 0.5f;
      if (c.mask.at(x, y, 0) > 0.5f) continue;
      for (int k = 0; k < 3; ++k)
        ASSERT_NEAR(c.source_view.at(x, y, k), c.edited_view.at(x, y, k), c.mask_threshold)
            << x << "," << y;
    }
  EXPECT_GE(masked, 6);
  EXPECT_LT(masked, 64 * 64);
  // The edit region's silhouette is non-empty and covers most of the (undilated) difference.
  const vecset::Image raw = difference_mask(c.source_view, c.edited_view, c.mask_threshold, 0);
  int diff = 0, covered = 0;
  for (int i = 0; i < 64 * 64; ++i) {
    if (raw.data[i] == 0.f) continue;
    ++diff;
    covered += c.region_mask.data[i] > 0.5f;
  }
  EXPECT_GT(diff, 0);
  EXPECT_GE(covered, diff * 9 / 10);
}

TEST(UnitToyCases, MeshesAreInTheBenchmarkFrameAndTheRegionHoldsTheChangedPart) {
  const ToyCase& c = shared_case();
  const OrientedBox region = c.region();
  vecset::geometry::Bounds b = vecset::geometry::bounds(c.source_mesh);
  EXPECT_LE(b.max.maxCoeff(), kFitExtent / kModelScale + 1e-4f);
  EXPECT_GE(b.min.minCoeff(), -kFitExtent / kModelScale - 1e-4f);
  ASSERT_EQ(c.source_labels.size(), c.source_mesh.vertices.size());
  ASSERT_EQ(c.target_labels.size(), c.target_mesh.vertices.size());
  int changed_id = -1;
  for (const auto& p : c.parts)
    if (p.changed) changed_id = p.id;
  ASSERT_GE(changed_id, 0);
  ASSERT_EQ(c.edit.changed.size(), 1u);
  EXPECT_EQ(c.parts[changed_id].name, c.edit.changed[0]);
  // Vertices labelled with the changed part lie in the region; the source mesh away from the
  // region is on the target's surface.
  auto check = [&](const vecset::geometry::Mesh& m, const std::vector<int>& labels) {
    for (size_t v = 0; v < m.vertices.size(); ++v)
      if (labels[v] == changed_id) {
        EXPECT_TRUE(region.contains(m.vertices[v], 1e-4f));
      }
  };
  check(c.source_mesh, c.source_labels);
  check(c.target_mesh, c.target_labels);
  int outside = 0;
  for (const auto& v : c.source_mesh.vertices) {
    if (region.contains(v)) continue;
    ++outside;
    EXPECT_NEAR(c.edit.target.sdf(kModelScale * v), 0.f, 1e-4f);
  }
  EXPECT_GT(outside, 100);
  // The region mesh is the region box.
  ASSERT_EQ(c.region_mesh.vertices.size(), 8u);
  EXPECT_NEAR(vecset::geometry::signed_volume(c.region_mesh), region.volume(), 1e-6);
}

TEST(UnitToyCases, WriteReadRoundTrip) {
  const ToyCase& c = shared_case();
  const std::string dir = tmp_dir("roundtrip");
  write_toy_case(c, dir);
  const nlohmann::json j = vecset::fs::read_json(vecset::fs::join(dir, "case.json"), "case");
  EXPECT_EQ(j.at("format"), "vecset-toy-case/1");
  for (const auto& [role, name] : j.at("files").items())
    EXPECT_TRUE(vecset::fs::exists(vecset::fs::join(dir, name.get<std::string>()))) << role;
  // Its meshes are marked as toy-world objects, with the case's seed and family.
  for (const auto& [role, mark_role] :
       std::vector<std::pair<std::string, std::string>>{{"source_mesh", "source"},
                                                        {"target_mesh", "target"},
                                                        {"edit_region_mesh", "edit_region"}}) {
    const auto mark = vecset::io::toy_world_mark(
        vecset::fs::join(dir, j.at("files").at(role).get<std::string>()));
    ASSERT_TRUE(mark.is_object()) << role;
    EXPECT_EQ(mark.at("seed").get<uint64_t>(), c.seed);
    EXPECT_EQ(mark.at("family"), c.source.family);
    EXPECT_EQ(mark.at("role"), mark_role);
  }
  const ToyCase r = read_toy_case(dir);
  EXPECT_EQ(r.name, c.name);
  EXPECT_EQ(r.seed, c.seed);
  EXPECT_EQ(r.edit.description, c.edit.description);
  EXPECT_EQ(r.edit.changed, c.edit.changed);
  EXPECT_EQ(to_json(r.source).dump(), to_json(c.source).dump());
  EXPECT_EQ(to_json(r.edit.target).dump(), to_json(c.edit.target).dump());
  EXPECT_EQ(to_json(r.view).dump(), to_json(c.view).dump());
  EXPECT_LT((r.region().center - c.region().center).norm(), 1e-6f);
  EXPECT_LT((r.region().half - c.region().half).norm(), 1e-6f);
  ASSERT_EQ(r.source_mesh.vertices.size(), c.source_mesh.vertices.size());
  ASSERT_EQ(r.target_mesh.faces.size(), c.target_mesh.faces.size());
  for (size_t v = 0; v < c.source_mesh.vertices.size(); ++v) {
    ASSERT_EQ(r.source_mesh.vertices[v], c.source_mesh.vertices[v]);
    ASSERT_LT((r.source_mesh.colors[v] - c.source_mesh.colors[v]).cwiseAbs().maxCoeff(),
              0.5f / 255.f + 1e-6f);
  }
  EXPECT_EQ(r.source_labels, c.source_labels);
  EXPECT_EQ(r.target_labels, c.target_labels);
  EXPECT_EQ(r.mask.data, c.mask.data);
  ASSERT_EQ(r.source_view.data.size(), c.source_view.data.size());
  for (size_t i = 0; i < c.source_view.data.size(); ++i)
    ASSERT_NEAR(r.source_view.data[i], c.source_view.data[i], 0.5f / 255.f + 1e-6f);
  ASSERT_EQ(r.parts.size(), c.parts.size());
  for (size_t i = 0; i < c.parts.size(); ++i) {
    EXPECT_EQ(r.parts[i].name, c.parts[i].name);
    EXPECT_EQ(r.parts[i].changed, c.parts[i].changed);
  }
}

TEST(UnitToyCases, ReaderRejectsOtherFormatsAndMissingFiles) {
  const std::string dir = tmp_dir("bad");
  write_toy_case(shared_case(), dir);
  const std::string path = vecset::fs::join(dir, "case.json");
  nlohmann::json j = vecset::fs::read_json(path, "case");
  j["format"] = "vecset-toy-case/9";
  vecset::fs::write_json_atomic(path, j);
  vecset::testing::expect_error([&] { read_toy_case(dir); }, vecset::ErrorCode::kCorrupt,
                                "vecset-toy-case/9");
  j["format"] = "vecset-toy-case/1";
  vecset::fs::write_json_atomic(path, j);
  stdfs::remove(vecset::fs::join(dir, "mask.png"));
  EXPECT_EQ(vecset::testing::code_of([&] { read_toy_case(dir); }), vecset::ErrorCode::kNotFound);
}

// Hand-edited case files (the kinds the toycase fuzz target found or could reach): each is
// refused as corrupt with the field named, never with another exception or an unchecked cast.
TEST(UnitToyCases, HostileCaseFilesAreRefusedNamingTheField) {
  const std::string dir = tmp_dir("hostile");
  write_toy_case(shared_case(), dir);
  const std::string path = vecset::fs::join(dir, "case.json");
  const nlohmann::json good = vecset::fs::read_json(path, "case");
  auto refused = [&](const std::function<void(nlohmann::json&)>& change, const std::string& text) {
    nlohmann::json j = good;
    change(j);
    vecset::fs::write_json_atomic(path, j);
    vecset::testing::expect_error([&] { read_toy_case(dir); }, vecset::ErrorCode::kCorrupt, text);
  };
  refused([](nlohmann::json& j) { j["format"] = 5; }, "type must be string");
  refused([](nlohmann::json& j) { j["seed"] = 1e30; }, "field 'seed' is 1e+30");
  refused([](nlohmann::json& j) { j["seed"] = -1; }, "field 'seed' is -1");
  refused([](nlohmann::json& j) { j["model_scale"] = 1e300; }, "field 'model_scale' is 1e+300");
  refused([](nlohmann::json& j) { j["camera"]["width"] = 1e12; },
          "field 'width' is 1000000000000.0");
  refused([](nlohmann::json& j) { j["camera"]["height"] = 100000; },
          "width and height are 64 x 100000; expected 1 to 8192");
  refused([](nlohmann::json& j) { j["camera"]["projection"] = 3; }, "projection must be");
  refused([](nlohmann::json& j) { j["mask"]["dilate_px"] = 2.5; }, "field 'dilate_px' is 2.5");
  refused([](nlohmann::json& j) { j["parts"] = 7; }, "parts must be an array");
  refused([](nlohmann::json& j) { j["parts"][0]["color"][1] = "red"; }, "field 'color'");
  refused([](nlohmann::json& j) { j["source_shape"]["parts"][0]["primitive"]["radius"] = 1e39; },
          "field 'radius' is 1e+39");
  refused([](nlohmann::json& j) { j["source_shape"]["seed"] = "x"; }, "field 'seed'");
  refused([](nlohmann::json& j) { j["edit"]["kind"] = nullptr; }, "field 'kind' must be a string");
  refused([](nlohmann::json& j) { j["files"]["mask"] = 5; }, "files.mask must be a file name");
  refused([](nlohmann::json& j) { j["files"] = "all"; }, "files must be an object");
  // The labels file: ids must be integers that fit.
  vecset::fs::write_json_atomic(path, good);
  const std::string labels = vecset::fs::join(dir, good["files"]["labels"].get<std::string>());
  nlohmann::json l = vecset::fs::read_json(labels, "labels");
  l["source"][0] = 3e9;
  vecset::fs::write_json_atomic(labels, l);
  vecset::testing::expect_error([&] { read_toy_case(dir); }, vecset::ErrorCode::kCorrupt,
                                "field 'source' is 3000000000.0");
  // The index: not an object, or another format.
  const std::string index_dir = tmp_dir("hostile_index");
  for (const char* text : {"[1]", "5", R"({"format": 5})", R"({"format": "vecset-toy-cases/1"})"}) {
    std::ofstream(vecset::fs::join(index_dir, "cases.json")) << text;
    EXPECT_EQ(vecset::testing::code_of([&] { list_toy_cases(index_dir); }),
              vecset::ErrorCode::kCorrupt)
        << text;
  }
}

TEST(UnitToyCases, DifferenceMaskDilates) {
  vecset::Image a(9, 9, 3, 1.f), b = a;
  b.at(4, 4, 1) = 0.5f;
  const vecset::Image m = difference_mask(a, b, 0.02f, 1);
  int n = 0;
  for (float v : m.data) n += v > 0.f;
  EXPECT_EQ(n, 9);
  EXPECT_EQ(m.at(3, 5, 0), 1.f);
  EXPECT_EQ(m.at(2, 4, 0), 0.f);
}

TEST(UnitToyCases, CasesAreDeterministicAndIndexed) {
  CaseOptions o = fast();
  o.mesh_resolution = 48;
  o.image_size = 48;
  const std::string dir = tmp_dir("many");
  const auto names = make_toy_cases(kEvalSeedBase, 2, dir, o);
  ASSERT_EQ(names.size(), 2u);
  EXPECT_EQ(list_toy_cases(dir), names);
  EXPECT_EQ(names[0], "toy_" + std::to_string(kEvalSeedBase));
  const ToyCase again = make_toy_case(kEvalSeedBase + 1, o);
  const ToyCase read = read_toy_case(vecset::fs::join(dir, names[1]));
  EXPECT_EQ(again.edit.description, read.edit.description);
  EXPECT_EQ(again.mask.data, read.mask.data);
  EXPECT_THROW(make_toy_cases(kEvalSeedBase, 0, dir, o), vecset::Error);
}

TEST(E2EToyCli, ShowAndMakeCasesWriteTheirOutputs) {
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "no " << bin;
  const std::string dir = tmp_dir("cli");
  const std::string png = vecset::fs::join(dir, "sheet.png");
  ASSERT_EQ(
      std::system(
          (bin + " -q toy show --seed 7 --count 4 --cols 2 --size 32 --resolution 32 -o " + png)
              .c_str()),
      0);
  const vecset::Image sheet = vecset::read_image(png);
  EXPECT_EQ(sheet.width, 64);
  EXPECT_EQ(sheet.height, 128);
  const std::string cases = vecset::fs::join(dir, "cases");
  ASSERT_EQ(
      std::system((bin + " -q toy make-cases --seed-base 1000000000 --count 1 --resolution 48 -o " +
                   cases + " > /dev/null")
                      .c_str()),
      0);
  const auto names = list_toy_cases(cases);
  ASSERT_EQ(names.size(), 1u);
  EXPECT_NO_THROW(read_toy_case(vecset::fs::join(cases, names[0])));
  const std::string png2 = vecset::fs::join(dir, "sheet2.png");
  vecset::testing::expect_cli_failure(vecset::testing::run_vecset("toy show -o " + png2), 2,
                                      "--seed is required", {png2});
  const std::string cases2 = vecset::fs::join(dir, "cases2");
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("toy make-cases --seed-base 1 --count 0 -o " + cases2), 2,
      "count", {cases2});
}

}  // namespace
