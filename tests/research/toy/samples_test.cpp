#include "toy/samples.h"

#include <gtest/gtest.h>

#include <cmath>

#include "toy/mesher.h"

namespace {
using namespace vecset::toy;

SampleOptions small() {
  SampleOptions o;
  o.surface_points = 2048;
  o.near_points = 1536;
  o.uniform_points = 1024;
  return o;
}

TEST(UnitToySamples, SurfacePointsAreOnTheSurfaceWithUnitOutwardNormals) {
  const TrainingSample s = make_training_sample(17, 0, small());
  const Shape shape = generate_shape(17);
  ASSERT_EQ(s.surface.sizes(), (std::vector<int64_t>{2048, 6}));
  EXPECT_EQ(s.family, shape.family);
  auto acc = s.surface.accessor<float, 2>();
  auto part = s.surface_part.accessor<int64_t, 1>();
  int wrong_way = 0;
  for (int i = 0; i < 2048; ++i) {
    const Vec3 p(acc[i][0], acc[i][1], acc[i][2]), n(acc[i][3], acc[i][4], acc[i][5]);
    ASSERT_NEAR(shape.sdf(p), 0.f, 1e-5f);
    ASSERT_NEAR(n.norm(), 1.f, 1e-4f);
    // Outward: stepping along the normal leaves the solid, against it enters (except right at a
    // concave crease between two parts).
    wrong_way += !(shape.sdf(p + 2e-3f * n) > 0.f && shape.sdf(p - 2e-3f * n) < 0.f);
    ASSERT_GE(part[i], 0);
    ASSERT_LT(part[i], static_cast<int64_t>(shape.parts.size()));
  }
  EXPECT_LT(wrong_way, 2048 / 100);
  EXPECT_EQ(s.part_names.size(), shape.parts.size());
}

TEST(UnitToySamples, SdfSamplesCarryTheShapesSignedDistance) {
  const SampleOptions o = small();
  const TrainingSample s = make_training_sample(23, 1, o);
  const Shape shape = generate_shape(23);
  EXPECT_TRUE(torch::equal(s.near_sdf, shape_sdf(shape, s.near_points)));
  EXPECT_TRUE(torch::equal(s.uniform_sdf, shape_sdf(shape, s.uniform_points)));
  EXPECT_LE(s.uniform_points.abs().max().item<float>(), 1.f);
  // The near samples of each sigma are within a few sigmas of the surface.
  const int per = o.near_points / 3;
  for (int k = 0; k < 3; ++k) {
    const float sigma = o.near_sigmas[k];
    const auto d = s.near_sdf.slice(0, k * per, (k + 1) * per).abs();
    EXPECT_LT(d.max().item<float>(), 6.f * sigma) << sigma;
    EXPECT_GT(d.mean().item<float>(), 0.2f * sigma) << sigma;
  }
  // Both signs occur among uniform samples; model_field flips the sign.
  EXPECT_GT((s.uniform_sdf < 0).sum().item<int64_t>(), 0);
  EXPECT_GT((s.uniform_sdf > 0).sum().item<int64_t>(), 0);
  EXPECT_TRUE(torch::equal(model_field(s.uniform_sdf), -s.uniform_sdf));
}

TEST(UnitToySamples, DeterministicFromSeedAndDrawIndex) {
  const SampleOptions o = small();
  const TrainingSample a = make_training_sample(5, 0, o), b = make_training_sample(5, 0, o);
  EXPECT_TRUE(torch::equal(a.surface, b.surface));
  EXPECT_TRUE(torch::equal(a.near_points, b.near_points));
  EXPECT_TRUE(torch::equal(a.uniform_sdf, b.uniform_sdf));
  EXPECT_EQ(a.image.data, b.image.data);
  const TrainingSample c = make_training_sample(5, 1, o);
  EXPECT_FALSE(torch::equal(a.surface, c.surface));
  EXPECT_EQ(a.image.data, c.image.data) << "same shape, same picture";
  const TrainingSample d = make_training_sample(6, 0, o);
  EXPECT_NE(a.image.data, d.image.data);
}

TEST(UnitToySamples, ConditionImageIsACentredFrontViewOnWhite) {
  SampleOptions o = small();
  const TrainingSample s = make_training_sample(31, 0, o);
  const vecset::Image& im = s.image;
  ASSERT_EQ(im.width, 64);
  ASSERT_EQ(im.height, 64);
  ASSERT_EQ(im.channels, 3);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(im.at(0, 0, c), 1.f);
    EXPECT_EQ(im.at(63, 63, c), 1.f);
  }
  // The object's pixels: bounding box roughly centred, spanning most of the image on one axis.
  int x0 = 64, x1 = -1, y0 = 64, y1 = -1;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      float m = 0;
      for (int c = 0; c < 3; ++c) m = std::max(m, 1.f - im.at(x, y, c));
      if (m < 0.05f) continue;
      x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
    }
  ASSERT_GE(x1, 0);
  EXPECT_LE(std::abs((x0 + x1) / 2.f - 31.5f), 6.f);
  EXPECT_LE(std::abs((y0 + y1) / 2.f - 31.5f), 6.f);
  EXPECT_GE(std::max(x1 - x0, y1 - y0), 40);
  const auto t = image_to_tensor(im);
  EXPECT_EQ(t.sizes(), (std::vector<int64_t>{3, 64, 64}));
  EXPECT_EQ(t[1][10][20].item<float>(), im.at(20, 10, 1));
}

TEST(UnitToySamples, ShapeSheetHasOneCellPerShape) {
  const vecset::Image sheet = shape_sheet(0, 3, 2, 32, {}, 32);
  EXPECT_EQ(sheet.width, 64);
  EXPECT_EQ(sheet.height, 128);
}

}  // namespace
