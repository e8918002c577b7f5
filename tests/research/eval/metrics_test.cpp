// Toy benchmark metrics on synthetic meshes with analytic answers.
#include "eval/metrics.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "geometry/primitives.h"

namespace {

using vecset::eval::Mesh;
using vecset::eval::Vec3;

// Axis-aligned square in the plane z = z0 covering [x0, x0 + size] x [y0, y0 + size].
Mesh square(float x0, float y0, float size, float z0) {
  Mesh m;
  m.vertices = {Vec3(x0, y0, z0), Vec3(x0 + size, y0, z0), Vec3(x0 + size, y0 + size, z0),
                Vec3(x0, y0 + size, z0)};
  m.faces = {vecset::geometry::Tri(0, 1, 2), vecset::geometry::Tri(0, 2, 3)};
  return m;
}

Mesh merge(const Mesh& a, const Mesh& b) {
  Mesh m = a;
  const int off = int(a.vertices.size());
  m.vertices.insert(m.vertices.end(), b.vertices.begin(), b.vertices.end());
  for (const auto& f : b.faces) m.faces.push_back(f + vecset::geometry::Tri(off, off, off));
  return m;
}

vecset::eval::ChamferOptions small() {
  vecset::eval::ChamferOptions o;
  o.samples = 4000;
  return o;
}

// Part A (kept) at x in [-0.4, -0.1]; part B (edited) at x in [0.1, 0.3], z = 0; the edit region
// box covers x > 0 and |z| <= 0.2.
const Mesh kPartA = square(-0.4f, -0.15f, 0.3f, 0.f);
const Mesh kRegion = vecset::geometry::make_box(Vec3(0.f, -0.3f, -0.2f), Vec3(0.4f, 0.3f, 0.2f));

TEST(UnitEvalChamfer, IdenticalMeshesScoreZero) {
  const Mesh src = merge(kPartA, square(0.1f, -0.1f, 0.2f, 0.f));
  const auto u = vecset::eval::unedited_chamfer(src, src, &kRegion, small());
  EXPECT_EQ(u.chamfer, 0.0);
  EXPECT_GT(u.a_points, 100u);
  const auto e = vecset::eval::edited_chamfer_to_target(src, src, kRegion, small());
  EXPECT_EQ(e.chamfer, 0.0);
  EXPECT_GT(e.a_points, 10u);
}

TEST(UnitEvalChamfer, MovedPartGivesItsOffsetInsideTheRegion) {
  // Moving the square B along its normal by d: every point's nearest neighbour on the moved
  // square is its projection, at distance d, so the Chamfer is d exactly.
  const float d = 0.07f;
  const Mesh src = merge(kPartA, square(0.1f, -0.1f, 0.2f, 0.f));
  const Mesh tgt = merge(kPartA, square(0.1f, -0.1f, 0.2f, d));
  const auto e = vecset::eval::edited_chamfer_to_target(src, tgt, kRegion, small());
  EXPECT_NEAR(e.chamfer, d, 1e-5);
  // The unedited part is untouched (same face areas, same seed: the same samples of A).
  const auto u = vecset::eval::unedited_chamfer(src, tgt, &kRegion, small());
  EXPECT_NEAR(u.chamfer, 0.0, 1e-7);
  // Without the region removal the moved part counts.
  const auto all = vecset::eval::unedited_chamfer(src, tgt, nullptr, small());
  EXPECT_GT(all.chamfer, 0.01);
}

TEST(UnitEvalChamfer, MovedUneditedPartGivesItsOffset) {
  const float e = 0.03f;
  const Mesh b = square(0.1f, -0.1f, 0.2f, 0.f);
  const Mesh src = merge(kPartA, b);
  const Mesh res = merge(square(-0.4f, -0.15f, 0.3f, e), b);
  const auto u = vecset::eval::unedited_chamfer(src, res, &kRegion, small());
  EXPECT_NEAR(u.chamfer, e, 1e-5);
  // Nothing of the result left outside an all-covering region: NaN, not a number.
  const Mesh everything = vecset::geometry::make_box(Vec3(-1, -1, -1), Vec3(1, 1, 1));
  EXPECT_TRUE(std::isnan(vecset::eval::unedited_chamfer(src, res, &everything, small()).chamfer));
}

// Each triangle split into four at its edge midpoints: the same surface, other samples.
Mesh split4(const Mesh& m) {
  Mesh out;
  for (const auto& f : m.faces) {
    const Vec3 a = m.vertices[f[0]], b = m.vertices[f[1]], c = m.vertices[f[2]];
    const Vec3 ab = 0.5f * (a + b), bc = 0.5f * (b + c), ca = 0.5f * (c + a);
    for (const auto& t : {std::array<Vec3, 3>{a, ab, ca}, std::array<Vec3, 3>{ab, b, bc},
                          std::array<Vec3, 3>{ca, bc, c}, std::array<Vec3, 3>{ab, bc, ca}}) {
      const int o = static_cast<int>(out.vertices.size());
      out.vertices.insert(out.vertices.end(), t.begin(), t.end());
      out.faces.emplace_back(o, o + 1, o + 2);
    }
  }
  return out;
}

TEST(UnitEvalChamfer, SurfaceChamferIsZeroForTheSameSurfaceTriangulatedOtherwise) {
  const Mesh src = merge(kPartA, square(0.1f, -0.1f, 0.2f, 0.f));
  const Mesh res = split4(src);
  // Point to point: the samples differ, so two samplings of one surface are apart (the floor).
  const auto p2p = vecset::eval::unedited_chamfer(src, res, &kRegion, small());
  EXPECT_GT(p2p.chamfer, 1e-3);
  const auto p2s = vecset::eval::unedited_surface_chamfer(src, res, &kRegion, small());
  EXPECT_LT(p2s.chamfer, 1e-6);
  // An unedited part moved along its normal by e is e away either way.
  const float e = 0.03f;
  const Mesh moved = merge(square(-0.4f, -0.15f, 0.3f, e), square(0.1f, -0.1f, 0.2f, 0.f));
  EXPECT_NEAR(vecset::eval::unedited_surface_chamfer(src, moved, &kRegion, small()).chamfer, e,
              1e-5);
  // Only the samples outside the region count: a change inside it leaves the figure at 0.
  const Mesh edited = merge(kPartA, square(0.1f, -0.1f, 0.2f, 0.1f));
  EXPECT_LT(vecset::eval::unedited_surface_chamfer(src, edited, &kRegion, small()).chamfer, 1e-6);
}

TEST(UnitEvalChamfer, ToyCaseScoresOfTheNoEditAndOracleResults) {
  const float d = 0.05f;
  vecset::toy::ToyCase c;
  c.source_mesh = merge(kPartA, square(0.1f, -0.1f, 0.2f, 0.f));
  c.target_mesh = merge(kPartA, square(0.1f, -0.1f, 0.2f, -d));
  c.region_mesh = kRegion;
  // Returning the source unchanged: perfect preservation, the whole edit missed.
  const auto keep = vecset::eval::score_toy_case(c, c.source_mesh, small());
  EXPECT_NEAR(keep.unedited.chamfer, 0.0, 1e-7);
  EXPECT_NEAR(keep.edited.chamfer, d, 1e-5);
  // Returning the true target: both scores vanish.
  const auto oracle = vecset::eval::score_toy_case(c, c.target_mesh, small());
  EXPECT_NEAR(oracle.unedited.chamfer, 0.0, 1e-7);
  EXPECT_EQ(oracle.edited.chamfer, 0.0);
}

TEST(UnitEvalImage, CappedMaskedPsnr) {
  const vecset::Image black(8, 8, 3, 0.f), grey(8, 8, 3, 0.5f);
  EXPECT_EQ(vecset::eval::psnr_masked_capped(black, black, nullptr), vecset::eval::kPsnrCap);
  // MSE = 127.5^2: PSNR = 20 log10(255 / 127.5) = 20 log10 2.
  EXPECT_NEAR(vecset::eval::psnr_masked_capped(black, grey, nullptr), 20.0 * std::log10(2.0), 1e-4);
  // Differing pixels under the mask are not counted; an all-masked image has no score.
  vecset::Image half = black, mask(8, 8, 1, 0.f);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 4; ++x) {
      mask.at(x, y, 0) = 1.f;
      for (int c = 0; c < 3; ++c) half.at(x, y, c) = 0.5f;
    }
  EXPECT_EQ(vecset::eval::psnr_masked_capped(black, half, &mask), vecset::eval::kPsnrCap);
  EXPECT_LT(vecset::eval::psnr_masked_capped(black, half, nullptr), 20.0);
  const vecset::Image all(8, 8, 1, 1.f);
  EXPECT_TRUE(std::isnan(vecset::eval::psnr_masked_capped(black, half, &all)));
}

TEST(UnitEvalSelection, PrecisionRecallOfAKnownSelection) {
  const auto s = vecset::eval::selection_score({4, 1, 2, 3, 3}, {5, 3, 4});
  EXPECT_EQ(s.selected, 4u);
  EXPECT_EQ(s.relevant, 3u);
  EXPECT_EQ(s.hits, 2u);
  EXPECT_DOUBLE_EQ(s.precision, 0.5);
  EXPECT_DOUBLE_EQ(s.recall, 2.0 / 3.0);
  const auto none = vecset::eval::selection_score({}, {1});
  EXPECT_TRUE(std::isnan(none.precision));
  EXPECT_DOUBLE_EQ(none.recall, 0.0);
}

TEST(UnitEvalSelection, TokensInsideTheRegionBox) {
  // Model-frame points scaled by 1/2 into the benchmark frame of the region (x in [0, 0.4]).
  const std::vector<Vec3> pts = {Vec3(0.2f, 0, 0), Vec3(-0.2f, 0, 0), Vec3(0.7f, 0.1f, 0.1f),
                                 Vec3(0.9f, 0, 0), Vec3(0.5f, 0.5f, 0.3f)};
  const auto in = vecset::eval::tokens_inside(kRegion, pts, 0.5f);
  EXPECT_EQ(in, (std::vector<int64_t>{0, 2, 4}));
}

}  // namespace
