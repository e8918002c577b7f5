// Small plot renderers (loss curves, benchmark bars): axes, tick labels in a built-in 3x5 pixel
// font, one polyline per series and a legend, drawn into a vecset::Image (RGB) for write_png.
#pragma once

#include <array>
#include <string>
#include <vector>

#include "core/image.h"

namespace vecset {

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

// A horizontal bar chart: one labelled bar per value (non-finite values drawn as "N/A"), the
// value printed at the end of each bar, a linear axis starting at 0.
struct BarOptions {
  int width = 720;
  int bar_height = 22;
  std::string title;
  int font_scale = 2;
  std::array<float, 3> color{0.2f, 0.45f, 0.75f};
};
Image bar_plot(const std::vector<std::string>& labels, const std::vector<double>& values,
               const BarOptions& options = {});

// Draws text with the built-in font (upper-case letters, digits, . - + : _ / % = ( ) and space)
// with its top-left corner at (x, y); returns the width drawn in pixels.
int draw_text(Image& image, int x, int y, const std::string& text, std::array<float, 3> color,
              int scale = 2);

// Exponential moving average (the first value starts the average).
std::vector<double> ema(const std::vector<double>& y, double alpha);

}  // namespace vecset
