// The condition image's patch grid: projections, sin-cos tables, patch permutations and the
// alignment targets, against values worked out by hand.
#include <gtest/gtest.h>

#include "core/error.h"
#include "model/image_processor.h"
#include "train/ema.h"
#include "train/export.h"
#include "train/image_tokens.h"

namespace {

using namespace vecset;
using namespace vecset::train;

model::ProcessorGeometry identity_geometry(int size) {
  model::BitImageProcessor proc(tiny_processor_config(size));
  return proc.geometry(size, size);
}

TEST(UnitImageTokens, PointsProjectOntoTheFrontPatchGrid) {
  const auto geo = identity_geometry(64);
  // Top-left corner (x = -1, y = +1) is patch (0, 0); the centre is the corner of patch (4, 4);
  // a point near the bottom-right corner is in patch (7, 7). Depth is ignored.
  auto pts = torch::tensor(
                 {-1.0f, 1.0f, 0.3f, 0.0f, 0.0f, -0.9f, 0.999f, -0.999f, 0.0f, -0.5f, 0.5f, 0.0f})
                 .reshape({4, 3});
  auto uv = project_to_patches(pts, geo, 64, 8);
  EXPECT_NEAR(uv[0][0].item<float>(), 0.f, 1e-6f);
  EXPECT_NEAR(uv[0][1].item<float>(), 0.f, 1e-6f);
  EXPECT_NEAR(uv[1][0].item<float>(), 4.f, 1e-6f);
  EXPECT_NEAR(uv[1][1].item<float>(), 4.f, 1e-6f);
  EXPECT_NEAR(uv[3][0].item<float>(), 2.f, 1e-6f);  // x = -0.5 -> pixel 16 -> patch 2
  EXPECT_NEAR(uv[3][1].item<float>(), 2.f, 1e-6f);
  auto cells = patch_cells(uv, 8, 8);
  EXPECT_EQ(cells[2][0].item<int64_t>(), 7);
  EXPECT_EQ(cells[2][1].item<int64_t>(), 7);
  EXPECT_EQ(cells[3][0].item<int64_t>(), 2);
}

TEST(UnitImageTokens, SinCosTableEncodesColumnAndRowWithAZeroClsRow) {
  auto t = sincos_position_table(8, 16);  // [1, 65, 16]
  ASSERT_EQ(t.sizes(), (std::vector<int64_t>{1, 65, 16}));
  EXPECT_EQ(t[0][0].abs().max().item<float>(), 0.f);
  // Patch (row 2, column 5) is row 1 + 2 * 8 + 5; its first quarter is sin(5 * omega_i), its
  // third quarter sin(2 * omega_i).
  auto e = t[0][1 + 2 * 8 + 5];
  for (int i = 0; i < 4; ++i) {
    const double omega = 1.0 / std::pow(10000.0, i / 4.0);
    EXPECT_NEAR(e[i].item<float>(), std::sin(5 * omega), 1e-6);
    EXPECT_NEAR(e[4 + i].item<float>(), std::cos(5 * omega), 1e-6);
    EXPECT_NEAR(e[8 + i].item<float>(), std::sin(2 * omega), 1e-6);
    EXPECT_NEAR(e[12 + i].item<float>(), std::cos(2 * omega), 1e-6);
  }
  // Every patch has its own entry.
  auto patches = t[0].slice(0, 1);
  auto d = torch::cdist(patches, patches) + torch::eye(64) * 10;
  EXPECT_GT(d.min().item<float>(), 0.1f);
  EXPECT_THROW(sincos_position_table(8, 10), Error);
}

TEST(UnitImageTokens, PermutedPatchesKeepTheirContentsButMove) {
  auto img = torch::arange(2 * 3 * 16 * 16, torch::kFloat32).reshape({2, 3, 16, 16});
  auto p = permute_patches(img, 8, 7);
  ASSERT_EQ(p.sizes(), img.sizes());
  // The same values (a permutation of tiles), in another layout, the same for both images.
  EXPECT_TRUE(torch::equal(std::get<0>(p.flatten().sort()), img.flatten()));
  EXPECT_FALSE(torch::equal(p, img));
  // Each 8x8 tile of the result is some tile of the input, whole.
  auto tile = p[0].slice(1, 0, 8).slice(2, 0, 8);
  bool found = false;
  for (int r = 0; r < 2; ++r)
    for (int c = 0; c < 2; ++c)
      found |= torch::equal(tile, img[0].slice(1, 8 * r, 8 * r + 8).slice(2, 8 * c, 8 * c + 8));
  EXPECT_TRUE(found);
  EXPECT_TRUE(torch::equal(permute_patches(img, 8, 7), p));  // a function of the seed
}

TEST(UnitImageTokens, AlignmentTargetsPeakAtTheProjectedPatch) {
  auto uv = torch::tensor({2.5f, 5.5f, 0.1f, 0.1f}).reshape({2, 2});
  auto t = patch_targets(uv, 8, 8, 0.75);  // [2, 64]
  EXPECT_NEAR(t.sum(1)[0].item<float>(), 1.f, 1e-5f);
  EXPECT_EQ(t[0].argmax().item<int64_t>(), 5 * 8 + 2);  // row 5, column 2
  EXPECT_EQ(t[1].argmax().item<int64_t>(), 0);
  // Mass falls off with distance: the neighbour gets less, a far patch almost nothing.
  EXPECT_LT(t[0][5 * 8 + 3].item<float>(), t[0][5 * 8 + 2].item<float>());
  EXPECT_LT(t[0][0].item<float>(), 1e-6f);
}

TEST(UnitParameterEma, FollowsTheClosedFormWithItsWarmUp) {
  auto p = torch::zeros({3});
  auto shadow = torch::zeros({3});
  ParameterEma ema({{"w", shadow}}, 0.9);
  EXPECT_NEAR(ema.decay_at(0), 0.1, 1e-12);  // (1 + 0) / (10 + 0)
  EXPECT_NEAR(ema.decay_at(1000), 0.9, 1e-12);
  double expect = 0;
  for (int s = 0; s < 30; ++s) {
    p.fill_(double(s + 1));
    ema.update({{"w", p}}, s);
    const double d = std::min(0.9, (1.0 + s) / (10.0 + s));
    expect = d * expect + (1 - d) * (s + 1);
  }
  EXPECT_NEAR(shadow[1].item<float>(), expect, 1e-4);
  EXPECT_THROW(ema.update({{"w", torch::zeros({4})}}, 0), Error);
  EXPECT_THROW(ParameterEma({{"w", shadow}}, 1.0), Error);
}

}  // namespace
