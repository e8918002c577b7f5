#include "texture/measure.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/fs.h"
#include "geometry/closest_point.h"
#include "geometry/primitives.h"
#include "io/mesh_io.h"
#include "render/camera.h"
#include "render/renderer.h"
#include "texture/bake.h"

namespace {

using vecset::geometry::Mesh;
using vecset::geometry::Vec3;
namespace tx = vecset::texture;

TEST(UnitPreservation, IdenticalMeshesGiveInfinitePsnrAndUnitSsim) {
  const Mesh m = vecset::geometry::make_icosphere(3, 0.3f);
  tx::PreservationOptions o;
  o.size = 64;
  o.supersample = 1;
  const auto r = tx::measure_preservation(m, m, o);
  EXPECT_EQ(r.views, 16);
  EXPECT_TRUE(std::isinf(r.psnr_masked));  // every view has MSE 0 (skipped)
  EXPECT_NEAR(r.ssim_masked, 1.0, 1e-9);
}

TEST(UnitPreservation, ColourOffsetGivesTheAnalyticPsnr) {
  // Unlit constant colours c and c + d: the object's pixels differ by 255 d in every channel,
  // the grey background not at all, so MSE = f (255 d)^2 with f the covered fraction.
  Mesh a = vecset::geometry::make_icosphere(3, 0.3f);
  a.base_color = Eigen::Vector4f(0.4f, 0.4f, 0.4f, 1);
  Mesh b = a;
  const float d = 0.1f;
  b.base_color = Eigen::Vector4f(0.4f + d, 0.4f + d, 0.4f + d, 1);
  tx::PreservationOptions o;
  o.size = 64;
  o.supersample = 1;
  o.shading = false;
  const auto r = tx::measure_preservation(b, a, o);
  const auto cams = vecset::render::benchmark_views(64);
  double sum = 0;
  for (size_t i = 0; i < cams.size(); ++i) {
    const auto rr = vecset::render::render(a, cams[i]);
    double cov = 0;
    for (float v : rr.mask.data) cov += v;
    const double f = cov / (64.0 * 64.0);
    const double diff = 255.0 * d;
    const double expect = 20 * std::log10(255.0 / std::sqrt(f * diff * diff));
    ASSERT_TRUE(r.psnr[i].has_value());
    EXPECT_NEAR(*r.psnr[i], expect, 0.05) << i;
    sum += expect;
  }
  EXPECT_NEAR(r.psnr_masked, sum / 16, 0.05);
  // With every pixel masked as edited nothing is compared.
  std::vector<vecset::Image> full(16, vecset::Image(8, 8, 1, 1.f));
  o.masks = &full;
  const auto rm = tx::measure_preservation(b, a, o);
  for (const auto& p : rm.psnr) EXPECT_FALSE(p.has_value());
}

TEST(UnitRemesh, SignedDistanceRemeshOfASphere) {
  const Mesh s = vecset::geometry::make_icosphere(4, 0.4f);
  const Mesh r = tx::remesh_signed_distance(s, 48);
  ASSERT_FALSE(r.empty());
  vecset::geometry::SurfaceLocator loc(s);
  const auto d = loc.distances(r.vertices);
  float worst = 0;
  for (float x : d) worst = std::max(worst, x);
  // Cell size 0.88 / 48 = 0.018; linear interpolation of an exact distance field is far closer.
  EXPECT_LT(worst, 0.003f);
  EXPECT_GT(vecset::geometry::signed_volume(r), 0.0);
}

// The texture round trip: the chicken baked onto a marching-cubes copy of itself keeps its look.
TEST(E2EBake, ChickenRoundTripPsnr) {
  const std::string path = std::string(VECSET_SHARED_DIR) + "/data/chicken_racer/model.glb";
  if (!vecset::fs::exists(path)) GTEST_SKIP() << "no " << path;
  const auto t0 = std::chrono::steady_clock::now();
  const Mesh src = vecset::io::read_mesh(path, "chicken");
  const Mesh remeshed = tx::remesh_signed_distance(src, 192);
  const auto cam = tx::edit_camera(0, 15, 1.8f, 49.13f, 64, 64);
  vecset::Image grey(64, 64, 3, 0.5f);
  const auto baked = tx::bake_texture(src, remeshed, grey, cam);
  const auto m = tx::measure_preservation(baked.mesh, src);
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf(
      "chicken round trip: %zu vertices, changed %.4f, psnr_masked %.2f dB, ssim_masked %.4f "
      "(%.1f s)\n",
      remeshed.vertices.size(), baked.stats.changed_fraction, m.psnr_masked, m.ssim_masked, secs);
  EXPECT_LT(baked.stats.changed_fraction, 0.02);
  EXPECT_GE(m.psnr_masked, 32.0);
  EXPECT_GE(m.ssim_masked, 0.9);
}

}  // namespace
