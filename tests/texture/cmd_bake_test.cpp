// `vecset bake` end to end (skipped when the program has not been built).
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "cli_run.h"
#include "core/fs.h"
#include "core/image.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"

namespace {

using vecset::Image;
using vecset::geometry::Mesh;
using vecset::geometry::Vec3;

int run_status(const std::string& cmd) {
  const int rc = std::system((cmd + " > /dev/null 2>&1").c_str());
  return WIFEXITED(rc) ? WEXITSTATUS(rc) : -1;
}

TEST(E2EBakeCli, BakesAndReports) {
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "no " << bin;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_cmd_bake_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Mesh src = vecset::geometry::make_icosphere(3, 0.3f);
  for (const auto& v : src.vertices) src.colors.push_back(Vec3(0.5f + v.x(), 0.2f, 0.5f - v.y()));
  Mesh ed = src;
  for (auto& v : ed.vertices)
    if (v.y() > 0.2f) v.y() += 0.05f;  // the cap moves up
  ed.colors.clear();
  const std::string s = (dir / "s.glb").string(), e = (dir / "e.glb").string(),
                    view = (dir / "view.png").string(), out = (dir / "out.glb").string(),
                    rep = (dir / "r.json").string();
  vecset::io::write_glb(s, src);
  vecset::io::write_glb(e, ed);
  vecset::write_png(view, Image(64, 64, 3, 0.25f));
  const std::string cmd = bin + " bake --source " + s + " --edited " + e + " --edited-view " +
                          view + " --azimuth 0 --elevation 30 -o " + out + " --report " + rep;
  ASSERT_EQ(run_status(cmd), 0) << cmd;
  const Mesh baked = vecset::io::read_mesh(out);
  EXPECT_EQ(baked.vertices.size(), ed.vertices.size());
  EXPECT_TRUE(baked.has_colors());
  const auto j = vecset::fs::read_json(rep, "report");
  EXPECT_GT(j["stats"]["changed_fraction"].get<double>(), 0.0);
  EXPECT_GT(j["stats"]["projected_fraction"].get<double>(), 0.0);
  // Missing input: exit code 3 (not found) naming the file, nothing written; the output may not
  // overwrite an input: 2 (usage), the input unchanged.
  const std::string none = (dir / "none.glb").string(), out2 = (dir / "out2.glb").string();
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("bake --source " + s + " --edited " + none + " --edited-view " +
                                  view + " --azimuth 0 --elevation 0 -o " + out2),
      3, none, {out2});
  const auto size_before = std::filesystem::file_size(s);
  const auto r =
      vecset::testing::run_vecset("bake --source " + s + " --edited " + e + " --edited-view " +
                                  view + " --azimuth 0 --elevation 0 -o " + s);
  EXPECT_EQ(r.code, 2) << r.out;
  EXPECT_NE(r.out.find("refusing to overwrite"), std::string::npos) << r.out;
  EXPECT_EQ(std::filesystem::file_size(s), size_before);
}

}  // namespace
