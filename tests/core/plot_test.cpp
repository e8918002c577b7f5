#include "core/plot.h"

#include <gtest/gtest.h>

#include <cmath>

#include "core/error.h"

namespace {
using namespace vecset;

TEST(UnitPlot, DrawsTheSeriesInItsColourAndTheText) {
  PlotSeries s{"LOSS", {0, 1, 2, 3}, {1.0, 0.5, 0.25, 0.125}, {1.f, 0.f, 0.f}};
  PlotOptions o;
  o.width = 300;
  o.height = 200;
  vecset::Image im = line_plot({s}, o);
  ASSERT_EQ(im.width, 300);
  ASSERT_EQ(im.channels, 3);
  int red = 0, black = 0;
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      red += im.at(x, y, 0) == 1.f && im.at(x, y, 1) == 0.f;
      black += im.at(x, y, 0) == 0.f && im.at(x, y, 1) == 0.f && im.at(x, y, 2) == 0.f;
    }
  EXPECT_GT(red, 200);    // a 2-px polyline across the plot plus the legend swatch
  EXPECT_GT(black, 100);  // axes and labels
  vecset::Image blank(40, 10, 3, 1.f);
  EXPECT_EQ(draw_text(blank, 0, 0, "1E-3", {0, 0, 0}, 1), 16);
}

TEST(UnitEma, StartsAtTheFirstValue) {
  auto e = ema({2.0, 4.0, 4.0}, 0.5);
  EXPECT_DOUBLE_EQ(e[0], 2.0);
  EXPECT_DOUBLE_EQ(e[1], 3.0);
  EXPECT_DOUBLE_EQ(e[2], 3.5);
}

TEST(UnitPlot, BarLengthsFollowTheValues) {
  BarOptions o;
  o.width = 400;
  Image im = bar_plot({"A", "B", "C"}, {1.0, 0.5, NAN}, o);
  ASSERT_EQ(im.channels, 3);
  auto bar_pixels = [&](int row) {
    const int y = 6 + row * o.bar_height + o.bar_height / 2;
    int n = 0;
    for (int x = 0; x < im.width; ++x)
      n += im.at(x, y, 0) == o.color[0] && im.at(x, y, 1) == o.color[1] &&
           im.at(x, y, 2) == o.color[2];
    return n;
  };
  const int a = bar_pixels(0), b = bar_pixels(1), c = bar_pixels(2);
  EXPECT_GT(a, 100);
  EXPECT_NEAR(b, a / 2.0, 2.0);
  EXPECT_EQ(c, 0);  // not a number: no bar
  EXPECT_THROW(bar_plot({"A"}, {1.0, 2.0}), vecset::Error);
}

}  // namespace
