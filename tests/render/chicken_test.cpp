// External check against Edit3D-Bench: the chicken_racer sample's 2d_render.png is a Blender Cycles
// render of model.glb from the benchmark camera (azimuth 0, elevation 15, distance 1.8, fov
// 49.13 degrees, 1024^2). Our silhouette must match its alpha.
#include <gtest/gtest.h>

#include <string>

#include "core/fs.h"
#include "core/image.h"
#include "render/camera.h"
#include "render/renderer.h"

#if __has_include("io/mesh_io.h")
#include "io/mesh_io.h"
#define VECSET_TEST_HAVE_MESH_IO 1
#endif

namespace {

TEST(ParityRender, ChickenRacerSilhouetteMatchesBenchmarkRender) {
#ifndef VECSET_TEST_HAVE_MESH_IO
  GTEST_SKIP() << "no mesh reader in this build";
#else
  const std::string dir = std::string(VECSET_SHARED_DIR) + "/data/chicken_racer";
  if (!vecset::fs::exists(dir + "/model.glb") || !vecset::fs::exists(dir + "/2d_render.png"))
    GTEST_SKIP() << "chicken_racer sample not found under " << dir;
  if (!vecset::io::gltf_supported()) GTEST_SKIP() << "this build cannot read .glb";
  const auto mesh = vecset::io::read_mesh(dir + "/model.glb", "model.glb");
  const vecset::Image ref = vecset::read_image(dir + "/2d_render.png", "2d_render.png");
  ASSERT_EQ(ref.channels, 4);
  ASSERT_EQ(ref.width, 1024);
  ASSERT_EQ(ref.height, 1024);
  const auto r = vecset::render::render(mesh, vecset::render::benchmark_camera(0.f, 15.f, 1024));
  int64_t inter = 0, uni = 0, ours = 0, theirs = 0;
  for (int y = 0; y < 1024; ++y)
    for (int x = 0; x < 1024; ++x) {
      const bool a = r.mask.at(x, y, 0) >= 0.5f, b = ref.at(x, y, 3) >= 0.5f;
      inter += a && b;
      uni += a || b;
      ours += a;
      theirs += b;
    }
  const double iou = double(inter) / double(uni);
  RecordProperty("silhouette_iou", std::to_string(iou));
  EXPECT_GE(iou, 0.98) << "ours " << ours << " px, reference " << theirs << " px";
  // The documented pixel count of the reference (alpha > 0: 248 869) bounds ours loosely.
  EXPECT_NEAR(double(ours), double(theirs), 0.02 * theirs);
#endif
}

}  // namespace
