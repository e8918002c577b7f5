// hstack / vstack: sizes, placement, conversion to RGB and the fill of the uncovered pixels.
#include <gtest/gtest.h>

#include "core/image.h"

namespace {
using vecset::Image;

TEST(UnitImageStack, SideBySideAndAboveEachOtherWithTheFillBetween) {
  Image grey(2, 1, 1, 0.25f);  // 2 x 1 grey
  Image rgb(1, 2, 3, 0.f);     // 1 x 2 RGB
  rgb.at(0, 1, 2) = 1.f;       // its lower pixel blue
  const Image h = vecset::hstack({grey, rgb}, 0.5f);
  ASSERT_EQ(h.width, 3);
  ASSERT_EQ(h.height, 2);
  ASSERT_EQ(h.channels, 3);
  for (int k = 0; k < 3; ++k) {
    EXPECT_FLOAT_EQ(h.at(0, 0, k), 0.25f);  // grey copied into each channel
    EXPECT_FLOAT_EQ(h.at(1, 1, k), 0.5f);   // below the grey image: the fill
  }
  EXPECT_FLOAT_EQ(h.at(2, 1, 2), 1.f);
  EXPECT_FLOAT_EQ(h.at(2, 1, 0), 0.f);
  const Image v = vecset::vstack({grey, rgb}, 0.5f);
  ASSERT_EQ(v.width, 2);
  ASSERT_EQ(v.height, 3);
  EXPECT_FLOAT_EQ(v.at(1, 0, 1), 0.25f);
  EXPECT_FLOAT_EQ(v.at(0, 2, 2), 1.f);   // the blue pixel, two rows down
  EXPECT_FLOAT_EQ(v.at(1, 1, 0), 0.5f);  // beside the narrow image: the fill
}

}  // namespace
