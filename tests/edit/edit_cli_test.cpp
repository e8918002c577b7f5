// E2E: `vecset edit` on the bundled vecset-tiny: one whole edit that writes its outputs, and bad
// input rejected with a clear message and its exit code, nothing written (with a real model, an
// unchecked input would give an output).
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "cli_run.h"
#include "core/image.h"
#include "geometry/mesh.h"
#include "io/mesh_io.h"

#include <nlohmann/json.hpp>

namespace {
namespace stdfs = std::filesystem;
using namespace vecset;

geometry::Mesh cube(float h) {
  geometry::Mesh m;
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h);
  const int f[12][3] = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                        {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  for (auto& t : f) m.faces.emplace_back(t[0], t[1], t[2]);
  return m;
}

using vecset::testing::CliRun;

const std::string kTiny = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";

CliRun run(const std::string& args) {
  return vecset::testing::run_vecset("edit " + args);
}

class E2EEditCli : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!stdfs::exists(VECSET_BINARY)) GTEST_SKIP() << "vecset binary not built";
    dir = stdfs::temp_directory_path() / "vecset_edit_cli";
    stdfs::remove_all(dir);
    stdfs::create_directories(dir);
    io::write_glb(path("cube.glb"), cube(0.3f));
    Image view(64, 64, 3, 1.f);
    write_png(path("view.png"), view);
    write_png(path("small.png"), Image(32, 32, 3, 1.f));
    Image mask(64, 64, 1, 0.f);
    for (int y = 20; y < 40; ++y)
      for (int x = 20; x < 40; ++x) mask.at(x, y, 0) = 1.f;
    write_png(path("mask.png"), mask);
    write_png(path("empty.png"), Image(64, 64, 1, 0.f));
    write_png(path("full.png"), Image(64, 64, 1, 1.f));
    write_png(path("wide.png"), Image(128, 64, 1, 1.f));
    Image corner(64, 64, 1, 0.f);
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x) corner.at(x, y, 0) = 1.f;
    write_png(path("corner.png"), corner);
  }
  std::string path(const std::string& f) const { return (dir / f).string(); }
  std::string args(const std::string& mesh, const std::string& mask, const std::string& extra = "",
                   const std::string& model = kTiny) {
    return "--model " + model + " --mesh " + path(mesh) + " --edited-view " + path("view.png") +
           " --mask " + path(mask) + " -o " + path("out.glb") + " --report " + path("report.json") +
           " --resolution 32 --steps 10 --surface-points 8192 " + extra;
  }
  void expect_failure(const CliRun& r, int code, const std::string& needle) {
    vecset::testing::expect_cli_failure(r, code, needle, {path("out.glb"), path("report.json")});
  }
  stdfs::path dir;
};

// The same command line as the bad-input cases below, with good inputs: it edits and writes the
// mesh and the report (through temporary names: none is left).
TEST_F(E2EEditCli, AnEditWritesTheMeshAndTheReport) {
  const auto r = run(args("cube.glb", "mask.png", "--seed 3"));
  ASSERT_EQ(r.code, 0) << r.out;
  const auto out = io::read_mesh(path("out.glb"));
  EXPECT_GT(out.faces.size(), 0u);
  std::ifstream rf(path("report.json"));
  const auto report = nlohmann::json::parse(rf);
  const auto& t = report.at("edit").at("tokens");
  const auto tokens = t.at("source").get<int64_t>();
  const auto editable = t.at("editable").get<int64_t>();
  EXPECT_EQ(report.at("output").at("faces").get<size_t>(), out.faces.size());
  EXPECT_GT(editable, 0);
  EXPECT_LT(editable, tokens);
  for (const auto& e : stdfs::directory_iterator(dir))
    EXPECT_EQ(e.path().filename().string().find(".tmp"), std::string::npos) << e.path();
}

TEST_F(E2EEditCli, MissingMeshIsNotFound) {
  expect_failure(run(args("nope.glb", "mask.png")), 3, "--mesh");
}
TEST_F(E2EEditCli, EmptyMaskIsRejected) {
  expect_failure(run(args("cube.glb", "empty.png")), 6, "is empty");
}
TEST_F(E2EEditCli, FullMaskIsRejected) {
  expect_failure(run(args("cube.glb", "full.png")), 6, "whole view");
}
TEST_F(E2EEditCli, MaskOfAnotherAspectIsRejected) {
  expect_failure(run(args("cube.glb", "wide.png")), 5, "aspect ratio");
}
TEST_F(E2EEditCli, MaskOffTheObjectIsRejected) {
  expect_failure(run(args("cube.glb", "corner.png")), 6, "touches no part of the object");
}
TEST_F(E2EEditCli, SourceViewOfAnotherSizeIsRejected) {
  expect_failure(run(args("cube.glb", "mask.png", "--source-view " + path("small.png"))), 5,
                 "same size");
}
TEST_F(E2EEditCli, MissingModelFolderIsNotFound) {
  expect_failure(run(args("cube.glb", "mask.png", "", path("no_model"))), 3, "no_model");
}
TEST_F(E2EEditCli, UnknownPresetIsAUsageError) {
  expect_failure(run(args("cube.glb", "mask.png", "--preset fancy")), 2, "--preset");
}
TEST_F(E2EEditCli, BadParameterValueIsAUsageErrorBeforeAnythingIsLoaded) {
  // Checked before the model folder is looked at.
  expect_failure(run(args("cube.glb", "mask.png", "--duplicate 1.5")), 2,
                 "duplicate: expected an integer");
  expect_failure(run(args("cube.glb", "mask.png", "--strength 2")), 2,
                 "strength: 2 is out of range");
}

TEST_F(E2EEditCli, TwoViewsEditAndReportEachViewInOrder) {
  const auto r = run(args("cube.glb", "mask.png",
                          "--seed 3 --view 0,10," + path("view.png") + "," + path("mask.png")));
  ASSERT_EQ(r.code, 0) << r.out;
  std::ifstream rf(path("report.json"));
  const auto report = nlohmann::json::parse(rf);
  ASSERT_EQ(report.at("views").size(), 2u);
  EXPECT_EQ(report["views"][0]["view"]["elevation_deg"].get<double>(), 0.0);
  EXPECT_EQ(report["views"][1]["view"]["elevation_deg"].get<double>(), 10.0);
  EXPECT_NE(r.out.find("view 2 of 2"), std::string::npos) << r.out;
}
TEST_F(E2EEditCli, ALaterViewsBadMaskOrMalformedViewIsNamed) {
  // Its mask covers nothing: refused with the view and its files named, nothing written.
  expect_failure(run(args("cube.glb", "mask.png",
                          "--view 30,0," + path("view.png") + "," + path("empty.png"))),
                 6, "view 2 of 2 (azimuth 30, elevation 0; edited view");
  expect_failure(
      run(args("cube.glb", "mask.png", "--view 30,0," + path("view.png") + "," + path("nope.png"))),
      3, "nope.png");
  expect_failure(run(args("cube.glb", "mask.png", "--view 30,up," + path("view.png") + ",m.png")),
                 2, "the elevation 'up' is not a number");
  expect_failure(run(args("cube.glb", "mask.png", "--view 30,0," + path("view.png"))), 2,
                 "AZIMUTH,ELEVATION,EDITED_VIEW,MASK");
}

}  // namespace

namespace {

// Command-line mistakes are usage errors (exit 2) that name what was not understood.
TEST(E2ECli, UnknownCommandsAndMissingOptionsAreUsageErrors) {
  if (!stdfs::exists(VECSET_BINARY)) GTEST_SKIP() << "vecset binary not built";
  auto r = vecset::testing::run_vecset("frobnicate");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("unknown command 'frobnicate'"), std::string::npos) << r.out;
  r = vecset::testing::run_vecset("bench frob");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("unknown command 'frob'"), std::string::npos) << r.out;
  r = vecset::testing::run_vecset("edit --model x");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("--mesh is required"), std::string::npos) << r.out;
  // A misspelt option is named as an option, not as a command.
  r = vecset::testing::run_vecset("toy make-cases --count 1 --out x");
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("unknown option '--out x'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("--output is required"), std::string::npos) << r.out;
  EXPECT_EQ(vecset::testing::run_vecset("--help").code, 0);
  // vecset edit names its output --out, as every product command does (--output still taken).
  r = vecset::testing::run_vecset("edit --help");
  EXPECT_NE(r.out.find("-o,--out,--output"), std::string::npos) << r.out;
  r = vecset::testing::run_vecset("edit --model x --mesh m.glb --edited-view e.png --mask k.png");
  EXPECT_NE(r.out.find("--out is required"), std::string::npos) << r.out;
}

}  // namespace
