// A small line-plot renderer for loss curves: axes, tick labels in a built-in 3x5 pixel font,
// one polyline per series and a legend, drawn into a vecset::Image (RGB) for write_png.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/image.h"

namespace vecset::train {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;  // same length; non-finite (and, on a log axis, non-positive) y skipped
  std::array<float, 3> color{0.1f, 0.3f, 0.8f};
};

struct PlotOptions {
  int width = 720;
  int height = 420;
  bool log_y = true;
  std::string title;
  int font_scale = 2;  // pixels per font dot
};

Image line_plot(const std::vector<PlotSeries>& series, const PlotOptions& options = {});

// Draws text with the built-in font (upper-case letters, digits, . - + : _ / % = ( ) and space)
// with its top-left corner at (x, y); returns the width drawn in pixels.
int draw_text(Image& image, int x, int y, const std::string& text, std::array<float, 3> color,
              int scale = 2);

// Exponential moving average (the first value starts the average).
std::vector<double> ema(const std::vector<double>& y, double alpha);

}  // namespace vecset::train
