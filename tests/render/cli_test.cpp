// `vecset render` end to end: a box written to .glb, rendered by the program, read back.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <sys/wait.h>

#include "cli_run.h"
#include "core/fs.h"
#include "core/image.h"
#include "geometry/mesh.h"

#if __has_include("io/mesh_io.h")
#include "io/mesh_io.h"
#define VECSET_TEST_HAVE_MESH_IO 1
#endif

namespace {

TEST(E2ERender, OrthographicMaskOfABox) {
#ifndef VECSET_TEST_HAVE_MESH_IO
  GTEST_SKIP() << "no mesh writer in this build";
#else
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "program not built: " << bin;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_render_cli_test";
  std::filesystem::create_directories(dir);
  // Box x in [-0.5, 0.5], y in [-0.25, 0.25], z in [-0.5, 0.5], faces wound outward.
  vecset::geometry::Mesh m;
  for (int c = 0; c < 8; ++c)
    m.vertices.emplace_back(c & 1 ? 0.5f : -0.5f, c & 2 ? 0.25f : -0.25f, c & 4 ? 0.5f : -0.5f);
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.faces.emplace_back(f[0], f[1], f[2]);
    m.faces.emplace_back(f[0], f[2], f[3]);
  }
  const std::string mesh = (dir / "box.glb").string(), out = (dir / "mask.png").string();
  vecset::io::write_glb(mesh, m);
  std::filesystem::remove(out);
  const std::string cmd = bin + " -q render --mesh " + mesh +
                          " --ortho --ortho-half 1 --azimuth 0 --elevation 0 --size 64"
                          " --pass mask -o " +
                          out;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const vecset::Image im = vecset::read_image(out, "mask");
  ASSERT_EQ(im.width, 64);
  ASSERT_EQ(im.height, 64);
  // 64 px over [-1, 1]: x covers pixels 16..47, y covers 24..39.
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const bool inside = x >= 16 && x < 48 && y >= 24 && y < 40;
      ASSERT_EQ(im.at(x, y, 0) > 0.5f, inside) << x << "," << y;
    }
  // A bad pass name is a usage error (exit code 2) naming the option and writes nothing; so is a
  // mesh that is not there (exit code 3, the path named).
  std::filesystem::remove(out);
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("render --mesh " + mesh + " --pass albedo -o " + out), 2,
      "albedo", {out});
  const std::string absent = (dir / "absent.glb").string();
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("render --mesh " + absent + " --pass mask -o " + out), 3, absent,
      {out});
#endif
}

}  // namespace
