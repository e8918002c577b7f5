#include "geometry/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "core/error.h"
#include "geometry/primitives.h"
#include "geometry/sample.h"

namespace {
using namespace vecset::geometry;
using vecset::Image;

std::vector<Vec3> grid(int n, float spacing, const Vec3& offset = Vec3::Zero()) {
  std::vector<Vec3> out;
  for (int x = 0; x < n; ++x)
    for (int y = 0; y < n; ++y)
      for (int z = 0; z < n; ++z) out.push_back(offset + spacing * Vec3(x, y, z));
  return out;
}

TEST(UnitChamfer, SetAgainstItselfIsZero) {
  const auto a = grid(8, 0.1f);
  EXPECT_EQ(chamfer_distance(a, a), 0.0);
}

TEST(UnitChamfer, ShiftedGridGivesTheShift) {
  const auto a = grid(10, 1.f);
  const auto b = grid(10, 1.f, Vec3(0.1f, 0, 0));
  EXPECT_NEAR(chamfer_distance(a, b), 0.1, 1e-6);
  const auto c = grid(10, 1.f, Vec3(0.03f, -0.04f, 0));  // |shift| = 0.05
  EXPECT_NEAR(chamfer_distance(a, c), 0.05, 1e-6);
}

TEST(UnitChamfer, IsHalfTheSumOfTwoMeansUnsquared) {
  const std::vector<Vec3> a = {{0, 0, 0}};
  const std::vector<Vec3> b = {{0, 0, 0}, {2, 0, 0}};
  // a->b: 0; b->a: (0 + 2) / 2 = 1. CD = 0.5 * (0 + 1).
  EXPECT_NEAR(chamfer_distance(a, b), 0.5, 1e-9);
  EXPECT_THROW(chamfer_distance(a, {}), vecset::Error);
}

TEST(UnitChamfer, NearestDistancesMatchBruteForce) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Vec3> ref(3000), q(500);
  for (auto& p : ref) p = Vec3(u(rng), u(rng), u(rng));
  for (auto& p : q) p = Vec3(u(rng), u(rng), u(rng)) * 1.5f;
  std::vector<int> idx;
  const auto d = nearest_distances(ref, q, &idx);
  for (size_t i = 0; i < q.size(); ++i) {
    float best = 1e9f;
    for (const auto& r : ref) best = std::min(best, (r - q[i]).norm());
    EXPECT_FLOAT_EQ(d[i], best);
    EXPECT_FLOAT_EQ((ref[idx[i]] - q[i]).norm(), best);
  }
}

TEST(UnitVoxelDownsample, AveragesPointsPerVoxelLikeOpen3d) {
  // min bound (0,0,0), voxel 1: origin -0.5, so voxel k covers [k - 0.5, k + 0.5).
  const std::vector<Vec3> pts = {{0, 0, 0}, {0.4f, 0, 0}, {0.6f, 0, 0}, {1.2f, 0.2f, 0}, {3, 3, 3}};
  const auto out = voxel_downsample(pts, 1.f);
  ASSERT_EQ(out.size(), 3u);
  EXPECT_TRUE(out[0].isApprox(Vec3(0.2f, 0, 0)));
  EXPECT_TRUE(out[1].isApprox(Vec3(0.9f, 0.1f, 0)));
  EXPECT_TRUE(out[2].isApprox(Vec3(3, 3, 3)));
  EXPECT_EQ(voxel_downsample(pts, 0.f).size(), pts.size());
  // Coordinates 0, 0.004, ..., 0.036 fall in voxels floor((x + 0.005) / 0.01) = 0 0 1 1 2 2 2 3
  // 3 4.
  EXPECT_EQ(voxel_downsample(grid(10, 0.004f), 0.01f).size(), 5u * 5 * 5);
}

TEST(UnitInside, CubeAndSphere) {
  const Mesh cube = make_box(Vec3(-1, -1, -1), Vec3(1, 1, 1));
  const Mesh sphere = make_icosphere(3, 0.5f, Vec3(0.2f, 0, 0));
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.5f, 1.5f);
  std::vector<Vec3> pts(4000);
  for (auto& p : pts) p = Vec3(u(rng), u(rng), u(rng));
  const auto in_cube = inside_volume(cube, pts);
  const auto in_sphere = inside_volume(sphere, pts);
  int checked = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    const float inf = pts[i].cwiseAbs().maxCoeff();
    if (std::abs(inf - 1.f) > 1e-3f) {
      EXPECT_EQ(in_cube[i], inf < 1.f) << pts[i].transpose();
    }
    // The icosphere (subdivision 3) is inside the true sphere by at most ~0.3% of the radius.
    const float r = (pts[i] - Vec3(0.2f, 0, 0)).norm();
    if (r < 0.49f || r > 0.501f) {
      EXPECT_EQ(in_sphere[i], r < 0.5f) << pts[i].transpose();
      ++checked;
    }
  }
  EXPECT_GT(checked, 3900);
  // Winding numbers: 1 inside, 0 outside, either orientation.
  EXPECT_NEAR(winding_number(cube, Vec3(0.3f, -0.2f, 0.1f)), 1.0, 1e-9);
  EXPECT_NEAR(winding_number(cube, Vec3(3, 0, 0)), 0.0, 1e-9);
  Mesh flipped = cube;
  flip_faces(flipped);
  EXPECT_NEAR(winding_number(flipped, Vec3(0.3f, -0.2f, 0.1f)), -1.0, 1e-9);
  EXPECT_EQ(inside_volume(flipped, {Vec3(0.1f, 0.1f, 0.1f)})[0], 1);
}

TEST(UnitInside, RayParityFastPathAgreesWithTheWindingNumber) {
  // A box whose faces do not share vertices (as exporters split them at seams) is still closed.
  Mesh soup;
  const Mesh box = make_box(Vec3(-0.5f, -0.25f, -0.75f), Vec3(0.5f, 0.25f, 0.75f));
  for (const auto& f : box.faces) {
    const int base = static_cast<int>(soup.vertices.size());
    for (int k = 0; k < 3; ++k) soup.vertices.push_back(box.vertices[f[k]]);
    soup.faces.emplace_back(base, base + 1, base + 2);
  }
  EXPECT_TRUE(is_closed(soup));
  EXPECT_TRUE(is_closed(make_icosphere(2)));
  Mesh open = box;
  open.faces.pop_back();
  EXPECT_FALSE(is_closed(open));
  // Random points and grid points (rays from these graze edges and vertices more often).
  std::mt19937 rng(17);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  std::vector<Vec3> pts;
  for (int i = 0; i < 3000; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  for (int x = -4; x <= 4; ++x)
    for (int y = -4; y <= 4; ++y)
      for (int z = -4; z <= 4; ++z) pts.emplace_back(0.125f * x, 0.0625f * y + 0.01f, 0.125f * z);
  for (const Mesh* m : std::vector<const Mesh*>{&soup, &box}) {
    const auto fast = inside_volume(*m, pts);
    for (size_t i = 0; i < pts.size(); ++i) {
      const double w = winding_number(*m, pts[i]);
      if (std::abs(std::abs(w) - 0.5) < 0.25) continue;  // on the surface
      EXPECT_EQ(fast[i], std::abs(w) >= 0.5 ? 1 : 0) << pts[i].transpose();
    }
  }
  const Mesh sphere = make_icosphere(3, 0.6f);
  const auto fast = inside_volume(sphere, pts);
  for (size_t i = 0; i < pts.size(); ++i)
    if (std::abs(pts[i].norm() - 0.6f) > 0.01f) {
      EXPECT_EQ(fast[i], std::abs(winding_number(sphere, pts[i])) >= 0.5 ? 1 : 0);
    }
  // An open box (one triangle missing) uses the winding number: the centre is still inside.
  EXPECT_EQ(inside_volume(open, {Vec3(0, 0, 0)})[0], 1);
}

TEST(UnitBenchChamfer, EditRegionRemovesTheEditedPart) {
  const Mesh source = make_box(Vec3(-0.4f, -0.4f, -0.4f), Vec3(0.4f, 0.0f, 0.4f));
  Mesh edited = source;
  // Add a part above the source, all of it inside the edit region.
  const Mesh added = make_box(Vec3(-0.1f, 0.2f, -0.1f), Vec3(0.1f, 0.4f, 0.1f));
  const int base = static_cast<int>(edited.vertices.size());
  edited.vertices.insert(edited.vertices.end(), added.vertices.begin(), added.vertices.end());
  for (const auto& f : added.faces) edited.faces.push_back(f + Tri::Constant(base));
  const Mesh region = make_box(Vec3(-0.3f, 0.1f, -0.3f), Vec3(0.3f, 0.5f, 0.3f));

  BenchChamferOptions opt;
  opt.seed = 11;
  const BenchChamfer with_region = bench_chamfer(source, edited, &region, opt);
  const BenchChamfer without = bench_chamfer(source, edited, nullptr, opt);
  // With the region only the sampling noise of two clouds of the same surface remains: the
  // level of the source against itself. Without it, the added box's ~8.6% of the edited samples
  // lie >= 0.2 from the source, adding >= 0.5 * 0.086 * 0.2 = 0.0086.
  const double noise = bench_chamfer(source, source, nullptr, opt).chamfer;
  EXPECT_GT(noise, 0.0);
  EXPECT_LT(noise, 0.01);
  EXPECT_LT(with_region.chamfer, 1.3 * noise);
  EXPECT_GT(without.chamfer, with_region.chamfer + 0.0086);
  EXPECT_GT(with_region.source_points, 1000u);
  EXPECT_LT(with_region.edited_points, without.edited_points);
  // A region enclosing everything leaves nothing: NaN (dropped by the benchmark).
  const Mesh all = make_box(Vec3(-1, -1, -1), Vec3(1, 1, 1));
  EXPECT_TRUE(std::isnan(bench_chamfer(source, edited, &all, opt).chamfer));
}

Image constant(int w, int h, int c, float v) {
  return Image(w, h, c, v);
}

TEST(UnitImageMetrics, PsnrOfKnownNoise) {
  const int w = 64, h = 48;
  Image a = constant(w, h, 3, 0.5f), b = a;
  // +-d/255 noise on every channel: MSE = d^2 on the 0-255 scale.
  const float d = 4.f;
  for (size_t i = 0; i < b.data.size(); ++i) b.data[i] += (i % 2 ? d : -d) / 255.f;
  const double expected = 20 * std::log10(255.0 / d);
  EXPECT_NEAR(*masked_psnr(a, b, nullptr), expected, 1e-4);
  // A masked (excluded) region with large errors does not count.
  Image mask = constant(w, h, 1, 0.f);
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) {
      mask.at(x, y, 0) = 1.f;
      for (int k = 0; k < 3; ++k) b.at(x, y, k) = 0.f;
    }
  EXPECT_NEAR(*masked_psnr(a, b, &mask), expected, 1e-4);
  EXPECT_LT(*masked_psnr(a, b, nullptr), expected - 1);
  // Identical images: skipped (nullopt); everything masked: nullopt.
  EXPECT_FALSE(masked_psnr(a, a, nullptr).has_value());
  Image full = constant(w, h, 1, 1.f);
  EXPECT_FALSE(masked_psnr(a, b, &full).has_value());
  EXPECT_THROW(masked_psnr(a, constant(w, h + 1, 3, 0.f), nullptr), vecset::Error);
}

TEST(UnitImageMetrics, SsimIdenticalIsOneAndConstantsFollowTheFormula) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(0, 1);
  Image a(40, 30, 3);
  for (auto& v : a.data) v = u(rng);
  EXPECT_NEAR(*masked_ssim(a, a, nullptr), 1.0, 1e-12);
  // Constant images away from the zero-padded border: SSIM = (2xy + C1) / (x^2 + y^2 + C1).
  const float x = 0.3f, y = 0.6f;
  Image mask = constant(40, 30, 1, 1.f);
  for (int r = 5; r < 25; ++r)
    for (int c = 5; c < 35; ++c) mask.at(c, r, 0) = 0.f;
  const double C1 = 1e-4;
  const double expected = (2.0 * x * y + C1) / (double(x) * x + double(y) * y + C1);
  EXPECT_NEAR(*masked_ssim(constant(40, 30, 3, x), constant(40, 30, 3, y), &mask), expected, 1e-6);
}

TEST(UnitImageMetrics, SsimMatchesADirect2dConvolution) {
  // Independent evaluation: full 11x11 window sums with zero padding, at a few pixels.
  std::mt19937 rng(10);
  std::uniform_real_distribution<float> u(0, 1);
  const int w = 23, h = 19;
  Image a(w, h, 1), b(w, h, 1);
  for (auto& v : a.data) v = u(rng);
  for (size_t i = 0; i < b.data.size(); ++i) b.data[i] = 0.7f * a.data[i] + 0.3f * u(rng);
  double g[11], gs = 0;
  for (int i = 0; i < 11; ++i) gs += g[i] = std::exp(-(i - 5) * (i - 5) / (2 * 1.5 * 1.5));
  double total = 0;
  for (int py = 0; py < h; ++py)
    for (int px = 0; px < w; ++px) {
      double m1 = 0, m2 = 0, s11 = 0, s22 = 0, s12 = 0;
      for (int dy = -5; dy <= 5; ++dy)
        for (int dx = -5; dx <= 5; ++dx) {
          const int xx = px + dx, yy = py + dy;
          if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          const double wt = g[dx + 5] * g[dy + 5] / (gs * gs);
          const double p = a.at(xx, yy, 0), q = b.at(xx, yy, 0);
          m1 += wt * p;
          m2 += wt * q;
          s11 += wt * p * p;
          s22 += wt * q * q;
          s12 += wt * p * q;
        }
      const double C1 = 1e-4, C2 = 9e-4;
      total += ((2 * m1 * m2 + C1) * (2 * (s12 - m1 * m2) + C2)) /
               ((m1 * m1 + m2 * m2 + C1) * (s11 - m1 * m1 + s22 - m2 * m2 + C2));
    }
  EXPECT_NEAR(*masked_ssim(a, b, nullptr), total / (w * h), 1e-9);
}

}  // namespace
