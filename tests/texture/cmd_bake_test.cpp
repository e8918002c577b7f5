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

// --mv-command: the program (not the library) runs the generator on the folder the library
// wrote, and the bake takes its pictures; a failing generator or a missing picture is named.
TEST(E2EBakeCli, TheMultiViewCommandIsRunByTheProgram) {
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "no " << bin;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_cmd_bake_mv_test";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Mesh src = vecset::geometry::make_icosphere(3, 0.3f);
  src.colors.assign(src.vertices.size(), Vec3(0.8f, 0.2f, 0.2f));
  Mesh ed = src;
  for (auto& v : ed.vertices)
    if (v.z() < -0.1f) v.z() -= 0.08f;  // the back grows: the front view cannot see it
  ed.colors.clear();
  const std::string s = (dir / "s.glb").string(), e = (dir / "e.glb").string(),
                    view = (dir / "view.png").string(), green = (dir / "green.png").string(),
                    ex = (dir / "exchange").string();
  vecset::io::write_glb(s, src);
  vecset::io::write_glb(e, ed);
  vecset::write_png(view, Image(64, 64, 3, 0.25f));
  Image g(32, 32, 3, 0.f);
  for (int i = 0; i < 32 * 32; ++i) g.data[3 * i + 1] = 1.f;
  vecset::write_png(green, g);
  const std::string base = "bake --source " + s + " --edited " + e + " --edited-view " + view +
                           " --azimuth 0 --elevation 0 --report " + (dir / "r.json").string();
  // The generator: paints every view green.
  const std::string gen = (dir / "gen.sh").string();
  vecset::fs::write_text_atomic(
      gen, "for i in 0 1 2 3 4 5; do cp " + green + " \"$1/result_$i.png\"; done\n");
  auto r = vecset::testing::run_vecset(base + " -o " + (dir / "out.glb").string() +
                                       " --mv-command 'sh " + gen + "' --mv-folder " + ex);
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"views.json", "edited_view.png", "mask_2.png", "result_5.png"})
    EXPECT_TRUE(std::filesystem::exists(dir / "exchange" / f)) << f;
  const auto j = vecset::fs::read_json((dir / "r.json").string(), "report");
  EXPECT_GT(j["stats"]["multiview_fraction"].get<double>(), 0.0) << j.dump();
  const Mesh baked = vecset::io::read_mesh((dir / "out.glb").string());
  size_t green_vertices = 0;
  for (const auto& c : baked.colors) green_vertices += c.y() > 0.9f && c.x() < 0.1f;
  EXPECT_GT(green_vertices, 0u);
  // A generator that fails, one that writes nothing: named, nothing written.
  const std::string out2 = (dir / "out2.glb").string();
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset(base + " -o " + out2 + " --mv-command false"), 1,
      "--mv-command failed", {out2});
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset(base + " -o " + out2 + " --mv-command true"), 3,
      "--mv-command wrote no", {out2});
  std::filesystem::remove_all(dir);
}

}  // namespace
