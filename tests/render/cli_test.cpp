// `vecset render` end to end: a box written to .glb, rendered by the program, read back.
#include <gtest/gtest.h>

#include <cmath>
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

// An axis-aligned box between `lo` and `hi`, faces wound outward.
vecset::geometry::Mesh box(const vecset::geometry::Vec3& lo, const vecset::geometry::Vec3& hi) {
  vecset::geometry::Mesh m;
  for (int c = 0; c < 8; ++c)
    m.vertices.emplace_back(c & 1 ? hi.x() : lo.x(), c & 2 ? hi.y() : lo.y(),
                            c & 4 ? hi.z() : lo.z());
  const int q[6][4] = {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4},
                       {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}};
  for (const auto& f : q) {
    m.faces.emplace_back(f[0], f[1], f[2]);
    m.faces.emplace_back(f[0], f[2], f[3]);
  }
  return m;
}

TEST(E2ERender, OrthographicMaskOfABox) {
#ifndef VECSET_TEST_HAVE_MESH_IO
  GTEST_SKIP() << "no mesh writer in this build";
#else
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "program not built: " << bin;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_render_cli_test";
  std::filesystem::create_directories(dir);
  // Box x in [-0.5, 0.5], y in [-0.25, 0.25], z in [-0.5, 0.5].
  const auto m = box({-0.5f, -0.25f, -0.5f}, {0.5f, 0.25f, 0.5f});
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

TEST(E2ERender, TheModelsCameraFramesTheObjectAndContradictionsAreRefused) {
#ifndef VECSET_TEST_HAVE_MESH_IO
  GTEST_SKIP() << "no mesh writer in this build";
#else
  const std::string bin = VECSET_BINARY;
  if (!vecset::fs::exists(bin)) GTEST_SKIP() << "program not built: " << bin;
  const auto dir = std::filesystem::temp_directory_path() / "vecset_render_cli_model";
  std::filesystem::create_directories(dir);
  // A 4 x 2 x 2 box far from the origin: vecset-tiny's camera (orthographic, half 1 in the model
  // frame, 64 px) looks at its centre and the normalisation to +-0.95 makes it 95% of the width.
  const auto m = box({18.f, -1.f, -6.f}, {22.f, 1.f, -4.f});
  const std::string mesh = (dir / "far.glb").string(), out = (dir / "mask.png").string();
  vecset::io::write_glb(mesh, m);
  std::filesystem::remove(out);
  const std::string model = std::string(VECSET_SOURCE_DIR) + "/models/vecset-tiny";
  const std::string cmd = bin + " -q render --mesh " + mesh + " --model " + model +
                          " --azimuth 0 --elevation 0 --pass mask -o " + out;
  ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  const vecset::Image im = vecset::read_image(out, "mask");
  ASSERT_EQ(im.width, 64);  // the model's image size
  // 64 px over [-1, 1]: x covers 0.95 of the width (pixels 2..61), y half of that (17..46).
  int64_t wrong = 0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const float cx = (x + 0.5f) / 32.f - 1.f, cy = 1.f - (y + 0.5f) / 32.f;
      const bool inside = std::fabs(cx) < 0.95f && std::fabs(cy) < 0.475f;
      wrong += (im.at(x, y, 0) > 0.5f) != inside;
    }
  EXPECT_EQ(wrong, 0);
  // The model's camera takes no explicit camera values; an unknown projection is refused.
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("render --mesh " + mesh + " --projection model --fov 30 -o " +
                                  out),
      2, "--projection model", {});
  vecset::testing::expect_cli_failure(
      vecset::testing::run_vecset("render --mesh " + mesh + " --projection fisheye -o " + out), 2,
      "fisheye", {});
#endif
}

}  // namespace
